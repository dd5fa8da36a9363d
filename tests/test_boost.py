"""models/boost.yaml as a user reads it, against the boost converter's independent references.

What is compared is what a user reads: ``res.mean/rms/min/max`` (exact window statistics),
``res.ledger_over(window)`` and once ``bg simulate --json`` (through ``bondgraph.cli.main``).
The references (tests/reference/boost.py, which imports neither bondgraph nor solvers):

(a) ``run_boost``: ngspice-39 on the same circuit (voltage-controlled switch R_on / 1e9 ohm,
    XSPICE sidiode V_f, R_d / 1e9 ohm, trapezoidal, max step T/200, in DCM D2 T/120);
(b) ``periodic_steady_state`` / ``pss_window``: the EXACT periodic steady state of the ideal
    piecewise-linear circuit (closed-form matrix exponentials, Gauss-Legendre integrals: ~1e-15;
    leakage neglected: ~1e-8 relative), and the textbook relations (Erickson & Maksimovic ch. 2,
    3, 5: ``ccm_averaged``, ``dcm_ideal``, ``dcm_with_diode_drop``), whose approximation errors
    are derived in that module's docstring and restated next to each check here.

Tolerances (no number below is taken from the simulator's own output)
---------------------------------------------------------------------
* Model vs the exact periodic steady state, ``TOL_PSS = 1e-7`` relative (of the peak for
  extremes, of the input power for powers).  The model differs from the ideal circuit only by
  its leakage R_leak = 1e9 ohm from the switch node to ground: at most 37 V / 1e9 ohm = 4e-8 A
  against 1.1-4.5 A of mean inductor current and >= 13 W of input power (v_x^2/R_leak <=
  1.4e-6 W): ~1e-8, the figure the reference module states.
* Model vs ngspice: what the reference is VERIFIED to against the exact periodic steady state
  (tests/test_boost_reference.py; measured there: means <= 3.3e-7, RMS of i_L <= 8e-6 (trapezoid
  of i^2 on the DCM triangle), extremes <= 6.4e-7 of the peak, powers <= 6e-7 of the input
  power), plus the circuit differences: ngspice's switch flips 0.6 t_edge = 1.5e-10 s after each
  ideal edge (the on-time is exact; a 1.5e-10 s shift moves a window mean by <= shift * |Delta
  i| / (window * mean) ~ 1e-7, an extreme at a window edge by slope * shift <= 3e-6 of the
  peak), and the off-state leakage (1e9 ohm per device there: ~1e-8).  Hence ``TOL_MEAN = 1e-5``,
  ``TOL_RMS = 2e-5``, ``TOL_EXT = 1e-5`` (of the peak) and ``TOL_P = 3e-6`` (of the input power:
  the reference's 2e-6 plus the 1e-7 differences, rounded up).  The start-up from rest uses the
  same step rule; its extra error is the trapezoid's phase error on the averaged LC dynamics
  ((1-D)/sqrt(LC) = 5e3 rad/s, h = T/200: (omega h)^2/12 ~ 1.3e-7 per radian, ~15 rad in 3 ms:
  ~2e-6), inside the same tolerances.
* Energy balance: ``|residual| <= TOL_E * scale``, ``TOL_E = 1e-12`` on the exact engine
  (measured ~1e-16 with the model's 1e9 ohm leak and with 1e10: round-off). The stiff engine
  integrates the energies as states at rtol 1e-9 per step; over ~100 steps its balance is held
  to ``TOL_E_STIFF = 1e-8`` (measured 6e-9).
  (A loop of gain R_leak/R_on used to be generated unexpanded, R_d's term computed as
  C (R_leak + R_d) - C R_leak: the balance closed to only 5e-8 and a 1e10 ohm leak was refused
  as singular; the loop solutions are now expanded and cancelled, and regularity is judged
  against Hadamard's bound, not the condition number. The two tests at the end keep both.)
* Stiff engine (Radau, rtol 1e-9, atol 1e-11): local errors <= 1e-9 relative per step, a few
  hundred steps per case: ``TOL_STIFF = 1e-6`` against the exact periodic steady state and
  against the exact engine.

Runtime: ~6 s on the 2-core machine with the numba JIT cache warm (ngspice ~2 s of it;
a cold JIT compile adds ~60 s once).
"""
from __future__ import annotations

import functools
import json
import math
import os

import pytest

