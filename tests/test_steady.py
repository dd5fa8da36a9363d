"""Periodic steady states (``bondgraph.steady``, ``bg steady``) against closed forms and
against long runs.

- A PWM-switched RL load with a freewheeling diode (a buck without its capacitor):
  in continuous conduction (an ideal diode) the steady current's minimum and maximum are
  ``V/R (1 - e^{-dT/tau}) / (1 - e^{-T/tau})`` and that times ``e^{-(1-d)T/tau}``, and
  its mean is ``d V / R`` exactly; in discontinuous conduction (a forward drop) the current
  starts every period at 0, and its mean is the closed-form integral written out below.
- Fig. 7's damping as steady states, at continuous and discontinuous points, against the
  last period of long runs from the model's own initial state (the capacitor made so
  large that a long run holds it too).
- A state that never settles (the 10 F ultracapacitor) is refused with the advice to hold
  it, and what cannot have a period (no PWM, a table switch) is a located error.
Every run's energy balance closes over the steady period.
"""
from __future__ import annotations

import json
import math
import os

import pytest

from bondgraph import ModelError, load, loads, simulate
from bondgraph.analysis import run_damping
from bondgraph.reproduction import FIG7
from bondgraph.steady import SteadyStateError, common_period, periodic_steady_state
from tests.helpers import run_cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BRAKING = os.path.join(ROOT, "models", "pwm_braking.yaml")

V, R, L, F = 10.0, 2.0, 1e-3, 1000.0
BUCK = """bondgraph: 1
name: pwm_rl
parameters: {V: 10.0, R: 2.0, L: 1e-3, f: 1000.0, d: 0.3, Vf: 0.0, Rd: 0.0, i0: 0.0}
switches:
  Q: {kind: pwm, frequency: f, duty: d}
elements:
  V:    {type: Se, value: V, at: n}
  n:    {type: "0"}
  Q:    {type: "1", switch: Q, between: [n, m]}
  m:    {type: "0"}
  D:    {type: diode, anode: ground, cathode: m, V_f: Vf, R_d: Rd}
  load: {type: "1", between: [m, ground]}
  R:    {type: R, value: R, at: load}
  L:    {type: I, value: L, initial: L*i0, at: load}
"""


def _balanced(ss, tol=1e-9):
    led = ss.result.ledger
    assert abs(led.residual) <= tol * led.scale, led.as_dict()


@pytest.mark.parametrize("d", [0.3, 0.7])
def test_continuous_conduction_has_the_closed_form_ripple_and_mean(d):
    ss = periodic_steady_state(loads(BUCK, file="b.yaml"), overrides={"d": d})
    T, tau = 1.0 / F, L / R
    i_max = V / R * (1 - math.exp(-d * T / tau)) / (1 - math.exp(-T / tau))
    i_min = i_max * math.exp(-(1 - d) * T / tau)
    res = ss.result
    assert ss.converged and ss.period == pytest.approx(T, rel=1e-15)
    assert ss.initial["p_L"] / L == pytest.approx(i_min, rel=1e-9)
    assert res.min("L.f") == pytest.approx(i_min, rel=1e-9)
    assert res.max("L.f") == pytest.approx(i_max, rel=1e-9)
    assert res.mean("L.f") == pytest.approx(d * V / R, rel=1e-9)     # <v_L> = 0
    assert res.final["L.f"] == pytest.approx(i_min, rel=1e-9)        # it is periodic
    _balanced(ss)


def test_discontinuous_conduction_starts_every_period_at_zero():
    d, Vf = 0.3, 5.0
    ss = periodic_steady_state(loads(BUCK, file="b.yaml"),
                               overrides={"d": d, "Vf": Vf, "i0": 2.0})
    T, tau = 1.0 / F, L / R
    i1 = V / R * (1 - math.exp(-d * T / tau))
    t_z = tau * math.log(1 + i1 * R / Vf)
    assert t_z < (1 - d) * T                                          # discontinuous
    charge = V / R * (d * T - tau * (1 - math.exp(-d * T / tau))) + \
        (i1 + Vf / R) * tau * (1 - math.exp(-t_z / tau)) - Vf / R * t_z
    res = ss.result
    assert ss.converged
    assert abs(ss.initial["p_L"]) <= 1e-9 * L * i1
    assert res.max("L.f") == pytest.approx(i1, rel=1e-9)
    assert res.mean("L.f") == pytest.approx(charge / T, rel=1e-8)
    _balanced(ss)


def _long_run_damping(overrides, f):
    T = 1.0 / f
    periods = max(3, math.ceil(0.006 / T))           # 30 electrical time constants
    t_end = periods * T
    res = simulate(load(BRAKING), t_end, overrides=overrides, window=(t_end - T, t_end),
                   samples=3)
    assert res.success, res.message
    return run_damping(res, "omega_k"), res      # at the knee (the ratio cancels)


