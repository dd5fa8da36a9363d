"""`bg equations` in the paper's form: eqs. 9-10 in named quantities (bondgraph.paperform).

The printed rows and named quantities are checked symbolically (``simplify(a - b) == 0``)
against the independent references of tests/reference/knee.py: the definitions against
eqs. 5-8, the rows, names substituted back, against eq. 9 and Lagrange's exact form of
eq. 10. The expected rows are written here from the paper, never copied from the output.
"""
import json
import os

import pytest
import sympy as sp

from bondgraph import load, paper_form
from tests.helpers import run_cli
from bondgraph.model import Model
from tests.reference import knee as ref

MODELS = os.path.join(os.path.dirname(__file__), "..", "models")
FULL = os.path.join(MODELS, "knee_full.yaml")
REDUCED = os.path.join(MODELS, "knee_reduced.yaml")
S = ref.paper_symbols()
EQ9 = "Lm di/dt = V - Rm i - keq omega"
EQ10_EXACT = "Jeq domega/dt = tau_ext - beq omega + keq i - 1/2 Jeq' omega^2"


def zero(expr):
    return sp.simplify(expr) == 0


def to_paper(expr):
    """The form's symbols (real) as the reference's; an input 'V.e' as the paper's V."""
    names = vars(S)
    expr = sp.sympify(expr)
    return expr.xreplace({s: names[s.name.removesuffix(".e")] for s in expr.free_symbols
                          if s.name.removesuffix(".e") in names})


def r(name):
    return sp.Symbol(name, real=True)


@pytest.fixture(scope="module")
def full():
    return paper_form(load(FULL))


@pytest.fixture(scope="module")
def reduced():
    return paper_form(load(REDUCED))


def named(form):
    return {n.name: n for n in form.named}


def lhs_rhs(row):
    (lead, var), = row.lhs
    return lead, var, row.expr


# -- knee_full: the rows as written ---------------------------------------------------------

def test_full_variables_are_the_papers(full):
    """i = p_Lm/Lm and omega = p_Jk/Jk ('state: true' on Jk), named from the units."""
    assert [(str(v), st.name, str(x)) for v, st, _, x in full.variables] == \
        [("i", "p_Lm", "p_Lm/Lm"), ("omega", "p_Jk", "p_Jk/Jk")]
    assert [rw.state for rw in full.rows] == ["p_Lm", "p_Jk", "theta_k"]


def test_full_rows_read_as_eq9_and_exact_eq10(full):
    """Written with the named symbols: Lm di/dt = V - Rm i - keq omega and
    Jeq domega/dt = tau_ext - beq omega + keq i - 1/2 Jeq' omega^2; dtheta_k/dt = omega."""
    n = named(full)
    i, w, V, tau = r("i"), r("omega"), r("V.e"), r("tau_ext.e")
    Jeq, beq, keq, dJ = (n[k].symbol for k in ("Jeq", "beq", "keq", "Jeq'"))
    lead, var, rhs = lhs_rhs(full.rows[0])
    assert (lead, var) == (r("Lm"), i) and zero(rhs - (V - r("Rm") * i - keq * w))
    lead, var, rhs = lhs_rhs(full.rows[1])
    assert (lead, var) == (Jeq, w)
    assert zero(rhs - (tau - beq * w + keq * i - sp.Rational(1, 2) * dJ * w**2))
    lead, var, rhs = lhs_rhs(full.rows[2])
    assert (lead, var) == (1, r("theta_k")) and rhs == w


def test_full_named_quantities_are_eqs_5_to_8(full):
    """k_theta (eq. 5, the MTF's modulus), Jeq (6), beq (7), keq (8) and Jeq' = dJeq/dtheta."""
    n = named(full)
    assert n["k_theta"].kind == "modulus"
    assert n["k_theta"].symbol == sp.Function("k_theta", real=True)(r("theta_k"))
    assert zero(to_paper(n["k_theta"].definition) - ref.paper_k_theta(S))
    for name, want in (("Jeq", ref.paper_Jeq(S)), ("beq", ref.paper_beq(S)),
                       ("keq", ref.paper_keq(S))):
        assert n[name].args == (r("theta_k"),)
        assert zero(to_paper(full.expand(n[name].symbol)) - want), name
    # written in k_theta, not expanded: Jeq = Jk + (ml + Jm/kl^2)/k_theta^2
    k = n["k_theta"].symbol
    assert zero(n["Jeq"].definition - (r("Jk") + (r("ml") + r("Jm") / r("kl")**2) / k**2))
    assert zero(n["keq"].definition - r("kt") / (r("kl") * k))
    dJ = to_paper(full.expand(n["Jeq'"].symbol))
    assert zero(dJ - sp.diff(ref.paper_Jeq(S), S.theta_k)) and not zero(dJ)


