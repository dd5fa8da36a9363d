"""Checks of the ngspice reference harness (tests/reference/ngspice.py) against closed-form circuit
facts.  Independent of the simulator under test: nothing here imports ``bondgraph``.

Closed forms used (R1 = Rm + 2 R_on: switches on; R2 = Rm + 2 R_d: charging path; tau = Lm/R):
(1) duty = 1: RL step to emf/R1 (while i R_on < V_f no body diode conducts); above that Q2's body
    diode shares the current with its channel (piecewise-linear, still closed form).
(2) duty = 0, emf < V_uc0 + 2 V_f: the leads are effectively open, i = 0 (up to ~1e-8 A leakage).
(3) duty = 0, emf > V_uc0 + 2 V_f: series R2-Lm-Cuc circuit driven by emf - 2 V_f - V_uc0.
(4) PWM in periodic steady state with a frozen capacitor voltage: piecewise exponentials, in
    continuous and in discontinuous conduction; window means and efficiency in closed form.
(5) energy balance on ngspice's own waveforms, every loss computed from the element models.
(6) window statistics (RMS, extremes, element powers) against (1), (3) and (4), over windows
    that start and end anywhere (inside intervals, 1 ns after an edge), 100 Hz - 25.6 kHz.
"""

from __future__ import annotations

import math
import os
import subprocess

import numpy as np
import pytest
from scipy import integrate

from tests.reference.ngspice import (
    DEFAULTS,
    EDGE_DELAY,
    NgspiceError,
    braking_netlist,
    default_edge,
    pwm_step,
    read_raw,
    run_braking,
    window_integral,
)


Rm, Lm = DEFAULTS["Rm"], DEFAULTS["Lm"]
R_on, V_f, R_d = DEFAULTS["R_on"], DEFAULTS["V_f"], DEFAULTS["R_d"]
R1 = Rm + 2 * R_on
R2 = Rm + 2 * R_d

LEAK = 1e-6  # A: bound on roff leakage currents (actual ~1e-8 A)


# ------------------------------------------------------------------------------ (1) duty = 1

def test_duty_one_rl_step_matches_closed_form():
    emf = 10.0  # i*R_on = 0.29 V < V_f: Q2's body diode stays off
    r = run_braking(emf=emf, f_pwm=1000.0, duty=1.0, V_uc0=12.0, t_end=4e-3, window=(3e-3, 4e-3))
    t, i = r["t"], r["i_motor"]
    I = emf / R1
    exact = I * (1.0 - np.exp(-t * R1 / Lm))
    assert np.max(np.abs(i - exact)) < 1e-5 * I
    assert abs(i[-1] - I) < 1e-6 * I
    # terminal voltages: A at +i R_on, B at -i R_on; only the channels carry current
    assert abs(r["v_a"][-1] - I * R_on) < 1e-6
    assert abs(r["v_b"][-1] + I * R_on) < 1e-6
    for name in ("i_d1", "i_d2", "i_d3", "i_d4", "i_cuc"):
        assert np.max(np.abs(r[name])) < LEAK, name
    assert np.allclose(r["i_q1"], i, atol=LEAK) and np.allclose(r["i_q2"], -i, atol=LEAK)
    # no energy reaches the capacitor, the emf delivers emf*I
    assert abs(r["mean_power_cap"]) < 1e-6
    assert r["mean_power_emf"] == pytest.approx(emf * I, rel=1e-6)


def test_duty_one_body_diode_in_parallel_with_q2_channel():
    emf = 40.0  # i*R_on ~ 1.2 V > V_f: Q2's body diode conducts beside its (reverse) channel
    r = run_braking(emf=emf, f_pwm=1000.0, duty=1.0, V_uc0=12.0, t_end=4e-3)
    # Q2 + its body diode: v/R_on + (v - V_f)/R_d = i  ->  v = (i R_d + V_f) R_on / (R_on + R_d)
    Rp = R_on * R_d / (R_on + R_d)
    I = (emf - V_f * R_on / (R_on + R_d)) / (Rm + R_on + Rp)
    v = (I * R_d + V_f) * R_on / (R_on + R_d)
    assert v > V_f
    assert r["i_motor"][-1] == pytest.approx(I, rel=1e-6)
    assert r["v_b"][-1] == pytest.approx(-v, rel=1e-6)
    assert r["i_d2"][-1] == pytest.approx((v - V_f) / R_d, rel=1e-5)
    assert -r["i_q2"][-1] == pytest.approx(v / R_on, rel=1e-6)
    assert abs(r["i_d1"][-1]) < LEAK  # Q1's body diode is reverse biased