from bondgraph import compile_model, load, simulate
from bondgraph.cli import main as bg_main
from tests.reference.boost import (
    BOOST_DEFAULTS,
    ccm_averaged,
    dcm_ideal,
    dcm_with_diode_drop,
    periodic_steady_state,
    pss_window,
    run_boost,
)
from tests.reference.ngspice import R_OFF_SWITCH

MODEL = os.path.join(os.path.dirname(__file__), "..", "models", "boost.yaml")
SPEC = load(MODEL)
P = BOOST_DEFAULTS
Vin, L, C, D, F = P["Vin"], P["L"], P["C"], P["duty"], P["f_pwm"]
T = 1.0 / F
REGIMES = {"ccm": 10.0, "dcm": 100.0}    # R_load: K = 2L/(RT) = 0.4 / 0.04, K_crit = 0.125
N = 40                                   # periods simulated from the periodic steady state
WINDOWS = {"whole_periods": (20 * T, N * T), "inside_intervals": (20.3 * T, 39.55 * T)}
T_START = 3e-3                           # start-up from rest (60 periods)
W_START = {"from_0": (0.0, T_START), "inside_intervals": (0.37e-3, 2.9e-3)}

TOL_PSS = 1e-7
TOL_MEAN, TOL_RMS, TOL_EXT, TOL_P = 1e-5, 2e-5, 1e-5, 3e-6
TOL_E = 1e-12
TOL_E_STIFF = 1e-8      # rtol 1e-9 per step over ~100 steps (measured 6e-9)
TOL_ROUND_OFF = 1e-10   # exact engine, no cancellation: ~1e-15 per interval, ~100 intervals
TOL_STIFF = 1e-6

# ledger entries of the model and the reference's names for the same energy flows
LEDGER = (("supplied", "Vin", "in", "p_in"), ("dissipated", "RL", "rl", "p_rl"),
          ("dissipated", "Ron", "switch", "p_switch"), ("dissipated", "Rd", "diode", "p_diode"),
          ("dissipated", "Rload", "load", "p_load"), ("stored", "L", "l", "p_l"),
          ("stored", "C", "c", "p_c"))


def assert_balanced(led, tol=TOL_E):
    """Energy balance of a ledger, and no energy lost in state jumps (the leak keeps i_L a
    state in every mode)."""
    assert abs(led.residual) <= tol * led.scale, led.as_dict()
    assert not led.jumps, led.jumps


def efficiency(led):
    """Energy into the load over the energy from Vin (the model has no 'efficiency:' entry:
    it needs a storage)."""
    return led.dissipated["Rload"] / led.supplied["Vin"]


@functools.cache
def pss(regime):
    return periodic_steady_state(R_load=REGIMES[regime])


@functools.cache
def ngspice_pss(regime, window):
    """ngspice started in the exact periodic steady state (as in the reference's own test)."""
    i0, v0 = pss(regime)["x0"]
    return run_boost(t_end=N * T, window=window, i_L0=i0, V_c0=v0, R_load=REGIMES[regime])


@functools.cache
def model_pss(regime):
    """The model from the same state; the run's window is the whole-period one, the other
    window is read with ``res.mean(name, window)`` & co. (a re-run from the samples)."""
    i0, v0 = pss(regime)["x0"]
    return simulate(SPEC, N * T, overrides={"R_load": REGIMES[regime], "i_L0": i0, "V_c0": v0},
                    window=WINDOWS["whole_periods"], samples=N + 1)


def compare_with_ngspice(res, led, ng, w, tol_p=TOL_P):
    """Every window statistic and energy a user reads, against ngspice over the same window."""
    peak = ng["max_i_L"]
    assert res.mean("L.f", w) == pytest.approx(ng["mean_i_L"], rel=TOL_MEAN)
    assert res.mean("C.e", w) == pytest.approx(ng["mean_v_out"], rel=TOL_MEAN)
    assert res.rms("L.f", w) == pytest.approx(ng["rms_i_L"], rel=TOL_RMS)
    assert res.rms("C.e", w) == pytest.approx(ng["rms_v_out"], rel=TOL_RMS)
    assert res.max("L.f", w) == pytest.approx(ng["max_i_L"], abs=TOL_EXT * peak)
    assert res.min("L.f", w) == pytest.approx(ng["min_i_L"], abs=TOL_EXT * peak)
    assert res.max("C.e", w) == pytest.approx(ng["max_v_out"], abs=TOL_EXT * ng["max_v_out"])
    assert res.min("C.e", w) == pytest.approx(ng["min_v_out"], abs=TOL_EXT * ng["max_v_out"])
    e_in = ng["energy_in"]
    for kind, element, name, _ in LEDGER:
        key = f"energy_{name}" if kind != "stored" else f"delta_energy_{name}"
        assert getattr(led, kind)[element] == pytest.approx(ng[key], abs=tol_p * e_in), element
    assert efficiency(led) == pytest.approx(ng["efficiency"], rel=tol_p)