@pytest.mark.parametrize("f, d", [(25600.0, 0.5), (25600.0, 0.2), (100.0, 0.5), (1600.0, 0.35)],
                         ids=["continuous", "discontinuous", "settling", "mid"])
def test_fig7_damping_as_steady_states_agrees_with_long_runs(f, d):
    over = {**FIG7, "f_pwm": f, "duty": d, "C_uc": 1e9}       # a long run holds it too
    ss = periodic_steady_state(load(BRAKING), overrides=over, hold=["Cuc"])
    b_steady = run_damping(ss.result, "omega_k")
    b_long, long_run = _long_run_damping(over, f)
    assert b_steady == pytest.approx(b_long, rel=1e-7)
    assert ss.result.mean("Lm.f") == pytest.approx(long_run.mean("Lm.f"), rel=1e-6, abs=1e-9)
    # the balance with the model's own 10 F (at 3e10 C, q^2/2C loses the joules to rounding)
    _balanced(periodic_steady_state(load(BRAKING), overrides={**over, "C_uc": 10.0},
                                    hold=["Cuc"]))


def test_a_state_that_never_settles_must_be_held(capsys):
    with pytest.raises(SteadyStateError, match=r"q_Cuc settles over .* hold it .*--hold Cuc"):
        periodic_steady_state(load(BRAKING))
    code, out, err = run_cli(capsys, "steady", BRAKING)
    assert code == 1 and "--hold Cuc" in err and "Traceback" not in err
    code, out, err = run_cli(capsys, "steady", BRAKING, "--hold", "Cuc", "--set", "f_pwm=25600",
                             "--json")
    assert code == 0, err
    summary = json.loads(out)
    st = summary["steady_state"]
    assert st["converged"] and st["held"] == ["q_Cuc"] and st["period"] == 1 / 25600
    assert st["initial"]["q_Cuc"] == pytest.approx(10.0 * 12.0)       # held at C_uc V_uc0
    assert st["drift"]["q_Cuc"] > 0                                    # it charges
    assert abs(summary["energy"]["residual"]) <= 1e-9 * summary["energy"]["total_supplied"]
    code, out, err = run_cli(capsys, "steady", BRAKING, "--hold", "Cuc")
    assert code == 0 and "period 0.00015625 s" in out and "held; gains" in out


def test_what_has_no_period_is_a_clear_error(capsys):
    code, out, err = run_cli(capsys, "steady", os.path.join(ROOT, "models", "knee_full.yaml"))
    assert code == 2 and "needs a PWM switch" in err
    table = BUCK.replace("Q: {kind: pwm, frequency: f, duty: d}",
                         "Q: {kind: table, times: [0, 0.5], states: [1, 0]}")
    with pytest.raises(ModelError, match="table switch Q"):
        periodic_steady_state(loads(table, file="t.yaml"))
    with pytest.raises(ModelError, match="no common period"):
        common_period([{"name": "A", "kind": "pwm", "frequency": 1e3, "duty": 0.5},
                       {"name": "B", "kind": "pwm", "frequency": 1e3 * math.sqrt(2),
                        "duty": 0.5}])
    with pytest.raises(ModelError, match="'Z' is not a state"):
        periodic_steady_state(loads(BUCK, file="b.yaml"), hold=["Z"])
    code, out, err = run_cli(capsys, "steady", BRAKING, "--hold", "Cuc", "--tol", "0")
    assert code == 2 and "--tol" in err


def test_a_far_first_guess_still_lands_on_the_closed_form():
    """The residual is judged on the current iterate's own size, never on the largest
    value seen (a first guess of 1e6 A once made a 1.5e-4 error pass as converged)."""
    d = 0.3
    ss = periodic_steady_state(loads(BUCK, file="b.yaml"), overrides={"d": d, "i0": 1e6})
    T, tau = 1.0 / F, L / R
    i_max = V / R * (1 - math.exp(-d * T / tau)) / (1 - math.exp(-T / tau))
    assert ss.initial["p_L"] / L == pytest.approx(i_max * math.exp(-(1 - d) * T / tau),
                                                  rel=1e-9)
    assert ss.result.mean("L.f") == pytest.approx(d * V / R, rel=1e-9)


@pytest.mark.parametrize("bad", ["f=0", "f=-5", "d=-0.1", "R=-1", "f=nan"])
def test_bad_parameters_are_refused_as_simulate_refuses_them(tmp_path, capsys, bad):
    path = tmp_path / "b.yaml"
    path.write_text(BUCK)
    code, out, err = run_cli(capsys, "steady", str(path), "--set", bad)
    assert code == 2 and "Traceback" not in err and "internal error" not in err, err
    assert "b.yaml:" in err