# ------------------------------------------------------------------------------ (2) duty = 0, open

@pytest.mark.parametrize("emf", [5.0, 12.0, 12.0 + 2 * V_f - 0.05])
def test_duty_zero_below_threshold_no_current(emf):
    r = run_braking(emf=emf, f_pwm=1000.0, duty=0.0, V_uc0=12.0, t_end=5e-3)
    assert np.max(np.abs(r["i_motor"])) < LEAK
    assert np.max(np.abs(r["v_uc"] - 12.0)) < 1e-9
    assert abs(r["mean_power_emf"]) < emf * LEAK


# ------------------------------------------------------------------------------ (3) duty = 0, charging

def _series_rlc(t, E, R, L, C):
    """Current and charge of a series RLC from rest, driven by a step E (overdamped)."""
    disc = R * R - 4 * L / C
    assert disc > 0
    s1 = (-R + math.sqrt(disc)) / (2 * L)
    s2 = (-R - math.sqrt(disc)) / (2 * L)
    k = E / (L * (s1 - s2))
    i = k * (np.exp(s1 * t) - np.exp(s2 * t))
    q = k * (np.expm1(s1 * t) / s1 - np.expm1(s2 * t) / s2)
    return i, q


def test_duty_zero_charges_capacitor_rlc_closed_form():
    emf, V0, C = 20.0, 12.0, 2e-3
    r = run_braking(emf=emf, f_pwm=1000.0, duty=0.0, V_uc0=V0, C_uc=C, t_end=12e-3)
    t = r["t"]
    i_ex, q_ex = _series_rlc(t, emf - 2 * V_f - V0, R2, Lm, C)
    peak = i_ex.max()
    assert np.max(np.abs(r["i_motor"] - i_ex)) < 1e-5 * peak
    assert np.max(np.abs(r["v_uc"] - (V0 + q_ex / C))) < 1e-5 * (emf - 2 * V_f - V0)
    # the path is D3 -> Cuc -> Q2's body diode
    assert np.allclose(r["i_d3"], r["i_motor"], atol=LEAK)
    assert np.allclose(r["i_d2"], r["i_motor"], atol=LEAK)
    assert np.max(np.abs(r["i_q1"])) < LEAK and np.max(np.abs(r["i_q2"])) < LEAK


def test_duty_zero_huge_capacitor_constant_current():
    emf, V0 = 20.0, 12.0
    r = run_braking(emf=emf, f_pwm=1000.0, duty=0.0, V_uc0=V0, C_uc=10.0, t_end=10e-3,
                    window=(5e-3, 10e-3))
    I = (emf - V0 - 2 * V_f) / R2
    # v_uc rises by ~3 mV on average over the window: a 5e-4 relative drift from the RL value
    assert r["mean_current"] == pytest.approx(I, rel=1e-3)
    i_ex, q_ex = _series_rlc(r["t"], emf - 2 * V_f - V0, R2, Lm, 10.0)
    assert np.max(np.abs(r["i_motor"] - i_ex)) < 1e-5 * I
    q_win = np.diff(np.interp([5e-3, 10e-3], r["t"], q_ex))[0]  # exact charge in the window
    assert r["mean_current"] == pytest.approx(q_win / 5e-3, rel=1e-6)
    # energy into the capacitor = v_uc * charge;  efficiency = v_uc / emf
    eff = np.mean(r["v_uc"][r["t"] >= 5e-3]) / emf
    assert r["efficiency"] == pytest.approx(eff, rel=1e-6)


# ------------------------------------------------------------------------------ (4) PWM steady state

