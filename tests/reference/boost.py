"""Independent ngspice reference for a PWM boost converter, with its textbook steady state.

Like ``tests/reference/ngspice.py`` (whose gate, switch and diode models, runner, raw reader and
window statistics are imported here) this module does *not* import ``bondgraph`` or ``solvers``.

Circuit
-------
::

    Vin(+) --[R_L]-- n1 --[L]-->-- X --[D: V_f, R_d]-->-- OUT ---+---------+
                                   |                             |         |
                              S (R_on / 1e9 ohm)            C (V_c0)    R_load
                                   |                             |         |
    Vin(-) ------------------------+-----------------------------+---------+  GND

* ``i_L`` through L from n1 to X (``IC = i_L0``); ``v_out`` = V(OUT) (``IC = V_c0``, ``uic``).
* S: voltage-controlled switch X -> GND (RON = ``R_on``, ROFF = 1e9 ohm), ONE PWM command, phase
  0: ON during ``[kT, kT + duty T)`` (gate edge ``t_edge``, flip ``0.6 t_edge`` after the ideal
  edge, as in the braking harness).  No body diode: i_L cannot reverse through S.
* D: XSPICE ``sidiode`` X -> OUT (``V_f``, ``R_d``, 1e9 ohm off; exact piecewise-linear).
* Zero-volt probes give ``i_switch`` (X -> GND) and ``i_diode`` (X -> OUT); ``i_in`` is the current
  delivered by Vin (out of its + terminal, ngspice's own source current); ``i_c`` =
  ``i_diode - v_out/R_load`` (KCL; no probe in series with C, see the braking harness).

Defaults: Vin 12 V, L 100 uH, R_L 0.05 ohm, C 100 uF, R_load 10 ohm, R_on 0.01 ohm, V_f 0.7 V,
R_d 0.01 ohm, f_pwm 20 kHz, duty 0.5, V_c0 = i_L0 = 0.  Numerics as in the braking harness
(``.options reltol=1e-5 ... method=trap``; max step :func:`~tests.reference.ngspice.pwm_step`
over ``tau`` = sqrt(L C), R_load C, L/(R_L + R_on): T/200 with the defaults) and, in
discontinuous conduction (predicted by :func:`dcm_with_diode_drop`), also ``D2 T/120`` (``D2 T``:
diode conduction time; T/497 at R_load = 100 ohm): the trapezoid of ``i_L^2`` over a ramp of n
steps from zero is ``1/(2 n^2)`` too large, so the DCM triangle needs ~120 steps per ramp for an
RMS within 1e-5.

Steady state from first principles (Erickson & Maksimovic, *Fundamentals of Power Electronics*,
2nd ed., ch. 2 (CCM: volt-second and charge balance, small-ripple approximation), ch. 3 (the
averaged model with losses) and ch. 5 (DCM))
---------------------------------------------------------------------------------------------------
Inductor volt-second balance ``<v_L> = 0`` and capacitor charge balance ``<i_C> = 0`` in periodic
steady state are EXACT.  With the switch state ``q`` (1 = on) they read::

    Vin - R_L <i> - R_on <q i> - <(1-q)(V_f + R_d i + v)> = 0,      <(1-q) i> = <v>/R

* :func:`ccm_ideal` (R_L = R_on = R_d = V_f = 0): ``Vout = Vin/(1-D)``, ``I_L = Vout/(R (1-D))``,
  peak-to-peak ripples ``di = Vin D T/L`` and ``dv = Vout D T/(R C)`` (Erickson's ``Delta`` is
  half of these).  di is exact for the lossless converter (i' = Vin/L while on).
* :func:`ccm_averaged` (the averaged model with losses)::

      Vin - I R_L - D I R_on - (1-D)(V_f + I R_d + Vout) = 0,   Vout/R = (1-D) I
      -> I = (Vin - (1-D) V_f) / (R_L + D R_on + (1-D) R_d + (1-D)^2 R),  Vout = (1-D) R I

  exact for the averaged model; for the switched circuit it replaces ``<q i>`` by ``D<i>``
  (exact for straight ramps: both interval means are the midpoint) and ``<(1-q) v>`` by
  ``(1-D)<v>``.  The latter is the approximation that matters: ``<v> - Vin/(1-D) = D (v_on -
  v_off)`` (interval means of v; lossless case) and, i_C falling with i_L, the off-interval v is a
  concave parabola ``di (1-D) T/(12 C)`` above its chord, so ``<v>`` is LOW by
  ``~D di (1-D) T/(12 C)`` = 31 mV, 0.13 % (measured against the exact steady state: 0.144 %
  lossless, 0.135 % with the defaults).  The same ripple bends the off-interval current ramp:
  ``<i>`` differs from ``<v>/(R (1-D))`` by ``~D dv (1-D) T/(12 L)`` (1.3e-3 lossless, 5e-4 with
  the defaults), and I_L (averaged model) is 0.18 % high.  The ripple ``(Vin - (R_L + R_on) I)
  D T/L`` is within 5e-5; ``ccm_ideal``'s di within the lossless circuit's resistive drop.
  The resistances themselves are exact in the averaged model (linear in i), but its losses use
  ``I^2`` for ``<i^2> = I^2 + di^2/12``: efficiency 7.6e-4 high.
* :func:`dcm_ideal`: ``K = 2L/(R T)``, CCM iff ``K > K_crit = D (1-D)^2``; in DCM
  ``Vout/Vin = (1 + sqrt(1 + 4 D^2/K))/2``, diode interval ``D2 = D Vin/(Vout - Vin)``, peak
  ``i_pk = Vin D T/L``.  :func:`dcm_with_diode_drop` keeps V_f: ``Vout (Vout + V_f - Vin) =
  Vin^2 D^2/K``.  Both neglect the capacitor ripple (v during diode conduction taken as <v>):
  bounded by ``0.6 dv/2`` (1.2e-3 at R = 100 ohm; measured 2.7e-5 in Vout, 9e-4 in D2 for the
  lossless circuit), and the resistances: the on-interval drop (R_L + R_on) i_pk/2 lowers i_pk by
  (R_L + R_on) D T/(2L) = 0.75 % with the defaults, Vout by ~0.6 %, plus ~0.2 % from R_L + R_d
  on the down ramp (measured: Vout 0.81 % below :func:`dcm_with_diode_drop`).
* :func:`periodic_steady_state`: the EXACT periodic steady state of the piecewise-linear circuit
  (ideal switch and diode, leakage neglected: ~1e-8 relative), from the closed-form 2x2 matrix
  exponential of each interval (Cayley-Hamilton; agrees with scipy's expm to 2e-16) (CCM: one
  linear solve; DCM: root of the one-dimensional return map, with the diode's extinction time
  found by root finding); integrals by 16-point Gauss-Legendre per segment (the integrand is
  analytic there: error ~1e-15).  It is the tight yardstick for :func:`run_boost`.

Measured (tests/test_boost_reference.py): ngspice vs the exact periodic steady state over whole
periods and over windows ending inside intervals, CCM (R_load 10) / DCM (R_load 100): mean i_L
and v_out <= 1e-7 / 3.3e-7, RMS of i_L 3.2e-6 / 8e-6 (trapezoid of i^2), RMS of v_out <= 1e-7,
min/max <= 6.4e-7 of the peak, every mean power within 6e-7 of the input power; the energy
balance on ngspice's own waveforms closes to 2.5e-7 (steady state) and 3.1e-7 (start-up from
rest) of the input energy.  Cost: 40 periods take 0.05 s (CCM) / 0.15 s (DCM) of ngspice.
ngspice notes: the t = 0 point is missing from the raw file with ``uic`` (rebuilt here); at diode
extinction ngspice shrinks its steps as i_L -> 0 (no trapezoidal ringing; |i_L| < 4e-8 A while
idle).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.optimize import brentq

from tests.reference.ngspice import (
    NgspiceError,
    _check,
    _fmt,
    check_window,
    clean_vectors,
    control_block,
    default_edge,
    ngspice_available,
    options_line,
    pwm_gate,
    pwm_step,
    run_netlist,
    sidiode_model,
    switch_model,
    window_extrema,
    window_integral,
    window_mean,
    window_rms,
)

__all__ = [
    "BOOST_DEFAULTS", "boost_netlist", "boost_step", "run_boost", "ccm_ideal", "ccm_averaged",
    "dcm_ideal", "dcm_with_diode_drop", "periodic_steady_state", "pss_window",
]

#: Default circuit parameters (SI).
BOOST_DEFAULTS: dict[str, float] = {
    "Vin": 12.0, "L": 100e-6, "R_L": 0.05, "C": 100e-6, "R_load": 10.0, "R_on": 0.01,
    "V_f": 0.7, "R_d": 0.01, "f_pwm": 20e3, "duty": 0.5, "V_c0": 0.0, "i_L0": 0.0,
}
_CIRCUIT = ("Vin", "L", "R_L", "C", "R_load", "R_on", "V_f", "R_d", "f_pwm", "duty")


def _params(kw: dict[str, Any]) -> dict[str, float]:
    unknown = set(kw) - set(BOOST_DEFAULTS)
    if unknown:
        raise TypeError(f"unknown boost parameter(s): {sorted(unknown)}")
    p = {**BOOST_DEFAULTS, **kw}
    for k in ("L", "C", "R_load", "R_on", "R_d", "f_pwm"):
        p[k] = _check(k, p[k], positive=True)
    for k in ("R_L", "V_f"):
        p[k] = _check(k, p[k], nonneg=True)
    for k in ("Vin", "V_c0", "i_L0", "duty"):
        p[k] = _check(k, p[k])
    if not 0.0 <= p["duty"] <= 1.0:
        raise ValueError(f"duty must be in [0, 1], got {p['duty']!r}")
    return p


# ----------------------------------------------------------------------------- textbook relations

def ccm_ideal(Vin: float, duty: float, R_load: float, L: float, f_pwm: float,
              C: float | None = None) -> dict[str, float]:
    """Lossless CCM steady state (small-ripple approximation, Erickson & Maksimovic ch. 2).

    Returns ``v_out = Vin/(1-D)``, ``i_L = v_out/(R (1-D))``, ``ripple_i = Vin D T/L`` (peak to
    peak), ``i_min``, ``i_max``, ``rms_i_L = sqrt(i_L^2 + ripple_i^2/12)`` (triangle) and, with
    ``C``, ``ripple_v = v_out D T/(R C)``.
    """
    D, T = duty, 1.0 / f_pwm
    v = Vin / (1.0 - D)
    i = v / (R_load * (1.0 - D))
    di = Vin * D * T / L
    out = dict(v_out=v, i_L=i, ripple_i=di, i_min=i - di / 2, i_max=i + di / 2,
               rms_i_L=math.sqrt(i * i + di * di / 12.0))
    if C is not None:
        out["ripple_v"] = v * D * T / (R_load * C)
    return out


def ccm_averaged(Vin: float, duty: float, R_load: float, L: float, f_pwm: float, R_L: float,
                 R_on: float, V_f: float, R_d: float) -> dict[str, float]:
    """CCM steady state of the averaged model with losses (Erickson & Maksimovic ch. 3).

    Solves ``Vin - I R_L - D I R_on - (1-D)(V_f + I R_d + Vout) = 0``, ``Vout/R = (1-D) I``.
    Returns ``v_out``, ``i_L``, ``ripple_i`` = ``(Vin - i_L (R_L + R_on)) D T/L`` (on-interval
    slope at the mean current), ``efficiency`` = ``Vout^2/R / (Vin I)``, and the mean losses
    ``p_rl = R_L I^2``, ``p_switch = D R_on I^2``, ``p_diode = (1-D)(V_f I + R_d I^2)`` (these
    use <i^2> = I^2, i.e. neglect the ripple's ``di^2/12``).
    """
    D, T = duty, 1.0 / f_pwm
    i = (Vin - (1.0 - D) * V_f) / (R_L + D * R_on + (1.0 - D) * R_d + (1.0 - D) ** 2 * R_load)
    v = (1.0 - D) * R_load * i
    return dict(v_out=v, i_L=i, ripple_i=(Vin - i * (R_L + R_on)) * D * T / L,
                efficiency=v * v / R_load / (Vin * i), p_rl=R_L * i * i,
                p_switch=D * R_on * i * i, p_diode=(1.0 - D) * (V_f * i + R_d * i * i))


def dcm_ideal(Vin: float, duty: float, R_load: float, L: float, f_pwm: float) -> dict[str, Any]:
    """Lossless boost, CCM/DCM boundary and DCM steady state (Erickson & Maksimovic ch. 5).

    Returns ``K = 2L/(R T)``, ``K_crit = D (1-D)^2``, ``mode`` ("dcm" if K < K_crit), and for DCM
    ``v_out = Vin (1 + sqrt(1 + 4 D^2/K))/2``, ``D2 = D Vin/(v_out - Vin)``, ``i_pk = Vin D T/L``,
    ``i_L = i_pk (D + D2)/2`` (mean), ``rms_i_L = i_pk sqrt((D + D2)/3)`` (nan in CCM).
    """
    D, T = duty, 1.0 / f_pwm
    K = 2.0 * L / (R_load * T)
    out: dict[str, Any] = dict(K=K, K_crit=D * (1.0 - D) ** 2)
    out["mode"] = "dcm" if K < out["K_crit"] else "ccm"
    v = Vin * (1.0 + math.sqrt(1.0 + 4.0 * D * D / K)) / 2.0
    return dict(out, **_dcm_pulse(Vin, D, T, L, v, v - Vin, out["mode"]))


def dcm_with_diode_drop(Vin: float, duty: float, R_load: float, L: float, f_pwm: float,
                        V_f: float) -> dict[str, Any]:
    """DCM steady state with the diode drop kept (resistances and capacitor ripple neglected).

    Energy balance per period: the inductor's down-slope is ``(Vout + V_f - Vin)/L``, so
    ``D2 = D Vin/(Vout + V_f - Vin)`` and the diode charge ``i_pk D2 T/2 = Vout T/R`` give
    ``Vout (Vout + V_f - Vin) = Vin^2 D^2/K``.  Same keys as :func:`dcm_ideal`.
    """
    D, T = duty, 1.0 / f_pwm
    K = 2.0 * L / (R_load * T)
    b = Vin - V_f
    v = (b + math.sqrt(b * b + 4.0 * Vin * Vin * D * D / K)) / 2.0
    out: dict[str, Any] = dict(K=K, K_crit=D * (1.0 - D) ** 2)
    out["mode"] = "dcm" if K < out["K_crit"] else "ccm"
    return dict(out, **_dcm_pulse(Vin, D, T, L, v, v + V_f - Vin, out["mode"]))


def _dcm_pulse(Vin: float, D: float, T: float, L: float, v: float, v_down: float, mode: str):
    if mode != "dcm":   # the DCM relations do not apply
        return dict.fromkeys(("v_out", "D2", "i_pk", "i_L", "rms_i_L"), math.nan)
    i_pk = Vin * D * T / L
    D2 = D * Vin / v_down
    return dict(v_out=v, D2=D2, i_pk=i_pk, i_L=i_pk * (D + D2) / 2,
                rms_i_L=i_pk * math.sqrt((D + D2) / 3.0))


# ----------------------------------------------------------------------------- exact steady state

_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


def _modes(p: dict[str, float]) -> dict[str, tuple[tuple[float, ...], tuple[float, float]]]:
    """x = (i_L, v_out), x' = A x + u per topology ("on", "off": diode on, "idle"); A is
    (a11, a12, a21, a22).  Plain floats: 2x2 closed forms, no BLAS/LAPACK (OpenBLAS threads
    made scipy's expm 3-10x slower here whenever another process kept the 2 cores busy)."""
    L, C, RC = p["L"], p["C"], p["R_load"] * p["C"]
    return {"on": ((-(p["R_L"] + p["R_on"]) / L, 0.0, 0.0, -1.0 / RC), (p["Vin"] / L, 0.0)),
            "off": ((-(p["R_L"] + p["R_d"]) / L, -1.0 / L, 1.0 / C, -1.0 / RC),
                    ((p["Vin"] - p["V_f"]) / L, 0.0)),
            "idle": ((0.0, 0.0, 0.0, -1.0 / RC), (0.0, 0.0))}


def _mv(M, x):
    return (M[0] * x[0] + M[1] * x[1], M[2] * x[0] + M[3] * x[1])


def _flow(A, u, s: float):
    """(E, g) with x(s) = E x(0) + g for x' = A x + u: E = e^{A s} by Cayley-Hamilton
    (``e^{ms} [c I + S (A - m I)]``, m = tr/2, q^2 = m^2 - det, c = cosh/cos, S = sinh/sin over q),
    ``g = A^-1 (E - I) u`` with ``E - I`` formed from expm1 (no cancellation at small s)."""
    a, b, c, d = A
    m = 0.5 * (a + d)
    disc = (0.5 * (a - d)) ** 2 + b * c          # m^2 - det
    if disc > 0:
        q = math.sqrt(disc)
        cm1, S = 2.0 * math.sinh(0.5 * q * s) ** 2, math.sinh(q * s) / q      # cosh - 1
    elif disc < 0:
        q = math.sqrt(-disc)
        cm1, S = -2.0 * math.sin(0.5 * q * s) ** 2, math.sin(q * s) / q       # cos - 1
    else:
        cm1, S = 0.0, s
    em1 = math.expm1(m * s)
    d11, d22 = 1.0 + cm1 + S * (a - m), 1.0 + cm1 + S * (d - m)
    E = ((1.0 + em1) * d11, (1.0 + em1) * S * b, (1.0 + em1) * S * c, (1.0 + em1) * d22)
    Em1 = (em1 * d11 + cm1 + S * (a - m), E[1], E[2], em1 * d22 + cm1 + S * (d - m))
    det = a * d - b * c
    if u == (0.0, 0.0):
        return E, (0.0, 0.0)
    if det == 0.0:
        raise ValueError("singular mode matrix with a source term")
    w = _mv(Em1, u)
    return E, ((d * w[0] - b * w[1]) / det, (a * w[1] - c * w[0]) / det)


def _at(mode, x, s: float) -> tuple[float, float]:
    E, g = _flow(*mode, s)
    y = _mv(E, x)
    return (y[0] + g[0], y[1] + g[1])


def periodic_steady_state(**kw: float) -> dict[str, Any]:
    """Exact periodic steady state of the piecewise-linear boost converter (see module docstring).

    Takes the circuit parameters of :data:`BOOST_DEFAULTS` (``V_c0``/``i_L0`` are ignored).
    Returns ``mode`` ("ccm"/"dcm"), ``x0`` = (i_L, v_out) at ``kT`` (switch turn-on: the
    initial condition that starts ngspice in steady state), ``t_zero`` (DCM: diode extinction
    time after ``kT``), ``segments`` and the per-period statistics of :func:`pss_window` over
    ``[0, T]`` (``mean_i_L``, ``rms_i_L``, ``min_i_L``, ``max_i_L``, ``mean_v_out``, ...).
    """
    p = _params(kw)
    D, T = p["duty"], 1.0 / p["f_pwm"]
    if not 0.0 < D < 1.0:
        raise ValueError("periodic_steady_state needs 0 < duty < 1")
    m = _modes(p)
    ton, toff = D * T, (1.0 - D) * T
    (P, g_on), (Q, g_off) = _flow(*m["on"], ton), _flow(*m["off"], toff)
    # x0 = Q (P x0 + g_on) + g_off: solve (I - Q P) x0 = Q g_on + g_off (Cramer)
    QP = (Q[0] * P[0] + Q[1] * P[2], Q[0] * P[1] + Q[1] * P[3],
          Q[2] * P[0] + Q[3] * P[2], Q[2] * P[1] + Q[3] * P[3])
    M = (1.0 - QP[0], -QP[1], -QP[2], 1.0 - QP[3])
    r = _mv(Q, g_on)
    r = (r[0] + g_off[0], r[1] + g_off[1])
    det = M[0] * M[3] - M[1] * M[2]
    x0 = ((M[3] * r[0] - M[1] * r[1]) / det, (M[0] * r[1] - M[2] * r[0]) / det)
    if x0[0] > 0.0:  # the current stays positive through the off interval: CCM
        segs = [(0.0, ton, "on", x0), (ton, T, "off", _at(m["on"], x0, ton))]
        mode, tz = "ccm", None
    else:
        def extinction(x1) -> float:   # diode current reaches zero
            f = lambda s: _at(m["off"], x1, s)[0]  # noqa: E731
            if f(toff) >= 0.0:   # no extinction (only while bracketing v0)
                return toff
            return brentq(f, 0.0, toff, xtol=1e-16 * T, rtol=1e-15)

        def ret(v0: float) -> float:   # v(T) - v0 of the return map (DCM: i_L(0) = 0)
            x1 = _at(m["on"], (0.0, v0), ton)
            tz = extinction(x1)
            v_tz = _at(m["off"], x1, tz)[1]
            return v_tz * math.exp(-(toff - tz) / (p["R_load"] * p["C"])) - v0

        est = dcm_with_diode_drop(p["Vin"], D, p["R_load"], p["L"], p["f_pwm"], p["V_f"])
        v0 = brentq(ret, max(p["Vin"] - p["V_f"], 0.0) + 1e-9, 3.0 * est["v_out"],
                    xtol=1e-14, rtol=1e-15)
        x0 = (0.0, v0)
        x1 = _at(m["on"], x0, ton)
        tz = extinction(x1)
        x2 = (0.0, _at(m["off"], x1, tz)[1])
        segs = [(0.0, ton, "on", x0), (ton, ton + tz, "off", x1), (ton + tz, T, "idle", x2)]
        mode = "dcm"
    pss: dict[str, Any] = dict(mode=mode, x0=np.array(x0),
                               t_zero=(None if mode == "ccm" else ton + tz),
                               segments=segs, params=p, T=T)
    pss.update(pss_window(pss, 0.0, T))
    return pss


def pss_window(pss: dict[str, Any], t0: float, t1: float, shift: float = 0.0) -> dict[str, float]:
    """Statistics of the exact periodic steady state over any window ``[t0, t1]``.

    ``shift`` moves the switching instants to ``kT + shift`` (ngspice flips them
    ``EDGE_DELAY * t_edge`` late).
    Returns ``mean_i_L``, ``rms_i_L``, ``min_i_L``, ``max_i_L``, ``mean_v_out``, ``rms_v_out``,
    ``min_v_out``, ``max_v_out`` (extremes of v sampled at 16 nodes per segment; exact for i_L,
    monotonic per segment), and the mean powers ``p_in`` (Vin i_L), ``p_load``, ``p_rl``,
    ``p_switch`` (R_on i^2, on), ``p_diode`` (V_f i + R_d i^2, off), ``p_l``, ``p_c`` (energy
    change rates of L and C) -- ``p_in`` equals the sum of the others to round-off.
    """
    p, T, m = pss["params"], pss["T"], _modes(pss["params"])
    acc = dict.fromkeys(("i", "i2", "v", "v2", "i2_on", "i_off", "i2_off"), 0.0)
    ext = {"i": [math.inf, -math.inf], "v": [math.inf, -math.inf]}
    x_ends = []
    k = math.floor((t0 - shift) / T) - 1
    while k * T + shift < t1:
        base = k * T + shift
        for s0, s1, kind, xs in pss["segments"]:
            a, b = max(t0, base + s0), min(t1, base + s1)
            if b <= a:
                continue
            nodes = np.concatenate(([a], 0.5 * (b - a) * _GL_X + 0.5 * (a + b), [b]))
            X = np.array([_at(m[kind], xs, tau - base - s0) for tau in nodes])
            if kind == "idle":
                X[:, 0] = 0.0
            if a == t0:
                x_ends.insert(0, X[0])
            if b == t1:
                x_ends.append(X[-1])
            w = 0.5 * (b - a) * _GL_W
            i, v = X[1:-1, 0], X[1:-1, 1]
            sums = {"i": np.sum(w * i), "i2": np.sum(w * i * i), "v": np.sum(w * v),
                    "v2": np.sum(w * v * v)}      # elementwise: no BLAS calls
            for key in ("i", "i2", "v", "v2"):
                acc[key] += float(sums[key])
            if kind == "on":
                acc["i2_on"] += float(sums["i2"])
            elif kind == "off":
                acc["i_off"] += float(sums["i"])
                acc["i2_off"] += float(sums["i2"])
            for name, col in (("i", 0), ("v", 1)):
                ext[name][0] = min(ext[name][0], X[:, col].min())
                ext[name][1] = max(ext[name][1], X[:, col].max())
        k += 1
    dt = t1 - t0
    (i0, v0), (i1, v1) = x_ends[0], x_ends[-1]
    return dict(
        mean_i_L=acc["i"] / dt, rms_i_L=math.sqrt(acc["i2"] / dt), min_i_L=ext["i"][0],
        max_i_L=ext["i"][1], mean_v_out=acc["v"] / dt, rms_v_out=math.sqrt(acc["v2"] / dt),
        min_v_out=ext["v"][0], max_v_out=ext["v"][1], p_in=p["Vin"] * acc["i"] / dt,
        p_load=acc["v2"] / (p["R_load"] * dt), p_rl=p["R_L"] * acc["i2"] / dt,
        p_switch=p["R_on"] * acc["i2_on"] / dt,
        p_diode=(p["V_f"] * acc["i_off"] + p["R_d"] * acc["i2_off"]) / dt,
        p_l=0.5 * p["L"] * (i1 * i1 - i0 * i0) / dt, p_c=0.5 * p["C"] * (v1 * v1 - v0 * v0) / dt,
    )


# ----------------------------------------------------------------------------- ngspice

def boost_step(p: dict[str, float]) -> float:
    """Default max step (module docstring): PWM, time-constant and DCM-ramp limits."""
    taus = (math.sqrt(p["L"] * p["C"]), p["R_load"] * p["C"], p["L"] / (p["R_L"] + p["R_on"]))
    h = pwm_step(p["f_pwm"], p["duty"], *taus)
    D = p["duty"]
    if 0.0 < D < 1.0:
        est = dcm_with_diode_drop(p["Vin"], D, p["R_load"], p["L"], p["f_pwm"], p["V_f"])
        if est["mode"] == "dcm":
            h = min(h, est["D2"] / p["f_pwm"] / 120.0)
    return h


def boost_netlist(*, t_end: float, t_step: float | None = None, max_step: float | None = None,
                  t_edge: float | None = None, reltol: float = 1e-5, raw_path: str = "out.raw",
                  **kw: float) -> str:
    """Return the ngspice netlist (with ``.control``) of the boost converter.

    ``kw``: circuit parameters and initial conditions of :data:`BOOST_DEFAULTS`.  ``t_step``
    (print step, also a bound on the step), ``max_step`` (replaces :func:`boost_step`),
    ``t_edge`` (default ``min(1 ns, 1e-3 max step)``) as in the braking harness.
    """
    p = _params(kw)
    t_end = _check("t_end", t_end, positive=True)
    reltol = _check("reltol", reltol, positive=True)
    if max_step is not None:
        h_max = _check("max_step", max_step, positive=True)
    else:
        h_max = boost_step(p)
        if t_step is not None:
            h_max = min(h_max, _check("t_step", t_step, positive=True))
    h_print = _check("t_step", t_step, positive=True) if t_step is not None else h_max
    gate = pwm_gate(p["f_pwm"], p["duty"], default_edge(p["f_pwm"], h_max, t_edge))
    lines = [
        "* PWM boost converter: Vin - R_L - L - X; switch X->GND; diode X->OUT; C || R_load",
        "* " + " ".join(f"{k}={p[k]!r}" for k in (*_CIRCUIT, "V_c0", "i_L0")),
        f"VIN in 0 DC {_fmt(p['Vin'])}",
        f"RL in n1 {_fmt(p['R_L']) if p['R_L'] > 0 else '1e-12'}",
        f"L1 n1 x {_fmt(p['L'])} IC={_fmt(p['i_L0'])}",
        gate,
        "SW x sw g 0 swch",
        switch_model("swch", p["R_on"]),
        "VPS sw 0 DC 0",     # probe: switch current X -> GND
        "VPD x da DC 0",     # probe: diode current X -> OUT
        "AD da out dideal",
        sidiode_model("dideal", p["V_f"], p["R_d"]),
        f"C1 out 0 {_fmt(p['C'])} IC={_fmt(p['V_c0'])}",
        f"RLOAD out 0 {_fmt(p['R_load'])}",
        options_line(reltol),
        *control_block(h_print, t_end, h_max,
                       ["time", "i(l1)", "v(out)", "v(x)", "v(n1)", "i(vin)", "i(vps)", "i(vpd)"],
                       raw_path),
    ]
    return "\n".join(lines) + "\n"


def run_boost(*, t_end: float, window: tuple[float, float] | None = None,
              t_step: float | None = None, max_step: float | None = None,
              t_edge: float | None = None, reltol: float = 1e-5, ngspice: str = "ngspice",
              timeout: float = 600.0, keep_dir: str | None = None, **kw: float) -> dict[str, Any]:
    """Simulate the boost converter in ngspice; return waveforms and window statistics.

    ``kw``: circuit parameters / initial conditions (:data:`BOOST_DEFAULTS`); ``window=(t0, t1)``
    any ``0 <= t0 < t1 <= t_end`` (default: last whole periods covering the second half).

    Returns
    -------
    dict
        * waveforms (t = 0 included): ``t``, ``i_L``, ``v_out``, ``v_x``, ``i_diode``,
          ``i_switch``, ``i_in`` (delivered by Vin), ``i_c`` (into C, by KCL);
        * over the window: ``mean_i_L``, ``rms_i_L``, ``min_i_L``, ``max_i_L``, ``mean_v_out``,
          ``rms_v_out``, ``min_v_out``, ``max_v_out``;
        * energies (J) from ngspice's own voltages and currents: ``energy_in`` (Vin i_in),
          ``energy_rl`` ((Vin - v_n1) i_L), ``energy_switch`` (v_x i_switch), ``energy_diode``
          ((v_x - v_out) i_diode), ``energy_load`` (v_out^2/R_load), ``delta_energy_l``,
          ``delta_energy_c`` (L i^2/2, C v^2/2 at t1 minus t0), ``energy_residual`` (in minus
          all the others); the same divided by the window as ``mean_power_in``,
          ``mean_power_rl``, ``mean_power_switch``, ``mean_power_diode``, ``mean_power_load``,
          ``mean_power_l``, ``mean_power_c``, ``power_residual``; ``efficiency`` = load / in;
        * ``window``, ``wall_seconds``, ``ngspice_stats``, ``netlist``, ``params``, ``stdout``,
          ``stderr``.
    """
    p = _params(kw)
    if not ngspice_available(ngspice):
        raise NgspiceError(f"ngspice executable {ngspice!r} not found on PATH "
                           "(Debian/Ubuntu: apt-get install ngspice)")
    t0, t1 = check_window(window, p["f_pwm"], t_end)
    netlist = boost_netlist(t_end=t_end, t_step=t_step, max_step=max_step, t_edge=t_edge,
                            reltol=reltol, raw_path="out.raw", **kw)
    run = run_netlist(netlist, cir_name="boost.cir", ngspice=ngspice, timeout=timeout,
                      keep_dir=keep_dir)
    vec = run["vectors"]
    names = {"t": "time", "i_L": "i(l1)", "v_out": "v(out)", "v_x": "v(x)", "v_n1": "v(n1)",
             "i_vin": "i(vin)", "i_switch": "i(vps)", "i_diode": "i(vpd)"}
    try:
        out: dict[str, Any] = {k: vec[v] for k, v in names.items()}
    except KeyError as exc:
        raise NgspiceError(f"raw file lacks vector {exc}; has {sorted(vec)}") from exc
    out = clean_vectors(out, {"i_L": p["i_L0"], "v_out": p["V_c0"], "i_vin": -p["i_L0"]}, t1)
    out["i_in"] = -out.pop("i_vin")   # ngspice: i(V) flows + -> - inside the source
    out["i_c"] = out["i_diode"] - out["v_out"] / p["R_load"]
    t, i, v = out["t"], out["i_L"], out["v_out"]
    dt = t1 - t0

    def E(y: np.ndarray) -> float:
        return window_integral(t, y, t0, t1)

    (i0, i1), (v0, v1) = np.interp([t0, t1], t, i), np.interp([t0, t1], t, v)
    v_rl = p["Vin"] - out.pop("v_n1")      # ngspice's own voltage across R_L
    en = dict(
        energy_in=E(p["Vin"] * out["i_in"]), energy_rl=E(v_rl * i),
        energy_switch=E(out["v_x"] * out["i_switch"]),
        energy_diode=E((out["v_x"] - v) * out["i_diode"]),
        energy_load=E(v * v) / p["R_load"],
        delta_energy_l=0.5 * p["L"] * (i1 * i1 - i0 * i0),
        delta_energy_c=0.5 * p["C"] * (v1 * v1 - v0 * v0),
    )
    en["energy_residual"] = en["energy_in"] - sum(e for k, e in en.items() if k != "energy_in")
    for k in ("in", "rl", "switch", "diode", "load"):
        en[f"mean_power_{k}"] = en[f"energy_{k}"] / dt
    en.update(mean_power_l=en["delta_energy_l"] / dt, mean_power_c=en["delta_energy_c"] / dt,
              power_residual=en["energy_residual"] / dt)
    lo_i, hi_i = window_extrema(t, i, t0, t1)
    lo_v, hi_v = window_extrema(t, v, t0, t1)
    out.update(
        mean_i_L=window_mean(t, i, t0, t1), rms_i_L=window_rms(t, i, t0, t1), min_i_L=lo_i,
        max_i_L=hi_i, mean_v_out=window_mean(t, v, t0, t1), rms_v_out=window_rms(t, v, t0, t1),
        min_v_out=lo_v, max_v_out=hi_v, **en,
        efficiency=(en["energy_load"] / en["energy_in"]) if en["energy_in"] else float("nan"),
        window=(t0, t1), wall_seconds=run["wall_seconds"], ngspice_stats=run["ngspice_stats"],
        netlist=netlist, params=p, stdout=run["stdout"], stderr=run["stderr"],
    )
    return out

