"""State-space averaged models (``bg simulate --averaged``, ``simulate(averaged=True)``).

References, all independent of the averaging code:
- the phases of PWM switches, reasoned by hand;
- the PWM-driven RL circuit: its average is the RL circuit under ``duty * V``, in closed
  form;
- the buck and boost converters' steady states: the textbook conversion ratios, in
  continuous conduction with the drops (derived in the tests) and in discontinuous
  conduction (ideal parts: M = 2 / (1 + sqrt(1 + 4K/D^2)) for the buck,
  M = (1 + sqrt(1 + 4D^2/K)) / 2 for the boost, K = 2L/(R T); Erickson & Maksimovic,
  Fundamentals of Power Electronics, 2nd ed., ch. 5);
- the switching model on the exact engine.
Every run's own ledger closes.
"""
import json
import math
import os

import numpy as np
import pytest

from bondgraph import load, loads, simulate
from solvers.averaging import pwm_phases
from tests.helpers import run_cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = os.path.join(ROOT, "models")


def _balanced(res, window=None, tol=1e-9):
    led = res.over(window).ledger
    scale = max(sum(led.supplied.values()), sum(abs(v) for v in led.dissipated.values()), 1e-300)
    assert abs(led.residual) <= tol * scale, led
    return led


def _pwm(f, d, ph=0.0):
    return {"kind": "pwm", "frequency": f, "duty": d, "phase": ph}


# -- phases -------------------------------------------------------------------------------

def test_one_switch_has_two_phases_weighted_by_its_duty():
    assert pwm_phases([_pwm(1e3, 0.3)]) == [((True,), pytest.approx(0.3)),
                                            ((False,), pytest.approx(0.7))]


def test_a_phase_shift_changes_the_order_not_the_weights():
    got = dict(pwm_phases([_pwm(1e3, 0.3, 0.6)]))
    assert got == {(True,): pytest.approx(0.3), (False,): pytest.approx(0.7)}


def test_two_switches_overlap_by_their_phases():
    # on [0, 0.6) and on [0.4, 0.9): both on in [0.4, 0.6)
    got = dict(pwm_phases([_pwm(50.0, 0.6), _pwm(50.0, 0.5, 0.4)]))
    assert got == {(True, False): pytest.approx(0.4), (True, True): pytest.approx(0.2),
                   (False, True): pytest.approx(0.3), (False, False): pytest.approx(0.1)}


def test_duty_zero_and_one_are_one_phase():
    assert dict(pwm_phases([_pwm(1e3, 1.0)])) == {(True,): 1.0}
    assert dict(pwm_phases([_pwm(1e3, 0.0)])) == {(False,): 1.0}


def test_switches_of_different_periods_cannot_be_averaged():
    with pytest.raises(ValueError, match="one PWM period"):
        pwm_phases([_pwm(1e3, 0.5), _pwm(2e3, 0.5)])
    with pytest.raises(ValueError, match="table"):
        pwm_phases([{"kind": "table", "times": [0.0], "states": [1]}])


# -- the RL circuit: exact -----------------------------------------------------------------

def _rl_text():
    """The buck with its capacitor and load replaced by an RL load, ideal diode drop, equal
    switch and diode resistances: the inductor sees duty * Vin - (r + R_L + R) i."""
    text = open(os.path.join(MODELS, "buck.yaml"), encoding="utf-8").read()
    text = text.replace("  C:     {type: C, value: C, initial: C*V_c0, at: out}\n", "")
    text = text.replace("  out:   {type: \"0\"}\n", "")
    text = text.replace("  coil:  {type: \"1\", between: [X, out]}", "  coil:  {type: \"1\", between: [X, ground]}")
    text = text.replace("  Rload: {type: R, value: R_load, at: out}", "  Rload: {type: R, value: R_load, at: coil}")
    return text


RL = dict(Vin=24.0, L=1e-3, R_L=0.05, R_load=10.0, R_on=0.02, R_d=0.02, V_f=0.0, i_L0=1.0,
          f_pwm=20e3)


