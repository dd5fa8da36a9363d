"""Storages slaved to a source in every mode are not carried as states of a switched model."""
import os

import numpy as np
import pytest

from bondgraph import load, simulate
from bondgraph.causality import assign_causality, source_fixed_storages
from bondgraph.graph import build_graph
from bondgraph.model import Model

BRAKING = os.path.join(os.path.dirname(__file__), "..", "models", "pwm_braking.yaml")


def _graph(build):
    m = Model("t")
    m.parameters(E=1.0, w=1.0, J=1.0, C=1.0, R=1.0, L=1.0, k=2.0, f=1e3, D=0.5)
    build(m)
    return build_graph(m.spec())


def test_inertia_at_imposed_speed_through_a_gyrator():
    def build(m):
        m.Sf("w", "w"); m.junction1("shaft"); m.I("J", "J"); m.R("b", "R"); m.GY("k", "k")
        m.junction1("coil"); m.I("L", "L"); m.R("Rm", "R")
        m.bonds("w -> shaft", "shaft -> J", "shaft -> b", "shaft -> k", "k -> coil",
                "coil -> L", "coil -> Rm")
    # J shares the imposed flow; L gets the gyrated effort, it stays a state
    assert source_fixed_storages(_graph(build)) == ("J",)


def test_capacitor_across_an_effort_source_and_a_transformer():
    def build(m):
        m.Se("E", "E"); m.junction0("n"); m.C("C", "C"); m.TF("tf", "k"); m.junction0("m")
        m.C("C2", "C"); m.R("R", "R")
        m.bonds("E -> n", "n -> C", "n -> tf", "tf -> m", "m -> C2", "m -> R")
    assert source_fixed_storages(_graph(build)) == ("C", "C2")


def test_nothing_is_slaved_through_a_switched_junction():
    def build(m):
        m.Sf("w", "w"); m.junction1("s", switch="S"); m.I("J", "J"); m.R("R", "R")
        m.switch("S", "pwm", frequency="f", duty="D")
        m.bonds("w -> s", "s -> J", "s -> R")
    bg = _graph(build)
    assert source_fixed_storages(bg) == ()
    # ... although it is derivative while the switch is on (and forced to zero when off)
    assert assign_causality(bg, {"S": True}).storage["J"].value == "derivative"


def test_a_summed_variable_does_not_slave():
    """A flow source into a 0-junction imposes no common variable there (a 0-junction's is
    its effort): whatever SCAP later fixes downstream is a sum of flows, not the source's."""
    def build(m):
        m.Sf("w", "w"); m.junction0("n"); m.R("R", "R"); m.I("L", "L"); m.C("C", "C")
        m.junction1("j")
        m.bonds("w -> n", "n -> R", "n -> j", "j -> L", "j -> C")
    assert source_fixed_storages(_graph(build)) == ()


def test_braking_run_keeps_the_inertia_energy_and_balances():
    spec = load(BRAKING)
    res = simulate(spec, 0.002, overrides={"f_pwm": 25600.0}, solver="exact")
    assert "p_Jeq" not in res.signals and "p_Lm" in res.signals
    p = {q.name: q.value for q in spec.parameters if isinstance(q.value, float)}
    k = np.sqrt(p["L1"] ** 2 + p["L2"] ** 2 - 2 * p["L1"] * p["L2"] * np.cos(
        p["alpha_o"] - p["theta_k"])) / (p["L1"] * p["L2"] * np.sin(p["alpha_o"] - p["theta_k"]))
    Jeq = p["Jk"] + (p["ml"] + p["Jm"] / p["kl"] ** 2) / k ** 2          # eq. 6
    np.testing.assert_allclose(res["Jeq.E"], 0.5 * Jeq * p["omega_k"] ** 2, rtol=1e-12)
    led = res.ledger
    assert abs(led.residual) <= 1e-9 * led.total_supplied
    assert led.stored["Jeq"] == pytest.approx(0.0, abs=1e-12)