# ------------------------------------------------------------------------------ the model file

def test_model_file_checks_and_has_the_reference_defaults(capsys):
    assert bg_main(["check", MODEL]) == 0
    out = capsys.readouterr().out
    assert "valid" in out and "state variables (2): p_L, q_C" in out
    # every mode is well-posed (the leak keeps node X determined with Q and D off)
    for q in ("on", "off"):
        for d in ("on", "off"):
            assert bg_main(["check", MODEL, "--mode", f"Q={q}", "--mode", f"D={d}"]) == 0
            assert "state variables (2): p_L, q_C" in capsys.readouterr().out
    values = compile_model(SPEC).values()
    for k, v in P.items():
        assert values[k] == v, k
    assert values["R_leak"] == R_OFF_SWITCH == 1e9     # the reference's off-resistance
    assert SPEC.efficiency is None
    assert {w.name: w.kind for w in SPEC.switches} == {"Q": "pwm", "D": "diode"}


# ------------------------------------------------------------------------------ steady state

@pytest.mark.parametrize("wname", list(WINDOWS))
@pytest.mark.parametrize("regime", list(REGIMES))
def test_periodic_steady_state_matches_exact_solution_and_ngspice(regime, wname):
    """From the exact periodic steady state, 40 periods on the exact engine (the default for
    this affine model): window statistics and ledger against (b) the exact steady state and
    (a) ngspice, over whole periods and over a window inside intervals."""
    w = WINDOWS[wname]
    ref_pss = pss(regime)
    res = model_pss(regime)
    assert res.success, res.message
    assert res.stats["engine"] == "exact" and res.stats["n_resets"] == 0
    tb = dcm_ideal(Vin, D, REGIMES[regime], L, F)
    assert (tb["K"] < tb["K_crit"]) == (regime == "dcm") and ref_pss["mode"] == regime
    led = res.ledger_over(w)
    assert_balanced(led)
    dt = w[1] - w[0]

    # (b) the exact periodic steady state over the same window
    ref = pss_window(ref_pss, *w)
    for name, key in (("L.f", "i_L"), ("C.e", "v_out")):
        assert res.mean(name, w) == pytest.approx(ref[f"mean_{key}"], rel=TOL_PSS), name
        assert res.rms(name, w) == pytest.approx(ref[f"rms_{key}"], rel=TOL_PSS), name
    peak = ref["max_i_L"]
    assert res.max("L.f", w) == pytest.approx(ref["max_i_L"], abs=TOL_PSS * peak)
    assert res.min("L.f", w) == pytest.approx(ref["min_i_L"], abs=TOL_PSS * peak)
    if regime == "ccm":
        # v's extremes are at the switching instants (i_C > 0 all through the off interval):
        # exact in pss_window; in DCM the maximum is inside the diode interval, where
        # pss_window only samples 16 nodes (checked against ngspice instead)
        assert res.max("C.e", w) == pytest.approx(ref["max_v_out"], rel=TOL_PSS)
        assert res.min("C.e", w) == pytest.approx(ref["min_v_out"], rel=TOL_PSS)
    for kind, element, _, key in LEDGER:
        assert getattr(led, kind)[element] / dt == pytest.approx(
            ref[key], abs=TOL_PSS * ref["p_in"]), element
    assert led.dissipated["Rleak"] / dt <= TOL_PSS * ref["p_in"]     # 37^2/1e9 W at most
    assert efficiency(led) == pytest.approx(ref["p_load"] / ref["p_in"], rel=TOL_PSS)
    # the statistics and the ledger are the same energies: mean powers vs ledger
    assert res.mean("Vin.p", w) * dt == pytest.approx(led.supplied["Vin"], rel=1e-12)
    assert res.mean("Rload.p", w) * dt == pytest.approx(led.dissipated["Rload"], rel=1e-12)

    # (a) ngspice over the same window
    compare_with_ngspice(res, led, ngspice_pss(regime, w), w)