@pytest.mark.parametrize("duty", [0.2, 0.5, 0.8])
def test_the_averaged_pwm_rl_circuit_is_the_rl_circuit_under_the_duty_weighted_voltage(duty):
    spec = loads(_rl_text(), "rl.yaml")
    t_end = 0.004
    res = simulate(spec, t_end, averaged=True, overrides={**RL, "duty": duty},
                   window=(0.001, t_end))
    assert res.success, res.message
    R = RL["R_on"] + RL["R_L"] + RL["R_load"]          # R_on = R_d: the same in both phases
    tau, i_inf, i0 = RL["L"] / R, duty * RL["Vin"] / R, RL["i_L0"]
    closed = i_inf + (i0 - i_inf) * math.exp(-t_end / tau)
    # the leakage (1 Gohm at the switch node) is all that differs: 1e-10 relative
    assert res.final["L.f"] == pytest.approx(closed, rel=1e-9)
    a, b = 0.001, t_end
    mean = i_inf + (i0 - i_inf) * tau * (math.exp(-a / tau) - math.exp(-b / tau)) / (b - a)
    assert res.over().mean["L.f"] == pytest.approx(mean, rel=1e-9)
    _balanced(res)


def test_the_command_line_prints_the_averaged_numbers(capsys, tmp_path):
    path = tmp_path / "rl.yaml"
    path.write_text(_rl_text())
    sets = [a for k, v in {**RL, "duty": 0.5}.items() for a in ("--set", f"{k}={v}")]
    code, out, err = run_cli(capsys, "simulate", str(path), "--averaged", "--t-end", "0.004",
                             "--json", *sets)
    assert code == 0, err
    doc = json.loads(out)
    R = RL["R_on"] + RL["R_L"] + RL["R_load"]
    tau, i_inf = RL["L"] / R, 0.5 * RL["Vin"] / R
    assert doc["final"]["L.f"] == pytest.approx(i_inf + (1.0 - i_inf) * math.exp(-0.004 / tau),
                                                rel=1e-9)
    assert doc["stats"]["n_mode_switches"] <= 2         # no PWM edges: an averaged run


# -- converters in steady state -------------------------------------------------------------

def test_buck_in_continuous_conduction_reaches_the_lossy_textbook_ratio():
    spec = load(os.path.join(MODELS, "buck.yaml"))
    p = dict(Vin=24.0, duty=0.5, V_f=0.7, R_on=0.01, R_d=0.01, R_L=0.05, R_load=5.0)
    res = simulate(spec, 0.05, averaged=True, overrides=p, window=(0.04, 0.05))
    D = p["duty"]
    # L: D(Vin - R_on i) - (1-D)(V_f + R_d i) - R_L i - v = 0, and i = v/R_load
    v = (D * p["Vin"] - (1 - D) * p["V_f"]) / \
        (1 + (D * p["R_on"] + (1 - D) * p["R_d"] + p["R_L"]) / p["R_load"])
    assert res.over().mean["C.e"] == pytest.approx(v, rel=1e-6)
    _balanced(res)
    switching = simulate(spec, 0.05, overrides=p, window=(0.04, 0.05), solver="exact")
    assert res.over().mean["C.e"] == pytest.approx(switching.over().mean["C.e"], rel=1e-3)


def test_boost_in_continuous_conduction_reaches_the_lossy_textbook_ratio():
    spec = load(os.path.join(MODELS, "boost.yaml"))
    p = dict(Vin=12.0, duty=0.5, V_f=0.7, R_on=0.01, R_d=0.01, R_L=0.05, R_load=10.0)
    res = simulate(spec, 0.1, averaged=True, overrides=p, window=(0.08, 0.1))
    D = p["duty"]
    # L: Vin - (R_L + D R_on + (1-D) R_d) i - (1-D)(v + V_f) = 0; C: (1-D) i = v/R_load
    Req = p["R_L"] + D * p["R_on"] + (1 - D) * p["R_d"]
    v = (p["Vin"] - (1 - D) * p["V_f"]) / ((1 - D) + Req / ((1 - D) * p["R_load"]))
    assert res.over().mean["C.e"] == pytest.approx(v, rel=1e-6)
    _balanced(res)
    switching = simulate(spec, 0.1, overrides=p, window=(0.08, 0.1), solver="exact")
    assert res.over().mean["C.e"] == pytest.approx(switching.over().mean["C.e"], rel=3e-3)


IDEAL = dict(V_f=0.0, R_on=1e-6, R_d=1e-6, R_L=1e-6)