def _pwm_segments(emf, Vuc, duty, f):
    """One period of the periodic steady state with frozen v_uc, phase 0 = switches turn on.

    Returns (T, segments); each segment (s0, s1, i(s0), I_inf, tau, kind) carries
    i = I_inf + (i(s0) - I_inf) exp(-(t - s0)/tau); kind "on" (channels), "off" (D3 + Q2's body
    diode) or "idle" (current extinct: discontinuous conduction).
    """
    T = 1.0 / f
    ton, toff = duty * T, (1 - duty) * T
    I1, tau1 = emf / R1, Lm / R1
    I2, tau2 = (emf - Vuc - 2 * V_f) / R2, Lm / R2
    assert I1 * R_on < V_f  # on-state: the body diodes stay off

    def end(i0, I, tau, dt):
        return I + (i0 - I) * math.exp(-dt / tau)

    def period(a):
        b = end(a, I1, tau1, ton)
        segs = [(0.0, ton, a, I1, tau1, "on")]
        if I2 < 0:
            tz = tau2 * math.log((b - I2) / (-I2))  # time for the current to reach zero
            if tz < toff:
                return 0.0, segs + [(ton, ton + tz, b, I2, tau2, "off"),
                                    (ton + tz, T, 0.0, 0.0, 1.0, "idle")]
        return end(b, I2, tau2, toff), segs + [(ton, T, b, I2, tau2, "off")]

    a = 0.0
    for _ in range(100000):
        c, segs = period(a)
        if abs(c - a) < 1e-15:
            break
        a = c
    return T, segs


def _pwm_window(emf, Vuc, duty, f, t0, t1, shift=0.0):
    """Exact integrals over any window [t0, t1] of the periodic waveform (edges at kT + shift).

    Returns q = int i, q2 = int i^2, the same restricted to the on / off segments (q_on, q2_on,
    q_off, q2_off), and lo / hi = min / max of i (each segment is monotonic: extremes at ends).
    """
    T, segs = _pwm_segments(emf, Vuc, duty, f)
    acc = dict.fromkeys(("q", "q2", "q_on", "q2_on", "q_off", "q2_off"), 0.0)
    lo, hi = math.inf, -math.inf
    k = math.floor((t0 - shift) / T) - 1
    while k * T + shift < t1:
        base = k * T + shift
        for s0, s1, x0, I, tau, kind in segs:
            a, b = max(t0, base + s0), min(t1, base + s1)
            if b <= a:
                continue
            A = x0 - I
            e0, e1 = math.exp(-(a - base - s0) / tau), math.exp(-(b - base - s0) / tau)
            q = I * (b - a) + A * tau * (e0 - e1)
            q2 = I * I * (b - a) + 2 * I * A * tau * (e0 - e1) + A * A * tau / 2 * (e0**2 - e1**2)
            acc["q"] += q
            acc["q2"] += q2
            if kind != "idle":
                acc["q_" + kind] += q
                acc["q2_" + kind] += q2
            lo, hi = min(lo, I + A * e0, I + A * e1), max(hi, I + A * e0, I + A * e1)
        k += 1
    return dict(acc, lo=lo, hi=hi)


def _pwm_periodic(emf, Vuc, duty, f):
    """Periodic steady state with frozen v_uc: (mean current, mean emf power, mean cap power)."""
    T = 1.0 / f
    c = _pwm_window(emf, Vuc, duty, f, 0.0, T)
    return c["q"] / T, emf * c["q"] / T, Vuc * c["q_off"] / T


@pytest.mark.parametrize(
    "emf, duty, f",
    [
        (15.0, 0.5, 6400.0),   # continuous conduction (emf > v_uc + 2 V_f)
        (12.0, 0.3, 1000.0),   # discontinuous: current dies out during the off time
        (12.0, 0.5, 25600.0),  # emf < v_uc + 2 V_f, but too short an off time to reach zero
    ],
)
def test_pwm_periodic_means_match_closed_form(emf, duty, f):
    Vuc = 12.0
    t_end = 4e-3 + 64 / f  # ~14 tau of settling, then a window of whole periods
    r = run_braking(emf=emf, f_pwm=f, duty=duty, V_uc0=Vuc, C_uc=1e4, t_end=t_end,
                    window=(t_end - 32 / f, t_end))
    i_mean, p_emf, p_cap = _pwm_periodic(emf, Vuc, duty, f)
    assert r["mean_current"] == pytest.approx(i_mean, rel=2e-5)
    assert r["mean_power_emf"] == pytest.approx(p_emf, rel=2e-5)
    assert r["mean_power_cap"] == pytest.approx(p_cap, rel=1e-4, abs=1e-6)
    if p_cap > 0:
        assert r["efficiency"] == pytest.approx(p_cap / p_emf, rel=1e-4)