@pytest.mark.parametrize("regime", list(REGIMES))
def test_volt_second_and_charge_balance_are_exact_in_steady_state(regime):
    """Over whole periods of the periodic steady state <v_L> = 0 and <i_C> = 0 exactly, i.e.
    <i_D> = <v>/R (Erickson & Maksimovic ch. 2): only the drift over the window (<= TOL_PSS
    of the state) remains."""
    w = WINDOWS["whole_periods"]
    res = model_pss(regime)
    dt = w[1] - w[0]
    i_scale = pss(regime)["max_i_L"]
    assert abs(res.mean("L.e", w)) <= L * TOL_PSS * i_scale / dt + 1e-9 * Vin
    assert abs(res.mean("C.f", w)) <= C * TOL_PSS * res.max("C.e", w) / dt
    assert res.mean("D.f", w) == pytest.approx(res.mean("C.e", w) / REGIMES[regime],
                                               rel=TOL_PSS)
    assert res.mean("Rload.f", w) == pytest.approx(res.mean("C.e", w) / REGIMES[regime],
                                                   rel=1e-12)
    # the input current is the inductor current; the switch carries it while on
    assert res.mean("Vin.f", w) == pytest.approx(res.mean("L.f", w), rel=1e-12)
    assert res.mean("Q.f", w) + res.mean("D.f", w) == pytest.approx(res.mean("L.f", w),
                                                                    rel=TOL_PSS)
    assert_balanced(res.ledger_over(w))


@pytest.mark.parametrize("regime", list(REGIMES))
def test_regime_from_the_inductor_current_minimum(regime):
    """DCM: i_L falls to 0 in every period (the diode turns off when its current, i_L less the
    leak's v_x/R_leak = 2.4e-8 A, reaches 0; then only Vin/R_leak = 1.2e-8 A flows): min over
    one period = 0 to 1e-8 of the peak (3e-8 A).
    CCM: the valley is the exact steady state's, well above 0.  The regime also follows from
    K = 2L/(RT) against K_crit = D(1-D)^2."""
    tb = dcm_ideal(Vin, D, REGIMES[regime], L, F)
    assert tb["mode"] == regime
    res = model_pss(regime)
    one = ((N - 1) * T, N * T)
    peak = res.max("L.f", one)
    lo = res.min("L.f", one)
    if regime == "dcm":
        assert tb["K"] < tb["K_crit"]
        assert abs(lo) <= 1e-8 * peak
    else:
        assert tb["K"] > tb["K_crit"]
        assert lo == pytest.approx(pss(regime)["min_i_L"], abs=TOL_PSS * peak)
        assert lo > 0.5 * res.mean("L.f", one)
    assert peak == pytest.approx(pss(regime)["max_i_L"], abs=TOL_PSS * peak)
    assert_balanced(res.ledger_over(one))


# ------------------------------------------------------------------------------ textbook

def _ripple_correlation(di, Vout):
    """<v> - Vout_averaged ~ -D di (1-D) T/(12 C) (tests/reference/boost.py docstring: the
    off-interval v is a parabola above its chord), relative to Vout."""
    return D * di * (1 - D) * T / (12 * C) / Vout


def test_ccm_textbook_averaged_model_with_losses():
    """Erickson & Maksimovic ch. 3 (averaged model with losses), with the error estimates of
    tests/reference/boost.py: the model's whole-period statistics and ledger."""
    w = WINDOWS["whole_periods"]
    res = model_pss("ccm")
    led = res.ledger_over(w)
    dt = w[1] - w[0]
    avg = ccm_averaged(Vin, D, 10.0, L, F, P["R_L"], P["R_on"], P["V_f"], P["R_d"])
    err_v = _ripple_correlation(avg["ripple_i"], avg["v_out"])      # 0.13 %
    v, i = res.mean("C.e", w), res.mean("L.f", w)
    assert v == pytest.approx(avg["v_out"], rel=1.5 * err_v)
    assert v < avg["v_out"]                       # the ripple correlation's sign
    assert i == pytest.approx(avg["i_L"], rel=3 * err_v)
    # ripple (Vin - (R_L + R_on) i_on) D T/L: i_on ~ I within ~0.02 A -> 1e-4
    assert res.max("L.f", w) - res.min("L.f", w) == pytest.approx(avg["ripple_i"], rel=3e-4)
    # losses with <i^2> = <i>^2 + di^2/12 (triangle) instead of the averaged model's I^2
    i2 = i * i + avg["ripple_i"] ** 2 / 12
    assert led.dissipated["RL"] / dt == pytest.approx(P["R_L"] * i2, rel=3e-3)
    assert led.dissipated["Ron"] / dt == pytest.approx(D * P["R_on"] * i2, rel=3e-3)
    assert led.dissipated["Rd"] / dt == pytest.approx(
        (1 - D) * (P["V_f"] * i + P["R_d"] * i2), rel=3e-3)
    # the averaged model's losses lack di^2/12 (3.6 % of the ohmic part): ~0.1 % in efficiency
    assert efficiency(led) == pytest.approx(avg["efficiency"], abs=2e-3)
    assert_balanced(led)