def test_full_rows_with_names_substituted_are_eq9_and_lagrange(full):
    """Each row, divided by its leading coefficient, names substituted back: eq. 9
    exactly, and Lagrange's domega/dt, which differs from eq. 10 by -1/2 Jeq' w^2/Jeq."""
    rates = []
    for row in full.rows[:2]:
        lead, _, rhs = lhs_rhs(row)
        rates.append(to_paper(full.expand(rhs / lead)))
    didt, dwdt = ref.lagrange_full_knee(S)
    assert zero(rates[0] - ref.paper_eq9_didt(S)) and zero(rates[0] - didt)
    assert zero(rates[1] - dwdt)
    assert not zero(rates[1] - ref.paper_eq10_domegadt(S))


# -- knee_reduced: the model's own derived parameters -----------------------------------------

def test_reduced_rows_read_as_eq9_and_eq10(reduced):
    """Jeq, beq and keq are derived parameters of knee_reduced.yaml: the rows use them."""
    i, w, V, tau = r("i"), r("omega"), r("V.e"), r("tau_ext.e")
    Jeq, beq, keq = r("Jeq"), r("beq"), r("keq")
    lead, var, rhs = lhs_rhs(reduced.rows[0])
    assert (lead, var) == (r("Lm"), i) and zero(rhs - (V - r("Rm") * i - keq * w))
    lead, var, rhs = lhs_rhs(reduced.rows[1])
    assert (lead, var) == (Jeq, w) and zero(rhs - (tau - beq * w + keq * i))
    n = named(reduced)
    assert {n[k].kind for k in ("Jeq", "beq", "keq", "k_theta")} == {"parameter"}
    for name, want in (("Jeq", ref.paper_Jeq(S)), ("beq", ref.paper_beq(S)),
                       ("keq", ref.paper_keq(S))):
        assert zero(to_paper(reduced.expand(r(name))) - want), name
    assert zero(to_paper(reduced.expand(rhs / lead)) - ref.paper_eq10_domegadt(S))


# -- the naming rule is generic -----------------------------------------------------------------

def rack_and_pinion():
    """Not the knee: a motor (GY G) drives a pinion (Jy, damper dy) that moves a cart (Mx,
    damper dx) through a modulated transformer n(s), s the cart's travel."""
    m = Model("cart")
    m.parameters(E=1.0, Ra=1.0, G=0.1, dy=0.01, dx=2.0, n0=10.0, c=0.5, Fx=0.0)
    for name, value, unit in (("La", 1e-3, "H"), ("Jy", 1e-4, "kg m^2"), ("Mx", 3.0, "kg")):
        m.parameter(name, value, unit=unit)
    m.signal("s", integral_of="cart")
    m.Se("E", "E"); m.junction1("coil"); m.R("Ra", "Ra"); m.I("La", "La")
    m.GY("G", "G"); m.junction1("pinion"); m.I("Jy", "Jy"); m.R("dy", "dy")
    m.MTF("n", "n0*(1 + c*s^2)"); m.junction1("cart")
    m.I("Mx", "Mx", state=True); m.R("dx", "dx"); m.Se("Fx", "Fx")
    m.bonds("E -> coil", "coil -> Ra", "coil -> La", "coil -> G", "G -> pinion",
            "pinion -> Jy", "pinion -> dy", "pinion -> n", "n -> cart", "cart -> Mx",
            "cart -> dx", "Fx -> cart")
    return m.spec()


def test_naming_rule_is_generic():
    """Names from the model's own elements: Meq (the row of Mx), deq (first damper in
    it, dy), Geq (the gyrator G), Meq'. Definitions derived by hand: the cart speed
    v = n(s) w_pinion, so T = 1/2 (Mx + Jy/n^2) v^2, dampers dx + dy/n^2, force G i/n."""
    form = paper_form(rack_and_pinion())
    assert [str(v) for v, *_ in form.variables] == ["i", "v"]
    n = named(form)
    nf = n["n"].symbol
    i, v, s = r("i"), r("v"), r("s")
    assert zero(n["n"].definition - r("n0") * (1 + r("c") * s**2))
    assert zero(n["Meq"].definition - (r("Mx") + r("Jy") / nf**2))
    assert zero(n["deq"].definition - (r("dx") + r("dy") / nf**2))
    assert zero(n["Geq"].definition - r("G") / nf)
    assert zero(n["Meq'"].definition - sp.diff(r("Mx") + r("Jy") / nf**2, s))
    lead, _, rhs = lhs_rhs(form.rows[0])
    assert lead == r("La") and zero(rhs - (r("E.e") - r("Ra") * i - r("Geq") * v))
    lead, _, rhs = lhs_rhs(form.rows[1])
    assert lead == r("Meq")
    assert zero(rhs - (r("Fx.e") - r("deq") * v + r("Geq") * i -
                       sp.Rational(1, 2) * sp.Symbol("Meq'", real=True) * v**2))
    assert "  Meq dv/dt = Fx - deq v + Geq i - 1/2 Meq' v^2" in form.text().splitlines()