# ------------------------------------------------------------------------------ (5) energy balance

@pytest.mark.parametrize("emf, duty, f", [(15.0, 0.5, 6400.0), (12.0, 0.3, 2000.0)])
def test_energy_balance_on_ngspice_waveforms(emf, duty, f):
    C = 10.0
    r = run_braking(emf=emf, f_pwm=f, duty=duty, V_uc0=12.0, C_uc=C, t_end=6e-3,
                    window=(1e-3, 6e-3))
    t0, t1 = r["window"]

    def W(y):
        return window_integral(r["t"], y, t0, t1)

    i = r["i_motor"]
    # KCL with the probe currents (they are separate branches, so this is a real check)
    assert np.max(np.abs(i - (r["i_q1"] - r["i_d1"] + r["i_d3"]))) < 1e-9 * np.max(np.abs(i)) + 1e-9

    # diodes follow the ideal model: i = max(0, (v - V_f)/R_d) up to leakage
    v_d3 = r["v_a"] - r["v_uc"]
    assert np.max(np.abs(r["i_d3"] - np.maximum(0, (v_d3 - V_f) / R_d))) < 1e-4

    e_emf = emf * W(i)
    e_rm = Rm * W(i * i)
    e_sw = R_on * (W(r["i_q1"] ** 2) + W(r["i_q2"] ** 2))
    e_d = sum(V_f * W(r[k]) + R_d * W(r[k] ** 2) for k in ("i_d1", "i_d2", "i_d3", "i_d4"))
    i0, i1 = np.interp([t0, t1], r["t"], i)
    d_el = 0.5 * Lm * (i1 * i1 - i0 * i0)
    d_ec = r["energy_cap"]
    residual = e_emf - (e_rm + e_sw + e_d + d_el + d_ec)
    assert abs(residual) < 2e-4 * e_emf, (residual, e_emf)
    # the capacitor's energy change equals the integral of v*i at its terminals
    assert W(r["v_uc"] * r["i_cuc"]) == pytest.approx(d_ec, rel=1e-5)
    assert r["mean_power_cap_vi"] == pytest.approx(r["mean_power_cap"], rel=1e-5)
    assert 0 < r["efficiency"] < 1
    # the harness's own element powers (mean of v*i from ngspice's node voltages and probe
    # currents) agree with the element laws above and close the balance; measured: 1e-6 of the
    # emf power (CCM), 3e-5 (DCM: diode kinks between samples)
    dt = t1 - t0
    assert r["mean_power_rm"] == pytest.approx(e_rm / dt, rel=1e-12)
    assert r["mean_power_switches"] == pytest.approx(e_sw / dt, rel=1e-4, abs=1e-6)
    assert r["mean_power_diodes"] == pytest.approx(e_d / dt, rel=1e-4, abs=1e-6)
    assert r["mean_power_lm"] == pytest.approx(d_el / dt, rel=1e-12, abs=1e-15)
    assert abs(r["power_residual"]) < 1e-4 * r["mean_power_emf"]


# ------------------------------------------------------------------------------ (6) window stats

# Tolerances from the measurements in the harness's docstring: on the 100 Hz - 25.6 kHz grid,
# duty 0.1-0.9, CCM and DCM, the mean current is within 1.8e-6, the RMS within 1.2e-5
# (trapezoid of i^2 at the max step), the extremes within 1e-6 of the peak.  Margin >= 2x.
TOL_MEAN, TOL_RMS, TOL_EXT = 1e-5, 2.5e-5, 1e-5
P_LEAK = 1e-6  # W: 1e9-ohm off-state dissipation in v*i (~1.6e-7 W per switch at 12.7 V)


def _rl_integrals(I, tau, t0, t1):
    """int i and int i^2 over [t0, t1] for i = I (1 - exp(-t/tau))."""
    def F1(t):
        return I * (t + tau * math.exp(-t / tau))

    def F2(t):
        return I * I * (t + 2 * tau * math.exp(-t / tau) - 0.5 * tau * math.exp(-2 * t / tau))
    return F1(t1) - F1(t0), F2(t1) - F2(t0)