def test_dcm_textbook_relations_and_diode_conduction_time():
    """Erickson & Maksimovic ch. 5 with the diode drop, and the diode's conduction interval
    D2 T read from the run's events (the diode's turn-off guard crossings)."""
    w = WINDOWS["whole_periods"]
    res = model_pss("dcm")
    ref_pss = pss("dcm")
    tb = dcm_with_diode_drop(Vin, D, 100.0, L, F, P["V_f"])
    assert tb["mode"] == "dcm"
    # neglected by the formula: the on-interval drop (R_L + R_on) i_pk/2 (-0.75 % on i_pk, -0.6 %
    # on Vout) and R_L + R_d on the down ramp (~-0.2 %): 0.8 % in all, lower.  Allow 1.5 %.
    v = res.mean("C.e", w)
    assert v == pytest.approx(tb["v_out"], rel=1.5e-2) and v < tb["v_out"]
    assert res.max("L.f", w) == pytest.approx(tb["i_pk"], rel=1.5e-2)
    assert v < dcm_ideal(Vin, D, 100.0, L, F)["v_out"]   # the diode drop costs output voltage
    # D2 T: the diode turns off (guard event, D on -> off) once per period
    offs = [e.t for e in res.events if e.kind == "guard" and e.old_key[1] and not e.new_key[1]]
    in_w = [t for t in offs if w[0] <= t < w[1]]
    assert len(in_w) == 20 and len(offs) == N
    d2 = [(t - (math.floor(t / T) + D) * T) / T for t in in_w]
    # exact steady state: the leakage (~1e-8 of the current) moves the extinction by
    # ~1e-8 * i_pk / slope ~ 1e-13 s, 1e-8 of D2 T; allowed 1e-6
    d2_exact = (ref_pss["t_zero"] - D * T) / T
    for x in d2:
        assert x == pytest.approx(d2_exact, rel=1e-6)
    # textbook D2 = D Vin/(Vout + V_f - Vin) at its own Vout: i_pk is 0.75 % low and the down
    # slope 0.4 % shallower (R_L + R_d at the mean diode current) than assumed, Vout 0.8 % low
    # (1.2 % on Vout + V_f - Vin): within ~1 %; allowed 2 %
    assert d2[-1] == pytest.approx(tb["D2"], rel=2e-2)
    # mean of the triangle pulse i_pk (D + D2)/2: the RL rise and the down ramp bend by
    # a t/6 with a t = (R_L + R_on) D T/L = 1.5 % and (R_L + R_d) D2 T/L = 0.7 %: <= 5e-3
    assert res.mean("L.f", w) == pytest.approx(res.max("L.f", w) * (D + d2[-1]) / 2,
                                               rel=5e-3)
    assert_balanced(res.ledger_over(w))


# ------------------------------------------------------------------------------ start-up

@functools.cache
def model_start(regime):
    return simulate(SPEC, T_START, overrides={"R_load": REGIMES[regime]},
                    window=W_START["from_0"], samples=61)


@pytest.mark.parametrize("wname", list(W_START))
@pytest.mark.parametrize("regime", list(REGIMES))
def test_startup_from_rest_matches_ngspice(regime, wname):
    """From rest (V_c0 = i_L0 = 0, the model's defaults): 60 periods of a real transient
    (the capacitor takes a large share of the input energy), from t = 0 and over a window
    inside intervals, against ngspice over the same window."""
    w = W_START[wname]
    res = model_start(regime)
    assert res.success, res.message
    assert res.stats["engine"] == "exact" and res.stats["n_resets"] == 0
    led = res.ledger_over(w)
    assert_balanced(led)
    ng = run_boost(t_end=T_START, window=w, R_load=REGIMES[regime])
    assert abs(ng["delta_energy_c"]) > 0.01 * ng["energy_in"]     # a real transient
    compare_with_ngspice(res, led, ng, w)