def test_nonlinear_storage_has_no_paper_form(capsys):
    """A C with a law e = k q^3 has no capacitance: the state equations are printed."""
    m = Model("nl"); m.parameters(E=2.0, R=5.0, k=2.0)
    m.Se("E", "E"); m.junction1("j"); m.R("R", "R"); m.C("C", law="e = k*q^3")
    m.bonds("E -> j", "j -> R", "j -> C")
    assert paper_form(m.spec()) is None


# -- through the command line ---------------------------------------------------------------

run = run_cli          # (exit status, stdout, stderr) of bg in-process


def test_cli_text_prints_eq9_and_exact_eq10(capsys):
    code, out, err = run(capsys, "equations", FULL)
    assert code == 0 and err == ""
    lines = [x.strip() for x in out.splitlines()]
    assert EQ9 in lines and EQ10_EXACT in lines and "dtheta_k/dt = omega" in lines
    assert "states: p_Lm, p_Jk, theta_k" in lines
    assert "eliminated (derivative causality): Jm, ml" in lines
    heads = [x.split(" = ")[0] for x in lines]
    for head in ("k_theta(theta_k)", "Jeq(theta_k)", "beq(theta_k)", "keq(theta_k)", "Jeq'"):
        assert head in heads, head
    assert not any("sin" in x for x in lines if not x.startswith("k_theta(theta_k) = "))


def test_cli_text_reduced(capsys):
    code, out, _ = run(capsys, "equations", REDUCED)
    lines = [x.strip() for x in out.splitlines()]
    assert code == 0 and EQ9 in lines
    assert "Jeq domega/dt = tau_ext - beq omega + keq i" in lines


def test_cli_latex(capsys):
    code, out, _ = run(capsys, "equations", FULL, "--format", "latex")
    assert code == 0
    assert r"Lm \frac{di}{dt} &= V - Rm i - keq \omega" in out
    assert (r"Jeq \frac{d\omega}{dt} &= \tau_{ext} - beq \omega + keq i - \frac{1}{2} Jeq' "
            r"\omega^{2}") in out
    assert out.count(r"\begin{aligned}") == out.count(r"\end{aligned}") == 2
    assert all(x.startswith(("%", r"\begin", r"\end", "  ")) for x in out.splitlines())


def test_cli_json_keeps_its_fields_and_adds_the_paper_form(capsys):
    code, out, _ = run(capsys, "equations", FULL, "--format", "json")
    assert code == 0
    doc = json.loads(out)
    for key in ("model", "mode", "states", "inputs", "parameters", "rhs", "observed",
                "derivative_storages", "algebraic_loops"):
        assert key in doc
    assert list(doc["rhs"]) == ["p_Lm", "p_Jk", "theta_k"]
    pf = doc["paper_form"]
    assert EQ9 in [x.strip() for x in pf["text"]]
    # the definitions are sympy strings: eqs. 6-8 once k_theta(theta_k) is eq. 5
    k = sp.Function("k_theta")
    defs = {n["name"]: sp.sympify(n["definition"], locals={"k_theta": k})
            for n in pf["named"] if n["kind"] != "derivative"}
    kth = {k(sp.Symbol("theta_k")): ref.paper_k_theta(S)}
    for name, want in (("Jeq", ref.paper_Jeq(S)), ("beq", ref.paper_beq(S)),
                       ("keq", ref.paper_keq(S))):
        assert zero(to_paper(defs[name].xreplace(kth)) - want), name


def test_cli_text_without_paper_form_prints_the_state_equations(capsys, tmp_path):
    path = tmp_path / "nl.yaml"
    path.write_text("bondgraph: 1\nname: nl\nparameters: {E: 2.0, R: 5.0, k: 2.0}\n"
                    "elements:\n  E: {type: Se, value: E}\n  j: {type: '1'}\n"
                    "  R: {type: R, value: R}\n  C: {type: C, law: e = k*q^3}\n"
                    "bonds: [E -> j, j -> R, j -> C]\n")
    code, out, _ = run(capsys, "equations", str(path))
    assert code == 0 and "dq_C/dt = " in out
