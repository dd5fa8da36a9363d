"""Tucker & Fite (2010): the compiler's equations against the paper's eqs. 6-14.

Sign convention: docs/knee_physics.md (positive V drives positive knee speed;
k_theta is the positive magnitude of eq. 5). References come from
tests/reference/knee.py, which derives them independently (paper formulas
and Lagrange's equations) without importing bondgraph.
"""
import os
from dataclasses import replace

import pytest
import sympy as sp

from bondgraph import compile_model, derive, load
from bondgraph.examples import knee_full, knee_reduced
from bondgraph.model import ElementSpec
from tests.reference import knee as ref

HERE = os.path.dirname(__file__)
MODELS = os.path.join(HERE, "..", "models")
S = ref.paper_symbols()
ANGLES = [0.0, 0.3, 0.75, 0.852, 1.2, 1.5]


def to_paper(expr):
    """Rename the compiler's symbols to the reference's (same names, other assumptions);
    a source's input ('V.e', 'tau_ext.e') becomes the paper's symbol of that source."""
    names = vars(S)

    def paper(s):
        return names.get(s.name[:-2] if s.name.endswith((".e", ".f")) else s.name)
    return sp.sympify(expr).xreplace({s: paper(s) for s in expr.free_symbols
                                      if paper(s) is not None})


def zero(expr):
    return sp.simplify(expr) == 0


@pytest.fixture(scope="module")
def full():
    return derive(load(os.path.join(MODELS, "knee_full.yaml")))


@pytest.fixture(scope="module")
def reduced():
    return derive(load(os.path.join(MODELS, "knee_reduced.yaml")))


@pytest.fixture(scope="module")
def full_in_paper_coordinates(full):
    """di/dt and domega/dt of the full model in (i, omega, theta_k), by the chain rule."""
    x = {s.name: s.symbol for s in full.states}
    rhs = dict(zip(x, full.rhs))
    i_expr = to_paper(full.observed["Lm.f"])
    w_expr = to_paper(full.observed["Jk.f"])
    pL, pJ, th = (to_paper(x["p_Lm"]), to_paper(x["p_Jk"]), to_paper(x["theta_k"]))
    back = {pL: sp.solve(sp.Eq(S.i, i_expr), pL)[0], pJ: sp.solve(sp.Eq(S.omega, w_expr), pJ)[0]}
    r = {k: to_paper(v) for k, v in rhs.items()}
    didt = sp.diff(i_expr, pL) * r["p_Lm"]
    dwdt = sp.diff(w_expr, pJ) * r["p_Jk"] + sp.diff(w_expr, th) * r["theta_k"]
    return didt.xreplace(back), dwdt.xreplace(back)


def test_full_model_has_two_storages_plus_angle(full):
    """'state: true' on Jk: the knee's momentum is the state, the rotor and the nut are
    eliminated (derivative causality), as the paper writes eqs. 9-10 in i and omega."""
    assert [s.name for s in full.states] == ["p_Lm", "p_Jk", "theta_k"]
    assert set(full.derivative_storages) == {"Jm", "ml"}
    assert zero(to_paper(full.observed["Jk.f"]) - to_paper(full.states[1].symbol) / S.Jk)


def test_eq9_current_equation_from_full_model(full_in_paper_coordinates):
    didt, _ = full_in_paper_coordinates
    assert zero(didt - ref.paper_eq9_didt(S))


def test_eq6_eq7_eq8_from_full_model(full_in_paper_coordinates):
    _, dwdt = full_in_paper_coordinates
    Jeq = 1 / sp.diff(dwdt, S.tau_ext)
    assert zero(Jeq - ref.paper_Jeq(S))                                       # eq. 6
    assert zero(-Jeq * sp.diff(dwdt, S.omega).subs(S.omega, 0) - ref.paper_beq(S))  # eq. 7
    assert zero(Jeq * sp.diff(dwdt, S.i) - ref.paper_keq(S))                  # eq. 8


def test_eq10_configuration_dependent_inertia_matches_lagrange(full_in_paper_coordinates):
    _, dwdt = full_in_paper_coordinates
    _, lagrange_dwdt = ref.lagrange_full_knee(S)
    assert zero(dwdt - lagrange_dwdt)
    # ... and differs from the paper's eq. 10 by exactly -1/2 Jeq'(theta) omega^2 / Jeq.
    Jeq = ref.paper_Jeq(S)
    extra = -sp.Rational(1, 2) * sp.diff(Jeq, S.theta_k) * S.omega**2 / Jeq
    assert zero(dwdt - ref.paper_eq10_domegadt(S) - extra)
    assert not zero(extra)


def reduced_in_paper_coordinates(eq):
    x = {s.name: s.symbol for s in eq.states}
    sub = {}
    rhs = {k: to_paper(eq.expand_parameters(v)) for k, v in zip(x, eq.rhs)}
    if "p_Lm" in x:
        sub[to_paper(x["p_Lm"])] = S.Lm * S.i
    Jeq = ref.paper_Jeq(S)
    sub[to_paper(x["p_Jeq"])] = Jeq * S.omega
    return {k: sp.simplify(v.xreplace(sub)) for k, v in rhs.items()}