# ------------------------------------------------------------------------------ command line

def test_bg_simulate_json_matches_ngspice_and_the_exact_steady_state(capsys):
    """``bg simulate --json`` (the CLI), CCM from the exact steady state, over whole periods."""
    i0, v0 = (float(x) for x in pss("ccm")["x0"])
    w = WINDOWS["whole_periods"]
    rc = bg_main(["simulate", MODEL, "--t-end", repr(N * T), "--window", f"{w[0]!r}:{w[1]!r}",
                  "--set", f"i_L0={i0!r}", "--set", f"V_c0={v0!r}", "--set", "R_load=10",
                  "--samples", "2", "--json"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    doc = json.loads(captured.out)
    assert doc["success"] and doc["stats"]["engine"] == "exact"
    assert doc["window"] == pytest.approx(list(w), rel=1e-15)
    assert "efficiency" not in doc             # no 'efficiency:' entry (it needs a storage)
    ng = ngspice_pss("ccm", w)
    ref = pss_window(pss("ccm"), *w)
    peak = ref["max_i_L"]
    for name, key in (("L.f", "i_L"), ("C.e", "v_out")):
        assert doc["mean"][name] == pytest.approx(ng[f"mean_{key}"], rel=TOL_MEAN)
        assert doc["rms"][name] == pytest.approx(ng[f"rms_{key}"], rel=TOL_RMS)
        assert doc["mean"][name] == pytest.approx(ref[f"mean_{key}"], rel=TOL_PSS)
        assert doc["rms"][name] == pytest.approx(ref[f"rms_{key}"], rel=TOL_PSS)
    assert doc["max"]["L.f"] == pytest.approx(ng["max_i_L"], abs=TOL_EXT * peak)
    assert doc["min"]["L.f"] == pytest.approx(ng["min_i_L"], abs=TOL_EXT * peak)
    assert doc["max"]["L.f"] == pytest.approx(ref["max_i_L"], abs=TOL_PSS * peak)
    assert doc["min"]["L.f"] == pytest.approx(ref["min_i_L"], abs=TOL_PSS * peak)
    assert doc["max"]["C.e"] == pytest.approx(ng["max_v_out"], rel=TOL_EXT)
    assert doc["min"]["C.e"] == pytest.approx(ng["min_v_out"], rel=TOL_EXT)
    en = doc["energy"]
    e_in = ng["energy_in"]
    for kind, element, name, _ in LEDGER:
        key = f"energy_{name}" if kind != "stored" else f"delta_energy_{name}"
        assert en[kind][element] == pytest.approx(ng[key], abs=TOL_P * e_in), element
    eta = en["dissipated"]["Rload"] / en["supplied"]["Vin"]
    assert eta == pytest.approx(ng["efficiency"], rel=TOL_P)
    assert eta == pytest.approx(ref["p_load"] / ref["p_in"], rel=TOL_PSS)
    scale = max(abs(v) for part in ("supplied", "dissipated", "stored", "jumps")
                for v in en[part].values())
    assert abs(en["residual"]) <= TOL_E * scale and not en["jumps"]


# ------------------------------------------------------------------------------ stiff engine

def test_stiff_engine_short_dcm_case():
    """The stiff engine (Radau per mode, diode turn-off located as a guard event) over two DCM
    periods from the exact steady state, whole periods and a window inside intervals, against
    the exact steady state and the exact engine.  (DCM: the stiff engine takes ~0.15 s per
    period here.)"""
    ref_pss = pss("dcm")
    i0, v0 = ref_pss["x0"]
    over = {"R_load": 100.0, "i_L0": i0, "V_c0": v0}
    w, w_in = (0.0, 2 * T), (0.3 * T, 1.85 * T)
    st = simulate(SPEC, 2 * T, overrides=over, window=w, samples=3, solver="stiff")
    ex = simulate(SPEC, 2 * T, overrides=over, window=w, samples=3, solver="exact")
    assert st.success, st.message
    assert st.stats["engine"] == "stiff" and ex.stats["engine"] == "exact"
    for win in (w, w_in):
        ref = pss_window(ref_pss, *win)
        peak = ref["max_i_L"]
        for name, key in (("L.f", "i_L"), ("C.e", "v_out")):
            for stat in ("mean", "rms"):
                got = getattr(st, stat)(name, win)
                assert got == pytest.approx(ref[f"{stat}_{key}"], rel=TOL_STIFF), (stat, name)
                assert got == pytest.approx(getattr(ex, stat)(name, win), rel=TOL_STIFF)
        assert st.max("L.f", win) == pytest.approx(ref["max_i_L"], abs=TOL_STIFF * peak)
        assert abs(st.min("L.f", win)) <= 1e-8 * peak          # DCM: extinct
        led_s, led_x = st.ledger_over(win), ex.ledger_over(win)
        assert_balanced(led_s, tol=TOL_E_STIFF)
        assert_balanced(led_x)
        for kind, element, _, _ in LEDGER:
            assert getattr(led_s, kind)[element] == pytest.approx(
                getattr(led_x, kind)[element], abs=TOL_STIFF * led_x.supplied["Vin"])
    ext = [e.t for e in st.events if e.kind == "guard" and not e.new_key[1]]
    assert len(ext) == 2
    assert ext[0] == pytest.approx(ref_pss["t_zero"], rel=TOL_STIFF)


# ------------------------------------------------------------------------------ the leak
#
# At node X the causality gives R_on and R_d conductance causality and the leak resistance
# causality: every mode has an algebraic loop of gain ~R_leak/R_on. Its solution must be
# generated without cancellation (an unexpanded C (R_leak + R_d) - C R_leak lost 7.6e-6 of the
# R_d term at 1e9 ohm) and judged regular at the run's numbers by its determinant, not its
# condition number (~R_leak/R_on = 1e12 for a perfectly well-posed circuit).

def test_energy_balance_closes_to_round_off_with_a_small_leak():
    """Control: with R_leak = 1e5 (gain of the loop 1e7, no visible cancellation) the exact
    engine closes the balance to round-off, and the leak's effect on the results is physical:
    the leak draws v_x/R_leak <= 2.4e-4 A in the off interval, so the mean current moves
    by O(1e-4) relative against the leak-free exact steady state, and not by much more."""
    i0, v0 = pss("ccm")["x0"]
    res = simulate(SPEC, 4 * T, overrides={"R_load": 10.0, "i_L0": i0, "V_c0": v0,
                                           "R_leak": 1e5}, samples=5)
    assert_balanced(res.ledger, tol=TOL_ROUND_OFF)
    ref = pss_window(pss("ccm"), 0.0, 4 * T)
    assert res.mean("L.f") == pytest.approx(ref["mean_i_L"], rel=1e-3)
    # v_x = v_out + V_f + R_d i_L while the diode conducts (half the time), ~0 otherwise
    assert res.ledger.dissipated["Rleak"] / (4 * T) == pytest.approx(
        0.5 * (ref["mean_v_out"] + P["V_f"]) ** 2 / 1e5, rel=2e-2)


def test_energy_balance_closes_to_round_off_with_the_model_leak():
    """The model as shipped (R_leak = 1e9), one CCM and one DCM case from the steady state:
    the exact engine's ledger closes to round-off like the control above."""
    for regime, r_load in REGIMES.items():
        i0, v0 = pss(regime)["x0"]
        res = simulate(SPEC, 4 * T, overrides={"R_load": r_load, "i_L0": i0, "V_c0": v0},
                       samples=5)
        assert_balanced(res.ledger, tol=TOL_ROUND_OFF)


def test_a_larger_leak_is_accepted_and_closer_to_the_ideal_circuit():
    """R_leak = 1e11: closer to the ideal circuit of the exact steady state (leak effect
    ~1e-10), so the model matches it to better than TOL_PSS and balances to round-off."""
    i0, v0 = pss("ccm")["x0"]
    res = simulate(SPEC, 4 * T, overrides={"R_load": 10.0, "i_L0": i0, "V_c0": v0,
                                           "R_leak": 1e11}, samples=5)
    ref = pss_window(pss("ccm"), 0.0, 4 * T)
    assert res.mean("L.f") == pytest.approx(ref["mean_i_L"], rel=TOL_PSS)
    assert_balanced(res.ledger, tol=TOL_ROUND_OFF)
