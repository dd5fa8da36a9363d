"""Causality and symbolic equations on small circuits with hand-derived answers."""
import pytest
import sympy as sp

from bondgraph import AlgebraicLoopError, Model, assign_causality, build_graph, derive
from bondgraph.causality import StorageCausality
from bondgraph.equations import sym

R, R1, R2, R3, L, C1, C2 = (sym(n) for n in ("R", "R1", "R2", "R3", "L", "C1", "C2"))
E = sym("E.e")      # the input of effort source 'E': its own effort, not the parameter 'E'


def divider_with_inductor(r2_law=None):
    """E -[R1]- node n -[R2 to ground]; n -[R3 + L]: an R-field inside a loop."""
    m = Model("loop")
    m.parameters(E=10.0, R1=1.0, R2=2.0, R3=3.0, L=0.1, f0=1.0)
    m.Se("E", "E")
    m.junction1("a")
    m.R("R1", "R1")
    m.junction0("n")
    if r2_law:
        m.R("R2", law=r2_law)
    else:
        m.R("R2", "R2")
    m.junction1("b")
    m.R("R3", "R3")
    m.I("L", "L")
    m.bonds("E -> a", "a -> R1", "a -> n", "n -> R2", "n -> b", "b -> R3", "b -> L")
    return m.spec()


def test_linear_algebraic_loop_matches_thevenin_equivalent():
    eq = derive(divider_with_inductor())
    assert eq.algebraic_loops, "SCAP's arbitrary choice on R1 must close a loop here"
    i = eq.states[0].symbol / L
    thevenin = E * R2 / (R1 + R2) - (R1 * R2 / (R1 + R2) + R3) * i
    assert sp.simplify(eq.rhs[0] - thevenin) == 0


def test_nonlinear_algebraic_loop_without_closed_form_is_reported():
    with pytest.raises(AlgebraicLoopError, match=r"nonlinear algebraic loop through .*R1"):
        derive(divider_with_inductor(r2_law="e = R2*f + f0*tanh(f)^3*exp(f)"))


def test_nonlinear_resistor_law_in_resistance_form():
    m = Model("nl"); m.parameters(E=1.0, R0=2.0, f0=0.5, L=0.1)
    m.Se("E", "E"); m.junction1("j"); m.R("R", law="e = R0*tanh(f/f0)"); m.I("L", "L")
    m.bonds("E -> j", "j -> R", "j -> L")
    eq = derive(m.spec())
    p = eq.states[0].symbol
    R0, f0 = sym("R0"), sym("f0")
    assert sp.simplify(eq.rhs[0] - (E - R0 * sp.tanh(p / L / f0))) == 0
    assert sp.simplify(eq.dissipators["R"] - R0 * sp.tanh(p / L / f0) * p / L) == 0


def test_nonlinear_capacitor_law_and_its_stored_energy():
    m = Model("nlc"); m.parameters(E=1.0, R=1.0, k=2.0)
    m.Se("E", "E"); m.junction1("j"); m.R("R", "R"); m.C("C", law="e = k*q^3")
    m.bonds("E -> j", "j -> R", "j -> C")
    eq = derive(m.spec())
    q, k = eq.states[0].symbol, sym("k")
    assert sp.simplify(eq.rhs[0] - (E - k * q**3) / R) == 0
    assert sp.simplify(eq.storages["C"] - k * q**4 / 4) == 0


def test_two_capacitors_in_parallel_give_derivative_causality():
    """E -R- node with C1 || C2: one state; the reduced capacitance is C1 + C2."""
    m = Model("cc"); m.parameters(E=1.0, R=1.0, C1=1.0, C2=2.0)
    m.Se("E", "E"); m.junction1("j"); m.R("R", "R"); m.junction0("n")
    m.C("C1", "C1"); m.C("C2", "C2")
    m.bonds("E -> j", "j -> R", "j -> n", "n -> C1", "n -> C2")
    bg = build_graph(m.spec())
    c = assign_causality(bg)
    assert c.storage["C1"] is StorageCausality.INTEGRAL
    assert c.storage["C2"] is StorageCausality.DERIVATIVE
    eq = derive(m.spec())
    q1 = eq.states[0].symbol
    v = q1 / C1
    # Total charge obeys dQ/dt = (E - v)/R with Q = (C1 + C2) v, so dq1/dt = C1 dv/dt.
    assert sp.simplify(eq.rhs[0] - C1 * (E - v) / (R * (C1 + C2))) == 0
    assert sp.simplify(eq.storages["C2"] - C2 * v**2 / 2) == 0


def test_transformer_and_gyrator_conventions():
    """TF: e1 = m e2, f2 = m f1. GY: e1 = r f2, e2 = r f1."""
    m = Model("tg"); m.parameters(E=1.0, n=3.0, r=2.0, R=5.0)
    m.Se("E", "E"); m.TF("tf", "n"); m.GY("gy", "r"); m.R("R", "R")
    m.bonds("E -> tf", "tf -> gy", "gy -> R")
    eq = derive(m.spec())
    n, r = sym("n"), sym("r")
    # E at port 1 of TF -> e2 = E/n at GY port 1 -> f2 of GY = e1/r; R: e = R f.
    assert sp.simplify(eq.observed["R.f"] - E / n / r) == 0
    assert sp.simplify(eq.observed["gy.e2"] - R * E / (n * r)) == 0
    assert sp.simplify(eq.observed["tf.f1"] - eq.observed["tf.f2"] / n) == 0
    # power is conserved through both two-ports
    assert sp.simplify(eq.supplies["E"] - eq.dissipators["R"]) == 0


def test_flow_source_forcing_an_inductor_is_derivative_causality():
    """Sf drives L: no state remains; L's effort is L df/dt of the imposed flow."""
    m = Model("sfl"); m.parameters(w=2.0, I0=1.0, L=0.5)
    m.Sf("S", "I0*sin(w*t)"); m.junction1("j"); m.I("L", "L")
    m.bonds("S -> j", "j -> L")
    eq = derive(m.spec())
    assert eq.states == () and eq.derivative_storages == ("L",)
    t, w, I0 = sym("t"), sym("w"), sym("I0")
    assert sp.simplify(eq.observed["L.e"] - L * I0 * w * sp.cos(w * t)) == 0
