"""Checks of the boost-converter reference (tests/reference/boost.py) against closed forms.

Nothing here imports ``bondgraph`` or ``solvers``, and no expected number is copied from the
harness's output: every reference value is computed here from a closed form.

(a) the exact periodic steady state (matrix exponentials) against an independent ODE integration
    and against closed-form facts of the lossless converter;
(b) ngspice, started in that steady state, against it over whole-period windows and windows that
    start and end inside intervals, in CCM (R_load = 10 ohm) and DCM (R_load = 100 ohm);
(c) ngspice started from the textbook (averaged-model) steady state converges to it;
(d) ngspice against the textbook relations (Erickson & Maksimovic ch. 2, 3, 5), with tolerances
    derived from the approximations those relations make (written next to each check);
(e) energy balance on ngspice's own waveforms, including a start-up from rest.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tests.reference.boost import (
    BOOST_DEFAULTS,
    boost_netlist,
    boost_step,
    ccm_averaged,
    ccm_ideal,
    dcm_ideal,
    dcm_with_diode_drop,
    periodic_steady_state,
    pss_window,
    run_boost,
)
from tests.reference.ngspice import EDGE_DELAY, NgspiceError, default_edge, window_integral

P = BOOST_DEFAULTS
Vin, L, C, D, F = P["Vin"], P["L"], P["C"], P["duty"], P["f_pwm"]
T = 1.0 / F
CCM = {"R_load": 10.0}     # K = 2L/(RT) = 0.4  > K_crit = D (1-D)^2 = 0.125
DCM = {"R_load": 100.0}    # K = 0.04 < 0.125
IDEAL = {"R_L": 1e-4, "R_on": 1e-4, "R_d": 1e-4, "V_f": 0.0}   # (nearly) lossless converter
N = 40                     # periods simulated when starting in steady state


def _run_from_pss(over, window):
    pss = periodic_steady_state(**over)
    i0, v0 = pss["x0"]
    r = run_boost(t_end=N * T, window=window, i_L0=i0, V_c0=v0, **over)
    te = default_edge(F, boost_step({**P, **over}), None)
    ref = pss_window(pss, *window, shift=EDGE_DELAY * te)   # ngspice flips 0.6 t_edge late
    return r, ref, pss


# ------------------------------------------------------------------------------ (a) exact PSS

@pytest.mark.parametrize("over", [CCM, DCM, {**IDEAL, **CCM}, {**IDEAL, **DCM}])
def test_pss_is_periodic_under_independent_integration(over):
    """One period of solve_ivp (DOP853, rtol 1e-12) from x0, mode by mode, returns to x0."""
    pss = periodic_steady_state(**over)
    p = {**P, **over}
    R, Ra_on, Ra_off = p["R_load"], p["R_L"] + p["R_on"], p["R_L"] + p["R_d"]

    def rhs(mode):
        def f(t, x):
            i, v = x
            if mode == "on":
                return [(p["Vin"] - Ra_on * i) / L, -v / (R * C)]
            if mode == "off":
                return [(p["Vin"] - p["V_f"] - Ra_off * i - v) / L, (i - v / R) / C]
            return [0.0, -v / (R * C)]
        return f

    x = np.array(pss["x0"], float)
    for s0, s1, mode, _ in pss["segments"]:
        x = solve_ivp(rhs(mode), (s0, s1), x, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    assert x[0] == pytest.approx(pss["x0"][0], abs=1e-8)
    assert x[1] == pytest.approx(pss["x0"][1], rel=1e-9)
    assert pss["mode"] == ("ccm" if over["R_load"] == 10.0 else "dcm")
    # energy balance of the exact steady state: round-off only
    losses = sum(pss[k] for k in ("p_load", "p_rl", "p_switch", "p_diode", "p_l", "p_c"))
    assert pss["p_in"] == pytest.approx(losses, rel=1e-12)


def test_pss_lossless_closed_form_facts():
    """Lossless CCM: i' = Vin/L while on (ripple exact up to the 2e-4 ohm drop, 8e-5 relative);
    charge balance <(1-q) i> = <v>/R holds exactly; DCM: i(0) = 0 and the on-interval is an RL
    rise from zero."""
    ccm = periodic_steady_state(**IDEAL, **CCM)
    ripple = ccm["max_i_L"] - ccm["min_i_L"]
    drop = (IDEAL["R_L"] + IDEAL["R_on"]) * ccm["mean_i_L"] / Vin   # slope reduction, ~8e-5
    assert ripple == pytest.approx(Vin * D * T / L * (1 - drop), rel=1e-5)
    off = pss_window(ccm, D * T, T)          # off interval only
    assert (1 - D) * off["mean_i_L"] == pytest.approx(ccm["mean_v_out"] / 10.0, rel=1e-12)
    dcm = periodic_steady_state(**IDEAL, **DCM)
    assert dcm["x0"][0] == 0.0 and abs(dcm["min_i_L"]) < 1e-12
    Ra = IDEAL["R_L"] + IDEAL["R_on"]     # RL rise from zero, exact: ~Vin D T/L (1 - 2.5e-5)
    assert dcm["max_i_L"] == pytest.approx(Vin / Ra * -math.expm1(-Ra * D * T / L), rel=1e-12)
    assert D * T < dcm["t_zero"] < T


# ------------------------------------------------------------------------------ (b) ngspice vs PSS

# Measured: mean and RMS of i_L and v_out within 8e-6 (RMS of the DCM triangle pulse: trapezoid
# of i^2 at ~120 steps per ramp), extremes within 2e-6 of the peak, powers within 2e-7 of p_in.
TOL_MEAN, TOL_RMS, TOL_EXT, TOL_P = 1e-5, 2e-5, 1e-5, 2e-6


@pytest.mark.parametrize("over", [CCM, DCM], ids=["ccm", "dcm"])
@pytest.mark.parametrize("window", [(20 * T, N * T), (20.3 * T, 39.55 * T)],
                         ids=["whole_periods", "inside_intervals"])
def test_ngspice_matches_exact_periodic_steady_state(over, window):
    r, ref, pss = _run_from_pss(over, window)
    for k in ("mean_i_L", "mean_v_out"):
        assert r[k] == pytest.approx(ref[k], rel=TOL_MEAN), k
    for k in ("rms_i_L", "rms_v_out"):
        assert r[k] == pytest.approx(ref[k], rel=TOL_RMS), k
    peak = ref["max_i_L"]
    assert r["min_i_L"] == pytest.approx(ref["min_i_L"], abs=TOL_EXT * peak)
    assert r["max_i_L"] == pytest.approx(ref["max_i_L"], abs=TOL_EXT * peak)
    assert r["min_v_out"] == pytest.approx(ref["min_v_out"], rel=TOL_EXT)
    assert r["max_v_out"] == pytest.approx(ref["max_v_out"], rel=TOL_EXT)
    keys = {"in": "p_in", "load": "p_load", "rl": "p_rl", "switch": "p_switch",
            "diode": "p_diode", "l": "p_l", "c": "p_c"}
    for k, kk in keys.items():
        assert r[f"mean_power_{k}"] == pytest.approx(ref[kk], abs=TOL_P * ref["p_in"]), k
    assert r["efficiency"] == pytest.approx(ref["p_load"] / ref["p_in"], rel=TOL_P)
    assert abs(r["power_residual"]) < TOL_P * r["mean_power_in"]
    if pss["mode"] == "dcm":
        assert abs(r["min_i_L"]) < 1e-6    # extinct: only roff leakage (~1e-8 A)


def test_converges_from_textbook_steady_state():
    """Start at the textbook turn-on state (valley current I - di/2, crest voltage V + dv/2 with
    the averaged model's I, V, di and dv = V D T/(R C)): 0.5 % and 0.3 % off the exact values.
    Both averaged-model modes decay at (R_L + D R_on + (1-D) R_d)/(2L) + 1/(2 R C) = 800 1/s,
    so after the 11.5 ms before the window the transient is < 0.5 % * e^-9.2 ~ 5e-7: the last
    20 periods must match the exact periodic steady state."""
    avg = ccm_averaged(Vin, D, 10.0, L, F, P["R_L"], P["R_on"], P["V_f"], P["R_d"])
    dv = avg["v_out"] * D * T / (10.0 * C)
    t_end = 12.5e-3
    r = run_boost(t_end=t_end, window=(t_end - 20 * T, t_end),
                  i_L0=avg["i_L"] - avg["ripple_i"] / 2, V_c0=avg["v_out"] + dv / 2, **CCM)
    ref = periodic_steady_state(**CCM)
    assert r["mean_v_out"] == pytest.approx(ref["mean_v_out"], rel=2e-5)
    assert r["mean_i_L"] == pytest.approx(ref["mean_i_L"], rel=2e-5)
    assert r["rms_i_L"] == pytest.approx(ref["rms_i_L"], rel=3e-5)
    assert r["wall_seconds"] > 0 and r["ngspice_stats"]["accepted_points"] > 50000


# ------------------------------------------------------------------------------ (d) textbook

def _ripple_correlation(di, Vout):
    """<v> - Vout_averaged ~ -D di (1-D) T/(12 C): the off-interval v is a parabola (i_C falls
    linearly with i_L) lying di (1-D) T/(12 C) above its chord, and <v> = Vin/(1-D) + D (v_on -
    v_off) by volt-second balance.  Relative to Vout."""
    return D * di * (1 - D) * T / (12 * C) / Vout


def test_ccm_textbook_ideal_relations():
    over = {**IDEAL, **CCM}
    r, _, _ = _run_from_pss(over, (20 * T, N * T))
    tb = ccm_ideal(Vin, D, 10.0, L, F, C)
    # Vout = Vin/(1-D): off by the ripple correlation (0.13 %) + the 2e-4 ohm drops (~1e-4)
    err_v = _ripple_correlation(tb["ripple_i"], tb["v_out"]) + 1e-4
    assert r["mean_v_out"] == pytest.approx(tb["v_out"], rel=1.5 * err_v)
    assert r["mean_v_out"] < tb["v_out"]                      # the sign the estimate predicts
    # I_L = <v>/(R (1-D)) up to D (i_on - i_off)/I: the v ripple bends the off ramp by
    # ~dv (1-D) T/(12 L): 1.3e-3 here
    err_i = D * tb["ripple_v"] * (1 - D) * T / (12 * L) / tb["i_L"]
    assert r["mean_i_L"] == pytest.approx(r["mean_v_out"] / (10.0 * (1 - D)), rel=1.5 * err_i)
    # ripple Vin D T/L exact but for the 2e-4 ohm drop (8e-5 relative)
    drop = 2e-4 * tb["i_L"] / Vin
    assert r["max_i_L"] - r["min_i_L"] == pytest.approx(tb["ripple_i"], rel=2 * drop)
    # triangle: rms^2 = mean^2 + di^2/12 (exact for straight ramps; the bend above: ~2e-5)
    assert r["rms_i_L"] == pytest.approx(math.hypot(r["mean_i_L"], tb["ripple_i"] / 12**0.5),
                                         rel=1e-4)
    # capacitor ripple V D T/(R C): the on-interval discharge (exponential, DT/RC = 2.5 %), and
    # the off-interval peak is higher than the turn-off value by ~di^2 L ... : allow 1 %
    assert r["max_v_out"] - r["min_v_out"] == pytest.approx(tb["ripple_v"], rel=1e-2)


def test_ccm_textbook_averaged_model_with_losses():
    r, _, _ = _run_from_pss(CCM, (20 * T, N * T))
    avg = ccm_averaged(Vin, D, 10.0, L, F, P["R_L"], P["R_on"], P["V_f"], P["R_d"])
    # exact for the averaged model; the switched circuit differs by the ripple correlation
    # (0.13 % of Vout), the resistances being linear in i
    err_v = _ripple_correlation(avg["ripple_i"], avg["v_out"])
    assert r["mean_v_out"] == pytest.approx(avg["v_out"], rel=1.5 * err_v)
    assert r["mean_i_L"] == pytest.approx(avg["i_L"], rel=3 * err_v)   # measured 1.8e-3
    # ripple = (Vin - (R_L + R_on) i_on) D T/L exactly, i_on (on-interval mean) ~ I within
    # ~0.02 A: (0.06 ohm * 0.02 A)/12 V = 1e-4
    assert r["max_i_L"] - r["min_i_L"] == pytest.approx(avg["ripple_i"], rel=3e-4)
    # losses: the averaged model uses I^2 for <i^2>; with <i^2> = <i>^2 + di^2/12 (triangle)
    # they match to the ripple-correlation level
    i2 = r["mean_i_L"] ** 2 + avg["ripple_i"] ** 2 / 12
    assert r["mean_power_rl"] == pytest.approx(P["R_L"] * i2, rel=3e-3)
    assert r["mean_power_switch"] == pytest.approx(D * P["R_on"] * i2, rel=3e-3)
    assert r["mean_power_diode"] == pytest.approx(
        (1 - D) * (P["V_f"] * r["mean_i_L"] + P["R_d"] * i2), rel=3e-3)
    # efficiency: the averaged model's losses lack di^2/12 (3.6 % of the ohmic part, ~0.1 %)
    assert r["efficiency"] == pytest.approx(avg["efficiency"], abs=2e-3)


def test_dcm_textbook_ideal_relations():
    over = {**IDEAL, **DCM}
    tb = dcm_ideal(Vin, D, 100.0, L, F)
    assert tb["K"] < tb["K_crit"] and tb["mode"] == "dcm"
    assert dcm_ideal(Vin, D, 10.0, L, F)["mode"] == "ccm"
    # the boundary: K = K_crit at R = 2 L/(T D (1-D)^2) = 32 ohm
    assert dcm_ideal(Vin, D, 2 * L / (T * D * (1 - D) ** 2) * 1.001, L, F)["mode"] == "dcm"
    n = 20
    r, _, _ = _run_from_pss(over, ((N - n) * T, N * T))
    # the formula takes v constant; the diode conducts while v is within dv/2 of <v>, and
    # dVout/dv_d = -V/(2V - Vin) ~ -0.6: |err| <= 0.6 dv/2 with dv ~ (V/R)(1 - D2) T/C (C
    # alone feeds the load while the diode is off)
    dv = tb["v_out"] / 100.0 * (1 - tb["D2"]) * T / C
    err = 0.6 * dv / 2 / tb["v_out"] + 1e-4        # + the 2e-4 ohm drops
    assert r["mean_v_out"] == pytest.approx(tb["v_out"], rel=err)       # measured 3e-5
    assert r["max_v_out"] - r["min_v_out"] == pytest.approx(dv, rel=0.05)
    assert r["max_i_L"] == pytest.approx(tb["i_pk"], rel=1e-4)          # Vin D T/L
    # diode conduction fraction D2 from the waveform: time with i_diode > 1 mA per period
    t, idd = r["t"], r["i_diode"]
    on = window_integral(t, (idd > 1e-3).astype(float), (N - n) * T, N * T) / (n * T)
    assert on == pytest.approx(tb["D2"], rel=err + 2e-3)   # + sample grid (T/500) / D2 T
    assert r["mean_i_L"] == pytest.approx(tb["i_L"], rel=err + 2e-3)


def test_dcm_textbook_with_diode_drop_and_losses():
    r, _, pss = _run_from_pss(DCM, (20 * T, N * T))
    tb = dcm_with_diode_drop(Vin, D, 100.0, L, F, P["V_f"])
    assert tb["mode"] == "dcm" and pss["mode"] == "dcm"
    # neglected: the on-interval drop (R_L + R_on) i_pk/2 lowers i_pk by (R_L + R_on) D T/(2L)
    # = 0.75 %, i.e. Vout by 0.75 % * 2/(1 + V/(V + V_f - Vin)) = 0.61 %, and R_L + R_d on the
    # down ramp (~0.2 %): 0.8 % in all (sign: lower).  Allow 1.5 %.
    assert r["mean_v_out"] == pytest.approx(tb["v_out"], rel=1.5e-2)
    assert r["mean_v_out"] < tb["v_out"]
    assert r["max_i_L"] == pytest.approx(tb["i_pk"], rel=1.5e-2)
    ideal = dcm_ideal(Vin, D, 100.0, L, F)
    assert tb["v_out"] < ideal["v_out"]      # the diode drop costs output voltage


# ------------------------------------------------------------------------------ (e) energy balance

@pytest.mark.parametrize("over", [CCM, DCM], ids=["ccm", "dcm"])
@pytest.mark.parametrize("window", [(0.0, 3e-3), (0.37e-3, 2.9e-3)], ids=["from_0", "inside"])
def test_energy_balance_from_rest(over, window):
    """Start-up from rest: L and C store a large share of the input energy.  Vin energy = R_L,
    switch, diode and load losses + change of L and C energy: measured residual ~3e-7 of the
    input energy (trapezoidal quadrature of products between samples); allowed 3e-6."""
    r = run_boost(t_end=3e-3, window=window, **over)
    t0, t1 = window

    def W(y):
        return window_integral(r["t"], y, t0, t1)

    assert abs(r["delta_energy_c"]) > 0.01 * r["energy_in"]     # a real transient
    assert abs(r["energy_residual"]) < 3e-6 * r["energy_in"]
    # each v*i energy agrees with the element law on ngspice's own currents
    p = {**P, **over}
    assert r["energy_in"] == pytest.approx(Vin * W(r["i_L"]), rel=1e-9)
    assert r["energy_rl"] == pytest.approx(p["R_L"] * W(r["i_L"] ** 2), rel=1e-9)
    leak = W(r["v_x"] ** 2) / 1e9 + W((r["v_x"] - r["v_out"]) ** 2) / 1e9   # 1e9 ohm off
    assert r["energy_switch"] == pytest.approx(p["R_on"] * W(r["i_switch"] ** 2),
                                               rel=1e-5, abs=2 * leak)
    assert r["energy_diode"] == pytest.approx(
        p["V_f"] * W(r["i_diode"]) + p["R_d"] * W(r["i_diode"] ** 2), rel=1e-5, abs=2 * leak)
    assert r["energy_load"] == pytest.approx(W(r["v_out"] ** 2) / p["R_load"], rel=1e-12)
    # i_c by KCL integrates to the capacitor's charge change
    v0, v1 = np.interp([t0, t1], r["t"], r["v_out"])
    assert W(r["i_c"]) == pytest.approx(C * (v1 - v0), rel=1e-5)
    assert r["t"][0] == 0.0 and r["i_L"][0] == 0.0 and r["v_out"][0] == 0.0


# ------------------------------------------------------------------------------ plumbing

def test_netlist_contents_step_rule_and_validation():
    net = boost_netlist(t_end=1e-3, V_c0=20.0, i_L0=3.0, **DCM)
    assert "sidiode" in net and "uic" in net and "IC=20.0" in net and "IC=3.0" in net
    assert "sw(vt=0.5 vh=0.1" in net and "PULSE(0 1 0" in net
    # CCM: T/200; DCM: ~120 steps on the diode ramp D2 T (D2 = 0.24): T/497
    assert boost_step({**P, **CCM}) == pytest.approx(T / 200)
    h = boost_step({**P, **DCM})
    d2 = dcm_with_diode_drop(Vin, D, 100.0, L, F, P["V_f"])["D2"]
    assert h == pytest.approx(d2 * T / 120) and h < T / 400
    with pytest.raises(TypeError):
        boost_netlist(t_end=1e-3, R_lod=5.0)
    with pytest.raises(ValueError):
        boost_netlist(t_end=1e-3, duty=1.5)
    with pytest.raises(ValueError):
        run_boost(t_end=1e-3, window=(0.0, 2e-3))
    with pytest.raises(NgspiceError, match="not found"):
        run_boost(t_end=1e-3, ngspice="ngspice-does-not-exist")
    assert math.isnan(dcm_ideal(Vin, D, 10.0, L, F)["v_out"])   # CCM: the DCM formula is void