@pytest.mark.parametrize("window", [(0.0, 0.25e-3), (0.07e-3, 0.61e-3), (2.5e-3, 4e-3)])
def test_duty_one_window_statistics_rl_step(window):
    emf, V0 = 10.0, 12.0
    r = run_braking(emf=emf, f_pwm=1000.0, duty=1.0, V_uc0=V0, t_end=4e-3, window=window)
    t0, t1 = window
    dt = t1 - t0
    I, tau = emf / R1, Lm / R1
    q, q2 = _rl_integrals(I, tau, t0, t1)
    i0, i1 = (I * (1 - math.exp(-x / tau)) for x in window)
    assert r["mean_current"] == pytest.approx(q / dt, rel=TOL_MEAN)
    assert r["rms_current"] == pytest.approx(math.sqrt(q2 / dt), rel=TOL_RMS)
    assert r["min_current"] == pytest.approx(i0, abs=TOL_EXT * I)   # monotonic rise
    assert r["max_current"] == pytest.approx(i1, abs=TOL_EXT * I)
    assert r["mean_power_rm"] == pytest.approx(Rm * q2 / dt, rel=2 * TOL_RMS)
    assert r["mean_power_switches"] == pytest.approx(2 * R_on * q2 / dt, rel=2 * TOL_RMS)
    assert abs(r["mean_power_diodes"]) < P_LEAK
    assert r["mean_power_lm"] == pytest.approx(0.5 * Lm * (i1**2 - i0**2) / dt,
                                               rel=1e-5, abs=1e-6 * emf * I)
    assert r["mean_power_emf"] == pytest.approx(emf * q / dt, rel=TOL_MEAN)
    assert abs(r["power_residual"]) < 1e-5 * r["mean_power_emf"]
    assert r["mean_v_uc"] == pytest.approx(V0, rel=1e-9)
    assert r["rms_v_uc"] == pytest.approx(V0, rel=1e-9)
    assert r["mean_power_leak"] == 0.0


CASES6 = [  # (f, emf, duty): CCM (emf 15) and DCM (emf 12 or 13) at 100 Hz .. 25.6 kHz
    (100.0, 15.0, 0.5), (100.0, 12.0, 0.3), (400.0, 12.0, 0.1), (1600.0, 12.0, 0.1),
    (1600.0, 12.0, 0.3), (3200.0, 13.0, 0.2), (6400.0, 15.0, 0.5), (12800.0, 12.0, 0.7),
    (25600.0, 12.0, 0.1), (25600.0, 15.0, 0.5), (25600.0, 12.0, 0.9),
]


@pytest.mark.parametrize("f, emf, duty", CASES6)
@pytest.mark.parametrize("where", ["inside", "after_edge"])
def test_pwm_window_statistics_match_closed_form(f, emf, duty, where):
    """Windows of ~n periods whose ends fall inside intervals, or 1 ns after / before an edge."""
    Vuc, T = 12.0, 1.0 / f
    n = max(2, min(10, int(0.02 / T)))       # 2 periods at 100 Hz, 10 at >= 1 kHz
    t_end = (math.ceil((4e-3 + (n + 2) * T) / T) + 0.37) * T   # 4 ms settling ~ 20 tau
    if where == "inside":
        window = (t_end - (n + 0.3) * T, t_end)                     # ends 0.37 T into a period
    else:
        k = math.floor(t_end / T) - 1
        window = ((k - n + duty) * T + 1e-9, k * T - 1e-9)          # just after off / before on
    r = run_braking(emf=emf, f_pwm=f, duty=duty, V_uc0=Vuc, C_uc=1e4, t_end=t_end, window=window)
    t0, t1 = window
    dt = t1 - t0
    te = default_edge(f, pwm_step(f, duty, Lm / Rm), None)   # ngspice flips 0.6 te late
    c = _pwm_window(emf, Vuc, duty, f, t0, t1, shift=EDGE_DELAY * te)
    assert r["mean_current"] == pytest.approx(c["q"] / dt, rel=TOL_MEAN)
    assert r["rms_current"] == pytest.approx(math.sqrt(c["q2"] / dt), rel=TOL_RMS)
    assert r["min_current"] == pytest.approx(c["lo"], abs=TOL_EXT * c["hi"])
    assert r["max_current"] == pytest.approx(c["hi"], abs=TOL_EXT * c["hi"])
    assert r["mean_power_rm"] == pytest.approx(Rm * c["q2"] / dt, rel=2 * TOL_RMS)
    assert r["mean_power_switches"] == pytest.approx(2 * R_on * c["q2_on"] / dt,
                                                     rel=2 * TOL_RMS, abs=P_LEAK)
    p_d = 2 * (V_f * c["q_off"] + R_d * c["q2_off"]) / dt
    assert r["mean_power_diodes"] == pytest.approx(p_d, rel=2 * TOL_RMS, abs=P_LEAK)
    # C_uc = 1e4 F freezes v_uc (it moves by ~1e-8 V), so mean_power_cap (energy difference) is
    # round-off dominated (see the harness docstring); the v*i form is exact here
    assert r["mean_power_cap_vi"] == pytest.approx(Vuc * c["q_off"] / dt, rel=TOL_RMS,
                                                   abs=P_LEAK)
    assert r["mean_v_uc"] == pytest.approx(Vuc, rel=1e-6)   # charging: ~5 A * 5 ms / 1e4 F


