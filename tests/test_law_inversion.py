"""Laws the causality needs inverted (issue 9): a nonlinear R, C or I law whose inverse has
no real closed form is inverted at run time by a safeguarded Newton iteration in the
generated code (``InverseLaw``); an odd power by its real root; a law that is not monotone
is an error naming the element.

References are independent of the compiler: ``np.cbrt``, ``scipy.optimize.brentq`` on the
law as written here, and ``solve_ivp`` on the ODE written by hand. Every simulation that
runs checks its energy balance, and its ledger against reference integrals where the test
has them."""
import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from bondgraph import Model, ModelError, loads, simulate
from bondgraph import equations as equations_module
from bondgraph.compiler import Compiler
from bondgraph.equations import InverseLaw, OddRoot, derive
from bondgraph.numcode import HELPERS, compile_source
from bondgraph.runtime import LawInversionWarning
from bondgraph.symbolic import SymbolicModel
from tests.helpers import run_cli, nocol


@pytest.fixture
def newton(monkeypatch):
    """Every nonlinear inverse through the Newton path (no closed forms), compiled afresh."""
    monkeypatch.setattr(equations_module, "CLOSED_FORM_INVERSES", False)
    return Compiler(disk=False)


def source_into_r(law, value="V", **params):
    """An effort source across one resistor: the causality gives the R its effort, so the
    law ``e = g(f)`` must be solved for f."""
    m = Model("se_r")
    m.parameters(V=2.0, w=3.0, **params)
    m.Se("V", value)
    m.R("Rx", law=law)
    m.bonds("V -> Rx")
    return m.spec()


def inverse_ref(g, y, lo=-1e3, hi=1e3):
    return brentq(lambda x: g(x) - y, lo, hi, xtol=1e-300, rtol=1e-15, maxiter=500)


def assert_balanced(res, rel=1e-12):
    assert res.success, res.message
    led = res.ledger
    assert abs(led.residual) <= rel * max(1.0, abs(led.total_supplied)), led.as_dict()


# == the odd power: the real root, and the same through Newton ================================
def test_cube_law_has_the_real_root_as_closed_form():
    eq = derive(source_into_r("e = f^3"))
    flow = eq.observed["Rx.f"]
    assert flow.has(OddRoot) and not flow.has(InverseLaw)
    assert [c.kind for c in eq.checks] == ["solution"]        # monotone by construction
    res = simulate(source_into_r("e = f^3"), 1.0, samples=5)
    assert_balanced(res)
    assert np.array_equal(res["Rx.f"], np.full(5, np.cbrt(2.0)))   # exactly np.cbrt
    assert res.ledger.supplied["V"] == pytest.approx(2.0 * np.cbrt(2.0), rel=1e-13)
    assert res.ledger.dissipated["Rx"] == pytest.approx(2.0 * np.cbrt(2.0), rel=1e-13)


@pytest.mark.parametrize("path", ["closed form", "newton"])
def test_cube_law_under_a_sinusoidal_source(path, monkeypatch):
    """V sin(w t) across ``e = f^3``: f = cbrt(V sin(w t)) at every sample, through both
    paths, and the energy supplied is the integral of V sin(w t) cbrt(V sin(w t))."""
    comp = Compiler(disk=False)
    if path == "newton":
        monkeypatch.setattr(equations_module, "CLOSED_FORM_INVERSES", False)
    spec = source_into_r("e = f^3", value="V*sin(w*t)")
    assert derive(spec).observed["Rx.f"].has(InverseLaw) == (path == "newton")
    res = simulate(spec, 1.0, samples=201, compiler=comp)
    assert_balanced(res)
    ref = np.cbrt(2.0 * np.sin(3.0 * res.t))
    np.testing.assert_allclose(res["Rx.f"], ref, rtol=1e-14, atol=1e-300)
    energy = solve_ivp(lambda t, z: [2 * math.sin(3 * t) * np.cbrt(2 * math.sin(3 * t))],
                       (0.0, 1.0), [0.0], rtol=1e-12, atol=1e-14).y[0, -1]
    assert res.ledger.supplied["V"] == pytest.approx(energy, rel=1e-6)