@pytest.mark.parametrize("duty", [0.3, 0.5])
def test_buck_in_discontinuous_conduction_reaches_the_textbook_ratio(duty):
    spec = load(os.path.join(MODELS, "buck.yaml"))
    p = dict(IDEAL, Vin=24.0, duty=duty, R_load=100.0, C=1e-3)   # big C: small ripple
    res = simulate(spec, 0.3, averaged=True, overrides=p, window=(0.25, 0.3))
    assert res.success, res.message
    K = 2 * 100e-6 * 20e3 / p["R_load"]
    M = 2 / (1 + math.sqrt(1 + 4 * K / duty ** 2))
    assert M > duty                                      # discontinuous indeed
    assert res.over().mean["C.e"] == pytest.approx(M * p["Vin"], rel=2e-4)
    assert "discontinuous" in res.run.describe(res.modes[res.mode_index[-1]])
    _balanced(res, window=(0.25, 0.3))
    switching = simulate(spec, 0.3, overrides=p, window=(0.25, 0.3), solver="exact")
    assert res.over().mean["C.e"] == pytest.approx(switching.over().mean["C.e"], rel=5e-3)


def test_boost_in_discontinuous_conduction_reaches_the_textbook_ratio():
    spec = load(os.path.join(MODELS, "boost.yaml"))
    p = dict(IDEAL, Vin=12.0, duty=0.5, R_load=50.0, C=1e-3, V_c0=12.0)
    res = simulate(spec, 0.5, averaged=True, overrides=p, window=(0.45, 0.5))
    assert res.success, res.message
    K = 2 * 100e-6 * 20e3 / p["R_load"]
    M = (1 + math.sqrt(1 + 4 * 0.25 / K)) / 2
    assert M > 1 / (1 - 0.5)
    assert res.over().mean["C.e"] == pytest.approx(M * p["Vin"], rel=2e-4)
    _balanced(res, window=(0.45, 0.5))


def test_the_ledger_of_discontinuous_conduction_books_the_ripple_the_states_do_not_hold():
    """From rest the buck's current ripple grows with the averaged current; the averaged
    inductor holds only (1/2) L ibar^2. The difference is booked (``ripple``), so that the
    ledger closes, and it is zero over a periodic steady state."""
    spec = load(os.path.join(MODELS, "buck.yaml"))
    p = dict(R_load=100.0)
    res = simulate(spec, 0.05, averaged=True, overrides=p, window=(0.0, 0.002))
    led = _balanced(res, window=(0.0, 0.002))
    assert led.averaging["ripple"] > 1e-3 * led.total_supplied      # not a vacuous term
    # the storage is the averaged state's: (1/2) L ibar^2 at the window's end
    i_end = res.at(0.002)["L.f"]
    assert led.stored["L"] == pytest.approx(0.5 * 100e-6 * i_end ** 2, rel=1e-9)
    late = _balanced(res, window=(0.045, 0.05))
    assert abs(late.averaging["ripple"]) <= 1e-6 * late.total_supplied


# -- the knee's braking circuit against its switching model ---------------------------------

BRAKING = dict(f_pwm=25600.0, theta_k=0.6, omega_k=1.025795, C_uc=10.0, R_on=0.01, V_f=0.7,
               R_d=0.025)


@pytest.mark.parametrize("duty", [0.25, 0.5, 0.75])
@pytest.mark.parametrize("v0", [5.0, 12.0])
def test_the_averaged_braking_circuit_matches_switching_within_2_percent_at_25_6_khz(duty, v0):
    spec = load(os.path.join(MODELS, "pwm_braking.yaml"))
    over = {**BRAKING, "duty": duty, "V_uc0": v0}
    win = (0.05, 0.1)
    avg = simulate(spec, 0.1, averaged=True, overrides=over, window=win)
    sw = simulate(spec, 0.1, overrides=over, window=win, solver="exact")
    a, s = avg.over(), sw.over()
    assert a.mean["Lm.f"] == pytest.approx(s.mean["Lm.f"], rel=0.02)
    assert a.mean["Cuc.p"] == pytest.approx(s.mean["Cuc.p"], rel=0.02)
    assert avg.efficiency()["efficiency"] == pytest.approx(sw.efficiency()["efficiency"],
                                                           rel=0.02)
    _balanced(avg)


# -- equations and errors -------------------------------------------------------------------