def _rlc_v_uc(t, E, R, L, C, V0):
    return V0 + _series_rlc(np.asarray(t, float), E, R, L, C)[1] / C


def test_duty_zero_window_statistics_of_v_uc_and_peak_current():
    """Charging R2-Lm-Cuc (C = 2 mF): v_uc rises by ~6 V; window across the current peak."""
    emf, V0, C = 20.0, 12.0, 2e-3
    t0, t1 = 0.37e-3, 7.3e-3
    r = run_braking(emf=emf, f_pwm=1000.0, duty=0.0, V_uc0=V0, C_uc=C, t_end=8e-3,
                    window=(t0, t1))
    E = emf - 2 * V_f - V0
    dt = t1 - t0
    quad = lambda g: integrate.quad(g, t0, t1, epsabs=0, epsrel=1e-13, limit=200)[0]  # noqa: E731
    v_mean = quad(lambda x: _rlc_v_uc(x, E, R2, Lm, C, V0)) / dt
    v_rms = math.sqrt(quad(lambda x: _rlc_v_uc(x, E, R2, Lm, C, V0) ** 2) / dt)
    i_of = lambda x: float(_series_rlc(np.array([x]), E, R2, Lm, C)[0][0])  # noqa: E731
    i_rms = math.sqrt(quad(lambda x: i_of(x) ** 2) / dt)
    disc = math.sqrt(R2 * R2 - 4 * Lm / C)
    s1, s2 = (-R2 + disc) / (2 * Lm), (-R2 - disc) / (2 * Lm)
    t_peak = math.log(s2 / s1) / (s1 - s2)
    assert t0 < t_peak < t1
    peak = i_of(t_peak)
    assert r["mean_v_uc"] == pytest.approx(v_mean, rel=1e-6)
    assert r["rms_v_uc"] == pytest.approx(v_rms, rel=1e-6)
    assert r["rms_current"] == pytest.approx(i_rms, rel=TOL_RMS)
    assert r["max_current"] == pytest.approx(peak, rel=1e-5)
    assert r["min_current"] == pytest.approx(min(i_of(t0), i_of(t1)), abs=1e-5 * peak)
    # capacitor power from its energy change equals v_uc * i at the rail
    q_e = C * (_rlc_v_uc(t1, E, R2, Lm, C, V0) ** 2 - _rlc_v_uc(t0, E, R2, Lm, C, V0) ** 2) / 2
    assert r["mean_power_cap"] == pytest.approx(q_e / dt, rel=1e-5)
    assert r["mean_power_cap_vi"] == pytest.approx(q_e / dt, rel=1e-5)
    assert abs(r["power_residual"]) < 1e-5 * r["mean_power_emf"]


# ------------------------------------------------------------------------------ harness plumbing