def test_newton_path_of_the_cube_law_is_exact_for_a_constant_source(newton):
    res = simulate(source_into_r("e = f^3"), 1.0, samples=5, compiler=newton)
    assert_balanced(res)
    np.testing.assert_allclose(res["Rx.f"], np.cbrt(2.0), rtol=2e-16)


# == a law sympy cannot solve ==================================================================
@pytest.mark.parametrize("value", ["V", "V*sin(w*t)"])
def test_f_plus_sin_f(value):
    """``e = f + sin(f)`` (monotone: slope 1 + cos f >= 0, zero at odd multiples of pi)."""
    spec = source_into_r("e = f + sin(f)", value=value, )
    assert derive(spec).observed["Rx.f"].has(InverseLaw)
    res = simulate(spec, 2.0, samples=41)
    assert_balanced(res)
    e = res["V.e"]
    ref = np.array([inverse_ref(lambda x: x + math.sin(x), y) for y in e])
    np.testing.assert_allclose(res["Rx.f"], ref, rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(res["Rx.e"], ref + np.sin(ref), rtol=1e-14)
    f_of = (lambda t: inverse_ref(lambda x: x + math.sin(x), 2.0 * math.sin(3.0 * t))) \
        if value != "V" else (lambda t: ref[0])
    vt = (lambda t: 2.0 * math.sin(3.0 * t)) if value != "V" else (lambda t: 2.0)
    energy = solve_ivp(lambda t, z: [vt(t) * f_of(t)], (0.0, 2.0), [0.0], rtol=1e-12,
                       atol=1e-14).y[0, -1]
    assert res.ledger.supplied["V"] == pytest.approx(energy, rel=1e-7)


def test_a_monotone_law_is_inverted_at_an_exponential_scale():
    """A diode-like law ``e = n Vt log(1 + f/Is)`` (closed form) written the other way round,
    ``f = Is (exp(e/(n Vt)) - 1) + e/Rp``: under a current source the causality needs e
    from f, which sympy cannot give (log and a linear term): Newton, over ten decades of
    current."""
    m = Model("diode")
    m.parameters(I0=1e-3, a=1e4, Is=1e-12, nVt=0.05, Rp=1e6)
    m.Sf("I0", "I0*(1 + a*t^2)")
    m.R("D", law="f = Is*(exp(e/nVt) - 1) + e/Rp")
    m.bonds("I0 -> D")
    spec = m.spec()
    assert derive(spec).observed["D.e"].has(InverseLaw)
    res = simulate(spec, 1.0, samples=21)
    assert_balanced(res)

    def law(e):
        return 1e-12 * math.expm1(e / 0.05) + e / 1e6
    ref = np.array([inverse_ref(law, i, -1.0, 5.0) for i in res["D.f"]])
    np.testing.assert_allclose(res["D.e"], ref, rtol=1e-13)


# == dynamics: an R and a C law inside an RC circuit ==========================================
def test_rc_with_a_cubic_resistor_against_solve_ivp():
    """V -[R: e = R0 f + f^3]- C: C dv/dt = f with R0 f + f^3 = V - v (Newton: Cardano's
    form is not used, see SOLVE_MAX_DEGREE)."""
    V, R0, C, T = 2.0, 0.5, 0.3, 2.0
    m = Model("rc_cubic")
    m.parameters(V=V, R0=R0, C=C)
    m.Se("V", "V"); m.junction1("j"); m.R("R", law="e = R0*f + f^3"); m.C("C", "C")
    m.bonds("V -> j", "j -> R", "j -> C")
    spec = m.spec()
    eq = derive(spec)
    assert eq.rhs[0].has(InverseLaw)
    res = simulate(spec, T, samples=11)
    assert_balanced(res)
    assert res.stats["engine"] == "stiff"

    def flow(v):
        roots = np.roots([1.0, 0.0, R0, -(V - v)])        # the one real root
        return float(roots[np.argmin(abs(roots.imag))].real)

    def rhs(t, z):
        i = flow(z[0] / C)
        return [i, V * i, (V - z[0] / C) * i]
    ref = solve_ivp(rhs, (0.0, T), [0.0, 0.0, 0.0], method="LSODA", rtol=1e-12, atol=1e-14,
                    dense_output=True)
    np.testing.assert_allclose(res["q_C"], ref.sol(res.t)[0], rtol=1e-6, atol=1e-9)
    assert res.final["R.f"] == pytest.approx(flow(ref.y[0, -1] / C), rel=1e-5)
    assert res.ledger.supplied["V"] == pytest.approx(ref.y[1, -1], rel=1e-6)
    assert res.ledger.dissipated["R"] == pytest.approx(ref.y[2, -1], rel=1e-6)


def test_law_that_depends_on_a_state():
    """``e = R0 (1 + th^2) f + f^3`` with th the charge (a signal): the law's own
    coefficients vary along the run, so its numbers are arrays when the samples are
    evaluated (the vectorised solver), and nothing is checked up front."""
    V, R0, C, T = 2.0, 0.5, 0.3, 2.0
    m = Model("rc_state_law")
    m.parameters(V=V, R0=R0, C=C)
    m.Se("V", "V"); m.junction1("j"); m.R("R", law="e = R0*(1 + th^2)*f + f^3")
    m.C("C", "C"); m.signal("th", "j")
    m.bonds("V -> j", "j -> R", "j -> C")
    res = simulate(m.spec(), T, samples=201)
    assert_balanced(res)

    def flow(q):
        roots = np.roots([1.0, 0.0, R0 * (1 + q * q), -(V - q / C)])
        return float(roots[np.argmin(abs(roots.imag))].real)

    def rhs(t, z):
        i = flow(z[0])
        return [i, V * i]
    ref = solve_ivp(rhs, (0.0, T), [0.0, 0.0], method="LSODA", rtol=1e-12, atol=1e-14,
                    dense_output=True)
    q = ref.sol(res.t)[0]
    np.testing.assert_allclose(res["th"], q, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(res["R.f"], [flow(v) for v in res["q_C"]], rtol=1e-12)
    assert res.ledger.supplied["V"] == pytest.approx(ref.y[1, -1], rel=1e-6)


@pytest.mark.parametrize("law, g, dg, energy", [
    ("e = q/C0 + k*q^3", lambda q: q / 0.5 + 0.2 * q**3, lambda q: 2.0 + 0.6 * q**2,
     lambda q: q**2 + 0.05 * q**4),
    ("e = q/C0 + k*q^5", lambda q: q / 0.5 + 0.2 * q**5, lambda q: 2.0 + q**4,
     lambda q: q**2 + 0.2 * q**6 / 6),
])
def test_nonlinear_capacitor_in_derivative_causality(law, g, dg, energy):
    """C1 || C2 behind a resistor: C2 (law ``e = g(q)``) is eliminated, so its charge is
    ``g^-1(v)``. By hand: (C1 + 1/g'(q2)) dv/dt = (V - v)/R, q2 = g^-1(v)."""
    V, R, C1, T = 2.0, 0.5, 1.0, 3.0
    m = Model("rcc")
    m.parameters(V=V, R=R, C1=C1, C0=0.5, k=0.2)
    m.Se("V", "V"); m.junction1("j"); m.R("R", "R"); m.junction0("n")
    m.C("C1", "C1", state=True); m.C("C2", law=law)
    m.bonds("V -> j", "j -> R", "j -> n", "n -> C1", "n -> C2")
    spec = m.spec()
    eq = derive(spec)
    assert eq.derivative_storages == ("C2",) and eq.rhs[0].has(InverseLaw)
    res = simulate(spec, T, samples=7)
    assert_balanced(res)

    def q2(v):
        return inverse_ref(g, v, -10.0, 10.0)

    def rhs(t, z):
        v = z[0]
        i = (V - v) / R
        return [i / (C1 + 1.0 / dg(q2(v))), V * i, R * i * i]
    ref = solve_ivp(rhs, (0.0, T), [0.0, 0.0, 0.0], method="LSODA", rtol=1e-12, atol=1e-14)
    v_end = ref.y[0, -1]
    assert res.final["C1.e"] == pytest.approx(v_end, rel=1e-6)
    assert res.final["C2.e"] == pytest.approx(v_end, rel=1e-6)
    assert res.final["C2.E"] == pytest.approx(energy(q2(v_end)), rel=1e-6)
    assert res.ledger.supplied["V"] == pytest.approx(ref.y[1, -1], rel=1e-6)
    assert res.ledger.dissipated["R"] == pytest.approx(ref.y[2, -1], rel=1e-6)
    assert res.ledger.stored["C2"] == pytest.approx(energy(q2(v_end)), rel=1e-6)


def test_nonlinear_inductor_in_derivative_causality():
    """L1 and L2 in series (one current): L2 (law ``f = p/L0 + k*p^3``) is eliminated, so its
    momentum is ``g^-1(i)``. By hand: (L1 + 1/g'(p2)) di/dt = V - R i, p2 = g^-1(i)."""
    V, R, L1, T = 2.0, 0.5, 1.0, 3.0

    def g(p):
        return p / 0.5 + 0.2 * p**3
    m = Model("rll")
    m.parameters(V=V, R=R, L1=L1, L0=0.5, k=0.2)
    m.Se("V", "V"); m.junction1("j"); m.R("R", "R")
    m.I("L1", "L1", state=True); m.I("L2", law="f = p/L0 + k*p^3")
    m.bonds("V -> j", "j -> R", "j -> L1", "j -> L2")
    spec = m.spec()
    eq = derive(spec)
    assert eq.derivative_storages == ("L2",) and eq.rhs[0].has(InverseLaw)
    res = simulate(spec, T, samples=7)
    assert_balanced(res)

    def rhs(t, z):
        i = z[0]
        p2 = inverse_ref(g, i, -10.0, 10.0)
        return [(V - R * i) / (L1 + 1.0 / (2.0 + 0.6 * p2**2)), V * i, R * i * i]
    ref = solve_ivp(rhs, (0.0, T), [0.0, 0.0, 0.0], method="LSODA", rtol=1e-12, atol=1e-14)
    i_end = ref.y[0, -1]
    p2 = inverse_ref(g, i_end, -10.0, 10.0)
    assert res.final["L1.f"] == pytest.approx(i_end, rel=1e-6)
    assert res.final["L2.f"] == pytest.approx(i_end, rel=1e-6)
    assert res.final["L2.E"] == pytest.approx(p2**2 + 0.05 * p2**4, rel=1e-6)
    assert res.ledger.supplied["V"] == pytest.approx(ref.y[1, -1], rel=1e-6)
    assert res.ledger.dissipated["R"] == pytest.approx(ref.y[2, -1], rel=1e-6)


@pytest.mark.parametrize("law", ["e = f*abs(f)", "e = max(f, 2*f) + f^3"])
def test_laws_with_kinks(law):
    """``abs``, ``sign``, ``min``, ``max`` go straight to Newton (sympy's solve splits them
    into cases, and took minutes on a cubic with an ``abs``); the slope drops the kink's
    DiracDelta."""
    spec = source_into_r(law, value="V*sin(w*t)")
    assert derive(spec).observed["Rx.f"].has(InverseLaw)
    res = simulate(spec, 1.0, samples=11)
    assert_balanced(res)
    gfun = {"e = f*abs(f)": lambda x: x * abs(x),
            "e = max(f, 2*f) + f^3": lambda x: max(x, 2 * x) + x**3}[law]
    ref = np.array([inverse_ref(gfun, v) for v in res["V.e"]])
    np.testing.assert_allclose(res["Rx.f"], ref, rtol=1e-13, atol=1e-300)


def test_generated_jacobian_is_the_derivative_of_the_inverse():
    """d/dq of f = inv(V - q/C) is -1/(C g'(f)): the generated jac against central
    differences of the generated rhs."""
    m = Model("rc_sin")
    m.parameters(V=2.0, C=0.3)
    m.Se("V", "V"); m.junction1("j"); m.R("R", law="e = f + sin(f)"); m.C("C", "C")
    m.bonds("V -> j", "j -> R", "j -> C")
    sources, meta = SymbolicModel(m.spec()).derive(())
    assert meta["inverse_laws"] == [[2, "R", "f", "e"]]
    space = compile_source("\n".join(sources.values()))
    rhs, jac = space["rhs"], space["jac"]
    p = [2.0, 0.3]
    for q in (0.0, 0.1, 0.45, 0.9):
        J = np.asarray(jac(0.0, [q], [2.0], p), float).reshape(3, 3)
        h = 1e-6
        fd = (np.asarray(rhs(0.0, [q + h], [2.0], p), float).ravel() -
              np.asarray(rhs(0.0, [q - h], [2.0], p), float).ravel()) / (2 * h)
        np.testing.assert_allclose(J[:, 0], fd, rtol=1e-7, atol=1e-9)
        f = inverse_ref(lambda x: x + math.sin(x), 2.0 - q / 0.3)
        assert J[0, 0] == pytest.approx(-1.0 / (0.3 * (1.0 + math.cos(f))), rel=1e-12)


def test_sympy_derivative_of_the_node():
    f, y, a = sp.Dummy("f"), sp.Symbol("y", real=True), sp.Symbol("a", real=True)
    node = InverseLaw(y, f, a * f + f**3, 0, "Rx")
    assert sp.diff(node, y) == 1 / (a + 3 * node**2)
    assert sp.simplify(sp.diff(node, a) + node / (a + 3 * node**2)) == 0   # implicit
    assert node.free_symbols == {y, a}
    assert str(node) == "inv[Rx](y)"
    assert float(InverseLaw(sp.Float(2.0), f, f**3, 0, "Rx").evalf()) == \
        pytest.approx(np.cbrt(2.0), rel=1e-15)


# == the exact engine: an inverse of a constant is affine ==================================
def test_inverse_of_a_constant_input_keeps_the_mode_affine():
    """V across ``Rx: e = f + sin(f)`` and across R1 + L: the mode is affine (the inverse is
    a constant), so auto picks the exact engine; i_L -> V/R1."""
    m = Model("par")
    m.parameters(V=2.0, L=0.5, R1=1.0)
    m.Se("V", "V"); m.junction0("n"); m.R("Rx", law="e = f + sin(f)")
    m.junction1("j"); m.R("R1", "R1"); m.I("L", "L")
    m.bonds("V -> n", "n -> Rx", "n -> j", "j -> R1", "j -> L")
    res = simulate(m.spec(), 1.0, samples=5)
    assert_balanced(res)
    assert res.stats["engine"] == "exact"
    fx = inverse_ref(lambda x: x + math.sin(x), 2.0)
    assert res.final["Rx.f"] == pytest.approx(fx, rel=1e-14)
    assert res.mean("Rx.f") == pytest.approx(fx, rel=1e-14)
    i_end = 2.0 * (1 - math.exp(-1.0 / 0.5))
    assert res.final["L.f"] == pytest.approx(i_end, rel=1e-12)
    assert res.ledger.dissipated["Rx"] == pytest.approx(2.0 * fx, rel=1e-12)


# == laws that are not invertible: errors naming the element ==================================
SQUARE = """\
bondgraph: 1
name: square
parameters:
  V: 2.0
elements:
  V: {type: Se, value: V}
  Rx: {type: R, law: e = f^2}
bonds:
  - V -> Rx
"""


def test_square_law_is_an_error_naming_the_element(tmp_path, capsys):
    path = tmp_path / "square.yaml"
    path.write_text(SQUARE)
    code, _, err = run_cli(capsys, "simulate", str(path), "--t-end", "0.1")
    assert code == 2, err
    assert "square.yaml:7: element 'Rx'" in nocol(err)
    assert "is not monotone" in err and "inverse is ambiguous" in err
    assert "internal error" not in err


@pytest.mark.parametrize("law", ["e = sin(f)", "e = f^3 - a*f"])
def test_a_law_not_monotone_at_the_run_numbers_is_an_error(law):
    spec = source_into_r(law, a=0.5)
    with pytest.raises(ModelError, match=r"element 'Rx'.*not monotone"):
        simulate(spec, 0.1, samples=3)


def test_monotone_at_these_numbers_is_fine():
    """``e = f^3 - a f`` is monotone for a <= 0: the same structure runs at a = -0.5."""
    res = simulate(source_into_r("e = f^3 - a*f", a=-0.5), 0.1, samples=3)
    assert_balanced(res)
    ref = inverse_ref(lambda x: x**3 + 0.5 * x, 2.0)
    assert res.final["Rx.f"] == pytest.approx(ref, rel=1e-14)


def test_out_of_range_at_a_constant_argument_is_an_error():
    """A bounded monotone law (|e| < 1.1) under 2 V: no solution, said up front."""
    spec = source_into_r("e = tanh(f) + 0.1*tanh(f/10)")
    with pytest.raises(ModelError, match=r"element 'Rx'.*solved for f at e = 2, has no "
                                         r"unique real solution"):
        simulate(spec, 0.1, samples=3)


RC_BOUNDED = """\
bondgraph: 1
name: rc_bounded
parameters:
  V: 2.0
  C: 1.0
elements:
  V: {type: Se, value: V}
  j: {type: "1"}
  Rb: {type: R, law: e = tanh(f) + 0.1*tanh(f/10)}
  C: {type: C, value: C}
bonds:
  - V -> j
  - j -> Rb
  - j -> C
"""


def test_out_of_range_during_the_run_fails_naming_the_element(tmp_path, capsys):
    """The argument depends on the state: not checkable up front. The run stops (NaN, with
    the time and the mode) and a warning names the element and the value."""
    path = tmp_path / "rc.yaml"
    path.write_text(RC_BOUNDED)
    code, _, err = run_cli(capsys, "simulate", str(path), "--t-end", "0.1")
    assert code == 1, err
    assert "warning: element 'Rb': its law has no unique real solution for f at e = 2" in err
    assert "the run failed" in err and "non-finite" in err
    with pytest.warns(LawInversionWarning, match="element 'Rb'"):
        res = simulate(loads(RC_BOUNDED), 0.1, samples=3)
    assert not res.success


def test_a_law_inside_its_range_warns_nothing():
    import warnings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = simulate(loads(RC_BOUNDED.replace("V: 2.0", "V: 0.5")), 2.0, samples=5)
        with_warnings = [w for w in caught if issubclass(w.category, LawInversionWarning)]
    assert_balanced(res)
    assert not with_warnings


# == what a user reads ==========================================================================
RC_SIN = """\
bondgraph: 1
name: rc_sin
parameters:
  V: 2.0
  C: 1.0
elements:
  V: {type: Se, value: V}
  j: {type: "1"}
  R: {type: R, law: e = f + sin(f)}
  C: {type: C, value: C}
bonds:
  - V -> j
  - j -> R
  - j -> C
"""


def test_bg_equations_prints_the_implicit_inverse(tmp_path, capsys):
    path = tmp_path / "rc_sin.yaml"
    path.write_text(RC_SIN)
    code, out, err = run_cli(capsys, "equations", str(path))
    assert code == 0, err
    assert "C de_C/dt = inv[R](V - e_C)" in out
    code, out, err = run_cli(capsys, "equations", str(path), "--format", "latex")
    assert code == 0 and r"\operatorname{inv}_{\mathrm{R}}\left(V - e_{C}\right)" in out
    code, out, err = run_cli(capsys, "equations", str(path), "--format", "json")
    assert code == 0 and '"R.f": "inv[R](V.e - q_C/C)"' in out


def test_cached_code_runs_without_sympy(tmp_path):
    """The disk cache holds the solver as plain numpy code: a second compiler loads it, and
    the file names no sympy."""
    spec = loads(RC_SIN)
    first = simulate(spec, 1.0, samples=5, compiler=Compiler(cache_dir=str(tmp_path)))
    second = simulate(spec, 1.0, samples=5, compiler=Compiler(cache_dir=str(tmp_path)))
    assert_balanced(second)
    assert second.stats["n_modes_loaded"] == 1 and second.stats["n_modes_derived"] == 0
    np.testing.assert_array_equal(first["R.f"], second["R.f"])
    texts = [p.read_text() for p in tmp_path.rglob("*.py")]
    assert texts and all("sympy" not in t for t in texts)
    assert sum(t.count("def _bg_inverse_law(") for t in texts) == 1   # once per mode


# == the generated solver itself ================================================================
def solver():
    space = compile_source(HELPERS["inverse_law"])
    return space["_bg_inverse_law"], space["_bg_inverse_failed"]


LAWS = {
    "cube": (lambda x: x**3, lambda x: 3 * x**2, np.cbrt),
    "x + sin x": (lambda x: x + np.sin(x), lambda x: 1 + np.cos(x), None),
    "1e-3 x + x^5": (lambda x: 1e-3 * x + x**5, lambda x: 1e-3 + 5 * x**4, None),
    "sinh": (np.sinh, np.cosh, np.arcsinh),
    "-(x + x^3)": (lambda x: -x - x**3, lambda x: -1 - 3 * x**2, None),
    "shifted cube": (lambda x: (x - 1)**3 + 2, lambda x: 3 * (x - 1)**2,
                     lambda y: 1 + np.cbrt(y - 2)),
    "exponential": (lambda x: 1e-12 * np.expm1(x / 0.025), lambda x: 4e-11 * np.exp(x / 0.025),
                    lambda y: 0.025 * np.log1p(y / 1e-12)),
}


@pytest.mark.parametrize("name", sorted(LAWS))
def test_solver_over_twenty_decades(name):
    """Scalar and vectorised paths agree with the reference to 1e-13 for y over
    +-(1e-12 .. 1e8) (the exponential law: its range, y > -1e-12)."""
    inv, failed = solver()
    g, dg, exact = LAWS[name]
    rng = np.random.default_rng(7)
    y = np.sign(rng.normal(size=150)) * 10.0**rng.uniform(-12, 8, 150)
    if name == "exponential":
        y = np.abs(y)
    y = np.concatenate([y, [0.0, 1.0, -1.0] if name != "exponential" else [0.0, 1.0]])
    with np.errstate(all="ignore"):
        vec = inv(g, dg, y, 0)
        sca = np.array([inv(g, dg, v, 0) for v in y])
        ref = exact(y) if exact is not None else np.array([inverse_ref(g, v, -1e9, 1e9)
                                                          for v in y])
    assert not failed
    np.testing.assert_allclose(vec, ref, rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(sca, vec, rtol=1e-15, atol=1e-300)


def test_solver_returns_nan_where_there_is_no_unique_root():
    inv, failed = solver()
    square = (lambda x: x**2, lambda x: 2 * x)
    assert math.isnan(inv(*square, 4.0, 3))          # +-2: a root on both sides of 0
    assert math.isnan(inv(*square, -1.0, 3))         # none
    bounded = (np.tanh, lambda x: 1 - np.tanh(x)**2)
    out = inv(*bounded, np.array([0.5, 2.0, -3.0]), 5)
    assert out[0] == pytest.approx(math.atanh(0.5), rel=1e-14) and np.isnan(out[1:]).all()
    assert failed == [(3, 4.0), (3, -1.0), (5, 2.0)]
    assert math.isnan(inv(*square, float("nan"), 3)) and len(failed) == 3   # NaN in: no report


def test_generated_code_is_plain_numpy():
    """The node prints to a call of the helper with lambdas; the element appears by its
    index only (no model text in generated code)."""
    from bondgraph.numcode import function_source
    f, y, a = sp.Dummy("f"), sp.Symbol("y.e", real=True), sp.Symbol("a", real=True)
    node = InverseLaw(y, f, a * f + sp.sin(f), 4, "Rx; import os")
    src = function_source("fn", (y, a), [node, node**2], cse=True)
    assert "Rx" not in src and "sympy" not in src
    assert "_bg_inverse_law(lambda _xi: " in src and ", 4)" in src
    fn = compile_source(src)["fn"]
    x, x2 = fn(np.array([0.5, 2.0]), 1.0)
    np.testing.assert_allclose(x + np.sin(x), [0.5, 2.0], rtol=1e-15)
    np.testing.assert_allclose(x2, x**2)