def test_eq9_eq10_from_reduced_model(reduced):
    r = reduced_in_paper_coordinates(reduced)
    assert zero(r["p_Lm"] / S.Lm - ref.paper_eq9_didt(S))
    assert zero(r["p_Jeq"] / ref.paper_Jeq(S) - ref.paper_eq10_domegadt(S))


def test_eq11_open_leads_lower_bound():
    """Leads open: the voltage source replaced by a zero-current source (Sf = 0)."""
    spec = load(os.path.join(MODELS, "knee_reduced.yaml"))
    spec = replace(spec, elements=tuple(ElementSpec("V", "Sf", value="i0", source=e.source)
                                        if e.name == "V" else e for e in spec.elements))
    eq = derive(spec)
    assert eq.derivative_storages == ("Lm",)       # current forced: Lm has no state
    r = reduced_in_paper_coordinates(eq)
    # The input symbol of source 'V' is now its imposed current: zero for open leads.
    assert zero(r["p_Jeq"].subs(S.V, 0) / ref.paper_Jeq(S) - ref.paper_eq11_domegadt(S))


def test_eq12_shorted_leads_steady_current(reduced):
    r = reduced_in_paper_coordinates(reduced)
    i_ss = sp.solve(sp.Eq(r["p_Lm"].subs(S.V, 0), 0), S.i)
    assert len(i_ss) == 1 and zero(i_ss[0] - ref.paper_eq12_current(S))


def test_eq13_eq14_shorted_leads_upper_bound(reduced):
    """V = 0 and the steady current of eq. 12 substituted: damping btot (eq. 14)."""
    r = reduced_in_paper_coordinates(reduced)
    dwdt = (r["p_Jeq"] / ref.paper_Jeq(S)).subs({S.V: 0, S.i: ref.paper_eq12_current(S)})
    assert zero(dwdt - ref.paper_eq13_domegadt(S))
    btot = -ref.paper_Jeq(S) * sp.diff(dwdt, S.omega)
    assert zero(btot - ref.paper_btot(S))


def test_eq13_from_a_model_without_coil_inductance():
    """An independent route to eq. 13: drop Lm; the compiler must give btot directly."""
    spec = load(os.path.join(MODELS, "knee_reduced.yaml"))
    spec = replace(spec, elements=tuple(e for e in spec.elements if e.name != "Lm"),
                   bonds=tuple(b for b in spec.bonds if b.head != "Lm"))
    eq = derive(spec.with_parameters({"V": 0.0}))
    (state,) = eq.states
    dwdt = to_paper(eq.expand_parameters(eq.rhs[0])).xreplace(
        {to_paper(state.symbol): ref.paper_Jeq(S) * S.omega}) / ref.paper_Jeq(S)
    assert zero(dwdt.subs(S.V, 0) - ref.paper_eq13_domegadt(S))


@pytest.mark.parametrize("theta", ANGLES)
def test_table1_numbers_from_the_reduced_file(theta):
    compiled = compile_model(load(os.path.join(MODELS, "knee_reduced.yaml")))
    p = compiled.values({"theta_k": theta})
    want = ref.reduced_parameters_numeric(theta)
    for name in ("k_theta", "Jeq", "beq", "keq"):
        assert p[name] == pytest.approx(want[name], rel=1e-12), name
    assert p["beq"] + p["keq"] ** 2 / p["Rm"] == pytest.approx(want["btot"], rel=1e-12)
    assert p["k_theta"] == pytest.approx(ref.k_theta_fd(theta, p["L1"], p["L2"],
                                                       p["alpha_o"]), rel=1e-6)


@pytest.mark.parametrize("theta", ANGLES)
def test_table1_numbers_from_the_full_file(theta, full_in_paper_coordinates):
    _, dwdt = full_in_paper_coordinates
    vals = {getattr(S, k): v for k, v in ref.TABLE_I.items()}
    vals[S.theta_k] = theta
    Jeq = float((1 / sp.diff(dwdt, S.tau_ext)).subs(vals))
    keq = float((Jeq * sp.diff(dwdt, S.i)).subs(vals))
    beq = float((-Jeq * sp.diff(dwdt, S.omega).subs(S.omega, 0)).subs(vals))
    want = ref.reduced_parameters_numeric(theta)
    assert Jeq == pytest.approx(want["Jeq"], rel=1e-12)
    assert keq == pytest.approx(want["keq"], rel=1e-12)
    assert beq == pytest.approx(want["beq"], rel=1e-12)
    assert beq + keq**2 / ref.TABLE_I["Rm"] == pytest.approx(want["btot"], rel=1e-12)


@pytest.mark.parametrize("name,build", [("knee_full", knee_full), ("knee_reduced", knee_reduced)])
def test_dsl_and_yaml_give_identical_equations(name, build):
    from_file = derive(load(os.path.join(MODELS, f"{name}.yaml")))
    from_dsl = derive(build())
    assert [s.name for s in from_file.states] == [s.name for s in from_dsl.states]
    assert from_file.rhs == from_dsl.rhs
    assert dict(from_file.observed) == dict(from_dsl.observed)
    assert {p.name: (p.value, p.definition) for p in from_file.parameters} == \
        {p.name: (p.value, p.definition) for p in from_dsl.parameters}