def test_netlist_contents_and_validation():
    net = braking_netlist(emf=10.0, f_pwm=6400.0, duty=0.25, V_uc0=12.0, t_end=1e-3)
    assert "sidiode" in net and "uic" in net and "IC=12.0" in net
    T = 1 / 6400.0
    h = 0.25 * T / 80                      # the short on-interval sets the max step
    assert pwm_step(6400.0, 0.25, Lm / Rm) == h and f"0 {h!r} uic" in net
    te = 1e-3 * h                          # the edge follows the step (< 1 ns)
    assert f"PULSE(0 1 0 {te!r} {te!r} {0.25 * T - te!r} {T!r})" in net
    # 25.6 kHz, duty 0.5 keeps T/200 (the benchmarks' baseline); tau/200 where transients fill
    # the period (T < 25 tau: 1600 Hz), tau/100 where they do not (100 Hz); edge <= 1 ns
    assert pwm_step(25600.0, 0.5, Lm / Rm) == 1 / 25600.0 / 200
    assert pwm_step(1600.0, 0.5, Lm / Rm) == Lm / Rm / 200
    assert pwm_step(100.0, 0.5, Lm / Rm) == Lm / Rm / 100
    assert default_edge(100.0, Lm / Rm / 100, None) == 1e-9
    assert "DC 1" in braking_netlist(emf=1.0, f_pwm=1e3, duty=1.0, V_uc0=1.0, t_end=1e-3)
    assert "VP" not in braking_netlist(emf=1.0, f_pwm=1e3, duty=0.5, V_uc0=1.0, t_end=1e-3,
                                       probes=False)
    with pytest.raises(ValueError):
        braking_netlist(emf=1.0, f_pwm=1e3, duty=1.5, V_uc0=1.0, t_end=1e-3)
    with pytest.raises(ValueError):
        braking_netlist(emf=1.0, f_pwm=-1.0, duty=0.5, V_uc0=1.0, t_end=1e-3)


def test_probe_free_netlist_gives_same_waveform():
    kw = dict(emf=15.0, f_pwm=6400.0, duty=0.5, V_uc0=12.0, t_end=3e-3)
    a = run_braking(**kw)
    b = run_braking(probes=False, **kw)
    assert b["mean_current"] == pytest.approx(a["mean_current"], rel=1e-6)
    assert b["mean_power_cap"] == pytest.approx(a["mean_power_cap"], rel=1e-5)
    assert a["wall_seconds"] > 0 and a["ngspice_stats"].get("accepted_points", 0) > 100


def test_missing_ngspice_raises_clear_error():
    with pytest.raises(NgspiceError, match="not found"):
        run_braking(emf=1.0, f_pwm=1e3, duty=0.5, V_uc0=1.0, t_end=1e-3,
                    ngspice="ngspice-does-not-exist")


def test_ngspice_failure_reports_output(monkeypatch):
    import tests.reference.ngspice as ref

    with pytest.raises(ValueError):  # rejected before ngspice is started
        run_braking(emf=1.0, f_pwm=1e3, duty=0.5, V_uc0=1.0, t_end=0.0)
    good = ref.braking_netlist
    monkeypatch.setattr(
        ref, "braking_netlist", lambda **kw: good(**kw).replace("sidiode(", "nosuchmodel(")
    )
    with pytest.raises(NgspiceError, match="ngspice failed") as err:
        run_braking(emf=1.0, f_pwm=1e3, duty=0.5, V_uc0=1.0, t_end=1e-3)
    assert "--- stderr ---" in str(err.value) and "error on line" in str(err.value).lower()


def test_ascii_raw_matches_binary_raw(tmp_path):
    net = braking_netlist(emf=15.0, f_pwm=6400.0, duty=0.5, V_uc0=12.0, t_end=1e-3)
    for kind in ("binary", "ascii"):
        d = tmp_path / kind
        d.mkdir()
        (d / "c.cir").write_text(net.replace("set filetype=binary", f"set filetype={kind}"))
        subprocess.run(["ngspice", "-b", "c.cir"], cwd=d, capture_output=True, check=True,
                       stdin=subprocess.DEVNULL)
    b = read_raw(os.fspath(tmp_path / "binary" / "out.raw"))
    a = read_raw(os.fspath(tmp_path / "ascii" / "out.raw"))
    assert set(a) == set(b) and len(a["time"]) == len(b["time"]) > 100
    for k in b:
        assert np.allclose(a[k], b[k], rtol=1e-9, atol=1e-12), k