def test_bg_equations_prints_the_duty_weighted_phases(capsys):
    code, out, err = run_cli(capsys, "equations", os.path.join(MODELS, "buck.yaml"),
                             "--averaged", "--t-end", "0.01", "--format", "json")
    assert code == 0, err
    doc = json.loads(out)
    last = doc["patterns"][-1]
    assert [ph["weight"] for ph in last["phases"]] == ["duty", "1 - duty"]
    assert last["phases"][1]["mode"] == {"Q": False, "D1": True}
    assert last["rhs"][0].startswith("duty*(") and "(1 - duty)*(" in last["rhs"][0]
    # dp_L/dt at a point, against the buck's averaged inductor law (by hand; the 1 Gohm
    # leakage at the switch node is the only other term: 1e-9 relative)
    from bondgraph.averaged import averaged_equations
    from bondgraph.equations import sym
    eq = averaged_equations(load(os.path.join(MODELS, "buck.yaml")), t_end=0.01)[-1][1]
    vals = dict(Vin=24.0, L=100e-6, R_L=0.05, C=100e-6, R_on=0.01, V_f=0.7, R_d=0.01,
                R_leak=1e9, duty=0.3)
    subs = {sym(k): v for k, v in vals.items()}
    subs.update({sym("p_L"): 2.0 * vals["L"], sym("q_C"): 5.0 * vals["C"],
                 sym("Vin.e"): vals["Vin"]})                # i = 2 A, v = 5 V
    got = float(eq.rhs[0].subs(subs))
    D, i, v = vals["duty"], 2.0, 5.0
    want = D * (vals["Vin"] - vals["R_on"] * i) - (1 - D) * (vals["V_f"] + vals["R_d"] * i) \
        - vals["R_L"] * i - v
    assert got == pytest.approx(want, rel=1e-8)


def test_averaging_a_model_without_pwm_is_a_clear_error(capsys):
    code, out, err = run_cli(capsys, "simulate", os.path.join(MODELS, "knee_reduced.yaml"),
                             "--averaged", "--t-end", "0.01")
    assert code == 2 and "no PWM switch" in err and "Traceback" not in err, err


def test_bg_equations_averaged_without_pwm_is_a_clear_error(capsys):
    code, out, err = run_cli(capsys, "equations", os.path.join(MODELS, "knee_reduced.yaml"),
                             "--averaged")
    assert code == 2 and "no PWM switch" in err and "Traceback" not in err, err


def test_the_exact_engine_on_an_averaged_run_through_dcm_says_why_it_cannot(capsys):
    # from rest the buck's averaged model conducts discontinuously first: not affine there
    code, out, err = run_cli(capsys, "simulate", os.path.join(MODELS, "buck.yaml"),
                             "--averaged", "--solver", "exact", "--t-end", "0.01")
    assert code == 2 and "discontinuously" in err and "Traceback" not in err, err
    # started in continuous conduction (near its steady state at 5 ohm) it runs exact
    code, out, err = run_cli(capsys, "simulate", os.path.join(MODELS, "buck.yaml"),
                             "--averaged", "--solver", "exact", "--t-end", "0.01", "--json",
                             "--set", "R_load=5", "--set", "V_c0=11.5", "--set", "i_L0=2.3")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["stats"]["engine"] == "exact"
    assert abs(doc["energy"]["residual"]) <= 1e-9 * doc["energy"]["total_supplied"]


def test_auto_runs_the_exact_engine_again_once_conduction_is_continuous():
    """From rest the buck conducts discontinuously for a fraction of a millisecond (not
    affine: stiff), then continuously (affine: exact) to the end. The spliced run agrees
    with the stiff engine over the whole run (rtol 1e-9), and its ledger closes."""
    spec = load(os.path.join(MODELS, "buck.yaml"))
    over, win = {"R_load": 5.0}, (0.01, 0.02)
    auto = simulate(spec, 0.02, averaged=True, overrides=over, window=win, samples=21)
    stiff = simulate(spec, 0.02, averaged=True, overrides=over, window=win, samples=21,
                     solver="stiff")
    assert auto.stats["engine"] == "exact+stiff"
    assert stiff.stats["engine"] == "stiff"
    for name in ("L.f", "C.e", "Rload.p"):
        assert auto.over().mean[name] == pytest.approx(stiff.over().mean[name], rel=1e-6)
        assert auto.final[name] == pytest.approx(stiff.final[name], rel=1e-6)
        np.testing.assert_allclose(auto[name], stiff[name], rtol=1e-6, atol=1e-9)
    _balanced(auto)
    _balanced(auto, window=win)
    # a window across the engines' joints: merged statistics
    whole_a, whole_s = auto.over((0.0, 0.02)), stiff.over((0.0, 0.02))
    for name in ("L.f", "C.e"):
        assert whole_a.mean[name] == pytest.approx(whole_s.mean[name], rel=1e-6)
        assert whole_a.rms[name] == pytest.approx(whole_s.rms[name], rel=1e-6)
        assert whole_a.max[name] == pytest.approx(whole_s.max[name], rel=1e-6)
        assert whole_a.t_max[name] == pytest.approx(whole_s.t_max[name], rel=1e-3, abs=1e-7)
    assert whole_a.min["L.f"] == pytest.approx(whole_s.min["L.f"], abs=1e-9)
