"""Independent ngspice reference for the PWM-braking circuit of Tucker & Fite 2010 (Sec. IV, Fig. 6).

This module does *not* import ``bondgraph``: it builds a SPICE netlist, runs ``ngspice -b`` in a
temporary directory, and reads back ngspice's own waveforms, so that our simulator can be checked
against a completely separate solver.

Circuit ("dynamometer case")
----------------------------
The knee is driven at an imposed constant speed, so the motor is a back-EMF source ``E = keq*omega_k``
(passed as ``emf``, volts) in series with the coil resistance ``Rm`` and inductance ``Lm``::

                 RAIL ---------------+--------------+
                   |                 |              |
                  D3 (A->RAIL)      D4 (B->RAIL)   Cuc (V_uc0 at t=0)
                   |                 |              |
        +--------- A ---[Lm]--[Rm]--(+E-)--- B      |
        |          |                 |              |
     Q1 channel  Q1 body diode    Q2 channel  Q2 body diode
   (A->GND, R_on) (GND->A)      (B->GND, R_on) (GND->B)
        |          |                 |              |
       GND --------+-----------------+--------------+

* Motor between terminals A and B.  Orientation: a positive ``emf`` drives current *out of A*
  through the external circuit and back *into B*.  ``i_motor`` is the current through ``Lm`` in
  that orientation (positive = out of terminal A), i.e. the "generated" current.
* Q1 (drain A, source GND) and Q2 (drain B, source GND) are driven by ONE PWM command of frequency
  ``f_pwm`` and duty ``duty``, phase 0: ON during ``[k T, k T + duty T)``, OFF for the rest of each
  period ``T = 1/f_pwm``.  Each channel is an ngspice voltage-controlled switch (``S`` element,
  ``.model sw``: RON = ``R_on``, ROFF = ``R_OFF_SWITCH`` = 1e9 ohm, VT = 0.5 V, VH = 0) controlled by a
  0/1 V ``PULSE`` source with rise = fall = ``t_edge`` (default 1 ns, clipped to 1e-4 T).
  The switch changes state where the ramp crosses 0.5 V, i.e. ``t_edge/2`` after the ideal edge
  (0.5 ns: about 2e-5 of a 25.6 kHz period).  ``duty <= 0`` and ``duty >= 1`` use a DC gate.
* Each MOSFET has its body diode in parallel (anode = source = GND, cathode = drain).
* The other half-bridge is off; only its body diodes remain: D3 (anode A, cathode RAIL) and
  D4 (anode B, cathode RAIL).
* Ultracapacitor ``Cuc`` between RAIL and GND, initial voltage ``V_uc0`` (``IC=`` + ``uic``).

With the switches ON the leads are shorted (upper damping bound).  With them OFF, current flows
only while ``E > v_uc + 2 V_f`` (+ the ohmic drops), along A -> D3 -> Cuc -> Q2 body diode -> B;
otherwise the leads are effectively open (lower bound).

Diode model
-----------
Our simulator's diode is ideal: open when off, ``V_f`` in series with ``R_d`` when on.  This
ngspice build (Debian ngspice-39) ships the XSPICE ``sidiode`` code model in ``analog.cm``, which
is piecewise linear, so it is used::

    .model dideal sidiode(ron=R_d roff=R_OFF_DIODE vfwd=V_f vrev=1e6 rrev=R_OFF_DIODE)

with ``epsilon = 0`` (the default: a sharp kink).  Measured (DC sweeps) on this build:
``i = v/roff`` for ``v < V_f`` and ``i = V_f/roff + (v - V_f)/R_d`` above, exactly.  The optional
``epsilon`` smoothing is deliberately NOT used: in ngspice-39 it is not C0-continuous (inside
``[V_f, V_f+eps]`` it returns ``x^2/(2 R_d eps)``, which reaches only half of the ideal
``eps/R_d`` at the upper end and then jumps), so it would bias the current by up to
``eps/(2 R_d)`` amps.  Residual mismatch with the ideal diode:

* off-state leakage ``v/roff`` with ``roff = 1e9`` ohm: ~1e-8 A at 12 V reverse bias, i.e.
  ~1e-9 relative to ampere-level currents, and a capacitor self-discharge time constant of
  ~5e9 s (C_uc = 10 F through ~5e8 ohm of off-state paths).  Negligible.
* in the on state an extra ``V_f/roff`` ~ 7e-10 A.  Negligible.
* reverse breakdown is pushed to 1e6 V (never reached).
The switches' ROFF = 1e9 ohm adds the same order of leakage.

Sign conventions of the returned arrays
---------------------------------------
``i_motor``  current through Lm, positive out of terminal A (generated current).
``v_uc``     V(RAIL) - V(GND).
``v_a``, ``v_b`` terminal voltages w.r.t. GND.
With ``probes=True`` (default) zero-volt sense sources give element currents, each positive in the
element's conducting direction: ``i_q1``/``i_q2`` channel drain->source, ``i_d1``/``i_d2`` body
diodes GND->A / GND->B, ``i_d3``/``i_d4`` A->RAIL / B->RAIL.  ``i_cuc`` (RAIL->GND through Cuc)
is ``i_d3 + i_d4`` by KCL: a probe in series with a farad-size capacitor reads round-off (ngspice
takes femtosecond steps at switch events, where the trapezoidal companion current
``2C/h*(v_n - v_n-1)`` is quantized at ``eps*v*2C/h``, amperes); ``v_uc`` itself is accurate.
The sense sources add 6 branch unknowns but no physics; ``probes=False`` gives the minimal
netlist (e.g. for timing).

Defaults (override any of them)
-------------------------------
``Rm = 1.6`` ohm, ``Lm = 3.29e-4`` H (Table I); ``R_on = 0.05`` ohm; ``V_f = 0.7`` V;
``R_d = 0.01`` ohm; ``C_uc = 10`` F (a 5 A charging current moves it by only 25 mV in 50 ms, so
the operating point is nearly constant over a run); ``t_step = None`` -> ``T/200``.
``emf``, ``f_pwm``, ``duty``, ``V_uc0`` and ``t_end`` have no default.

Accuracy settings
-----------------
``.options reltol=1e-5 abstol=1e-9 vntol=1e-7 chgtol=1e-16 method=trap`` (``reltol`` is
configurable, ``<= 1e-4`` recommended), ``.tran`` with maximum internal step
``min(t_step, T/200, (Lm/Rm)/100)``: at 25.6 kHz that is ~0.2 us, ~1/1000 of the electrical time
constant Lm/Rm ~ 0.2 ms.  Every PWM edge is a breakpoint of the PULSE source, so switch
transitions are hit exactly.  Diode turn-on/off instants are NOT breakpoints: each one falls
inside one internal step, a local error bounded by the max step.  XSPICE devices also make
ngspice reduce ``trtol`` to 1 (tighter truncation-error control).  ``max_step`` overrides the
step rule.  Cost: at each gate edge ngspice restarts from femtosecond steps and doubles back up
(~20 extra points per edge), so a 25.6 kHz run has ~1.2x the points of the max-step grid; 0.1 s
of it takes ~2.3 s of ngspice wall time on this machine (see bench/bench_ngspice.py).

What a comparison can expect
----------------------------
Measured with the default settings (tests/test_ngspice_reference.py):

* Waveforms.  The internal step is pinned at the max step almost everywhere (reltol has no visible
  effect), so the error is that of the trapezoidal rule at that step: about
  ``(h/tau)^2/30`` relative for an RL transient, i.e. ~3e-6 with ``h = tau/100`` (checked against
  the exact RL step and series-RLC responses to <1e-5 of the peak current).  Pointwise comparison
  with another simulator near a PWM edge must allow a time shift of ``t_edge/2`` plus either
  solver's step; compare window means rather than samples.
* Window means over an integer number of PWM periods in periodic steady state (frozen v_uc):
  mean current and mean emf power match the piecewise-exponential closed form to ~1e-6..6e-6
  relative, mean capacitor power and efficiency to ~5e-6..1.5e-5, in continuous and in
  discontinuous conduction, from 1 kHz to 25.6 kHz.  Halving the max step at 25.6 kHz moves the
  means by ~1e-9 (current) and ~1e-7 (capacitor power); ``max_step = T/20`` still stays within
  ~5e-6.  A tolerance of ~1e-4 relative between two accurate solvers is therefore safe; the
  differences to expect come from (a) diode turn-on/turn-off instants inside a step
  (discontinuous conduction), (b) the slow drift of v_uc during a run (compare the same window,
  or use a large C_uc: with 10 F and ~5 A, v_uc rises ~2.5 mV per 5 ms, which moves the charging
  current by ~1e-3 relative between early and late windows), (c) the ``t_edge/2`` edge shift
  (cancels in whole-period means), (d) the ~1e-8 A roff leakage.
* Energy balance on ngspice's own waveforms (emf energy = Rm i^2 + R_on i^2 + V_f i + R_d i^2 +
  change of Lm and Cuc energy) closes to ~1e-6 relative in continuous conduction and ~3e-5 in
  discontinuous conduction (the diode kinks between samples).
* ``mean_power_cap`` is a difference of two large capacitor energies divided by the window; v_uc
  comes from the float64 binary raw file, so round-off is ~1e-13 relative of ``C v^2``, negligible.

Output is read from an ngspice *binary raw* file written with ``write`` (float64, all accepted
time points, no interpolation); an ASCII raw file is parsed too.  ``wall_seconds`` is measured
around the subprocess (includes ngspice start-up, ~tens of ms); ``ngspice_stats`` holds
``rusage`` numbers (analysis time, time points, iterations) parsed from ngspice's stdout.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import tempfile
import time
from typing import Any

import numpy as np

__all__ = [
    "DEFAULTS",
    "NgspiceError",
    "braking_netlist",
    "read_raw",
    "run_braking",
    "ngspice_available",
    "window_integral",
]

#: Default circuit parameters (callers override any of them).
DEFAULTS: dict[str, float] = {
    "Rm": 1.6,        # ohm, Table I
    "Lm": 3.29e-4,    # H, Table I
    "R_on": 0.05,     # ohm, MOSFET channel on-resistance
    "V_f": 0.7,       # V, diode forward drop
    "R_d": 0.01,      # ohm, diode on-resistance
    "C_uc": 10.0,     # F, ultracapacitor
}

R_OFF_SWITCH = 1e9   # ohm, channel off-resistance
R_OFF_DIODE = 1e9    # ohm, diode off-resistance (sidiode roff and rrev)
V_REV_DIODE = 1e6    # V, sidiode reverse breakdown pushed out of reach

_PROBE_NAMES = ("i_q1", "i_q2", "i_d1", "i_d2", "i_d3", "i_d4")


class NgspiceError(RuntimeError):
    """ngspice is missing, failed, or produced no usable output."""


def ngspice_available(ngspice: str = "ngspice") -> bool:
    """True if the ngspice executable can be found."""
    return shutil.which(ngspice) is not None


def _fmt(x: float) -> str:
    return repr(float(x))


def _check(name: str, value: float, *, positive: bool = False, nonneg: bool = False) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and v <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if nonneg and v < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v


def _max_step(f_pwm: float, Rm: float, Lm: float, t_step: float | None) -> float:
    T = 1.0 / f_pwm
    h = T / 200.0
    if Rm > 0:
        h = min(h, (Lm / Rm) / 100.0)
    if t_step is not None:
        h = min(h, t_step)
    return h


def braking_netlist(
    *,
    emf: float,
    f_pwm: float,
    duty: float,
    V_uc0: float,
    t_end: float,
    Rm: float = DEFAULTS["Rm"],
    Lm: float = DEFAULTS["Lm"],
    R_on: float = DEFAULTS["R_on"],
    V_f: float = DEFAULTS["V_f"],
    R_d: float = DEFAULTS["R_d"],
    C_uc: float = DEFAULTS["C_uc"],
    R_leak: float | None = None,
    t_step: float | None = None,
    max_step: float | None = None,
    t_edge: float = 1e-9,
    reltol: float = 1e-5,
    probes: bool = True,
    raw_path: str = "out.raw",
) -> str:
    """Return the ngspice netlist (with a ``.control`` block) of the PWM braking circuit.

    All parameters are SI.  ``t_step`` is the ``.tran`` print step and an upper bound on the
    internal step (default ``T/200``); the internal max step is
    ``min(t_step, T/200, (Lm/Rm)/100)`` unless ``max_step`` is given (it then replaces the
    rule: use it to trade accuracy for speed, e.g. in timing comparisons).  ``raw_path`` is where the ``write`` command puts the
    binary raw file (relative paths are relative to ngspice's working directory).
    See the module docstring for topology, signs and tolerances. ``R_leak``, if given, adds a
    resistor from each motor terminal to ground (off-state leakage of the bridge).
    """
    emf = _check("emf", emf)
    f_pwm = _check("f_pwm", f_pwm, positive=True)
    duty = _check("duty", duty)
    if not 0.0 <= duty <= 1.0:
        raise ValueError(f"duty must be in [0, 1], got {duty!r}")
    V_uc0 = _check("V_uc0", V_uc0)
    t_end = _check("t_end", t_end, positive=True)
    Rm = _check("Rm", Rm, nonneg=True)
    Lm = _check("Lm", Lm, positive=True)
    R_on = _check("R_on", R_on, positive=True)
    V_f = _check("V_f", V_f, nonneg=True)
    R_d = _check("R_d", R_d, positive=True)
    C_uc = _check("C_uc", C_uc, positive=True)
    reltol = _check("reltol", reltol, positive=True)
    if t_step is not None:
        t_step = _check("t_step", t_step, positive=True)
    T = 1.0 / f_pwm
    t_edge = min(_check("t_edge", t_edge, positive=True), 1e-4 * T)
    if max_step is not None:
        h_max = _check("max_step", max_step, positive=True)
    else:
        h_max = _max_step(f_pwm, Rm, Lm, t_step)
    h_print = t_step if t_step is not None else h_max
    if not raw_path or any(c.isspace() or c in "\"'" for c in raw_path):
        raise ValueError(f"raw_path must be non-empty, without spaces or quotes: {raw_path!r}")

    # gate command: 0 V = off, 1 V = on; the switch threshold is 0.5 V
    if duty <= 0.0:
        gate = "VG g 0 DC 0"
    elif duty >= 1.0:
        gate = "VG g 0 DC 1"
    else:
        pw = duty * T - t_edge   # on from t_edge/2 to duty*T + t_edge/2 (50 % crossings)
        if pw <= 0:
            raise ValueError(f"duty*T = {duty * T:g} s is shorter than the gate edge {t_edge:g} s")
        if (1.0 - duty) * T <= t_edge:
            raise ValueError(f"(1-duty)*T = {(1 - duty) * T:g} s is shorter than the gate edge")
        gate = (
            f"VG g 0 PULSE(0 1 0 {_fmt(t_edge)} {_fmt(t_edge)} {_fmt(pw)} {_fmt(T)})"
        )

    # node names for the device ends; with probes, 0 V sense sources sit between them
    if probes:
        n_q1, n_q2 = "sq1", "sq2"
        n_d1, n_d2, n_d3, n_d4 = "sd1", "sd2", "sd3", "sd4"
        sense = [
            "* zero-volt current probes (positive = element's conducting direction)",
            "VPQ1 sq1 0 DC 0",      # Q1 channel A -> GND
            "VPQ2 sq2 0 DC 0",      # Q2 channel B -> GND
            "VPD1 0 sd1 DC 0",      # Q1 body diode GND -> A
            "VPD2 0 sd2 DC 0",      # Q2 body diode GND -> B
            "VPD3 a sd3 DC 0",      # D3 A -> RAIL
            "VPD4 b sd4 DC 0",      # D4 B -> RAIL
        ]
    else:
        n_q1 = n_q2 = n_d1 = n_d2 = "0"
        n_d3, n_d4 = "a", "b"
        sense = []

    vecs = ["time", "i(lm)", "v(rail)", "v(a)", "v(b)"]
    if probes:
        vecs += ["i(vpq1)", "i(vpq2)", "i(vpd1)", "i(vpd2)", "i(vpd3)", "i(vpd4)"]

    lines = [
        "* PWM braking of a DC motor into an ultracapacitor (Tucker & Fite 2010, Fig. 6)",
        f"* emf={emf!r} Rm={Rm!r} Lm={Lm!r} f_pwm={f_pwm!r} duty={duty!r} R_on={R_on!r}",
        f"* V_f={V_f!r} R_d={R_d!r} C_uc={C_uc!r} V_uc0={V_uc0!r} t_end={t_end!r}",
        "* motor: B -(+E)- m1 -Rm- m2 -Lm- A ; positive emf drives current out of A",
        f"VEMF m1 b DC {_fmt(emf)}",
        f"RM m1 m2 {_fmt(Rm) if Rm > 0 else '1e-12'}",
        f"LM m2 a {_fmt(Lm)} IC=0",
        "* low-side MOSFET channels (one PWM command)",
        gate,
        f"SQ1 a {n_q1} g 0 swch",
        f"SQ2 b {n_q2} g 0 swch",
        f".model swch sw(vt=0.5 vh=0 ron={_fmt(R_on)} roff={_fmt(R_OFF_SWITCH)})",
        "* body diodes (anode GND, cathode drain) and the other half-bridge's diodes",
        f"AD1 {n_d1} a dideal",
        f"AD2 {n_d2} b dideal",
        f"AD3 {n_d3} rail dideal",
        f"AD4 {n_d4} rail dideal",
        (
            f".model dideal sidiode(ron={_fmt(R_d)} roff={_fmt(R_OFF_DIODE)} vfwd={_fmt(V_f)}"
            f" vrev={_fmt(V_REV_DIODE)} rrev={_fmt(R_OFF_DIODE)})"
        ),
        "* ultracapacitor",
        f"CUC rail 0 {_fmt(C_uc)} IC={_fmt(V_uc0)}",
        *([] if R_leak is None else ["* terminal leakage to ground",
                                     f"RLKA a 0 {_fmt(R_leak)}", f"RLKB b 0 {_fmt(R_leak)}"]),
        *sense,
        (
            f".options reltol={_fmt(reltol)} abstol=1e-9 vntol=1e-7 chgtol=1e-16"
            " method=trap itl4=100"
        ),
        ".control",
        "set filetype=binary",
        f"tran {_fmt(h_print)} {_fmt(t_end)} 0 {_fmt(h_max)} uic",
        f"write {raw_path} {' '.join(vecs)}",
        "rusage all",
        "quit",
        ".endc",
        ".end",
    ]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- raw file reader

def read_raw(path: str) -> dict[str, np.ndarray]:
    """Read the first plot of an ngspice raw file (binary or ASCII, real data).

    Returns ``{vector name (lower case): float64 array}``.
    """
    with open(path, "rb") as fh:
        data = fh.read()
    names: list[str] = []
    n_vars = n_points = None
    complex_data = False
    pos = 0
    while True:
        end = data.find(b"\n", pos)
        if end < 0:
            raise NgspiceError(f"raw file {path!r}: no Binary:/Values: section")
        line = data[pos:end].decode("latin-1").rstrip("\r")
        pos = end + 1
        key, _, val = line.partition(":")
        k = key.strip().lower()
        if k == "flags":
            complex_data = "complex" in val.lower()
        elif k == "no. variables":
            n_vars = int(val)
        elif k == "no. points":
            n_points = int(val)
        elif k == "variables":
            if n_vars is None:
                raise NgspiceError(f"raw file {path!r}: Variables before No. Variables")
            if val.strip():  # first variable on the same line (some writers)
                names.append(val.split()[1].lower())
            while len(names) < n_vars:
                end = data.find(b"\n", pos)
                parts = data[pos:end].decode("latin-1").split()
                pos = end + 1
                if parts:
                    names.append(parts[1].lower())
        elif k in ("binary", "values"):
            break
    if n_vars is None or n_points is None:
        raise NgspiceError(f"raw file {path!r}: missing header fields")
    if complex_data:
        raise NgspiceError(f"raw file {path!r}: complex data not supported")
    if k == "binary":
        need = n_vars * n_points * 8
        buf = data[pos:pos + need]
        if len(buf) < need:  # truncated: keep whole points only
            n_points = len(buf) // (8 * n_vars)
            buf = buf[: n_points * 8 * n_vars]
        arr = np.frombuffer(buf, dtype="<f8").reshape(n_points, n_vars)
    else:
        tokens = data[pos:].decode("latin-1").split()
        vals: list[float] = []
        i = 0
        # each point: index, value0, value1, ...
        while i < len(tokens) and len(vals) < n_points * n_vars:
            i += 1  # point index
            for _ in range(n_vars):
                vals.append(float(tokens[i].split(",")[0]))
                i += 1
        n_points = len(vals) // n_vars
        arr = np.asarray(vals[: n_points * n_vars], dtype=float).reshape(n_points, n_vars)
    return {name: arr[:, j].copy() for j, name in enumerate(names)}


_RUSAGE_KEYS = {
    "Total analysis time (seconds)": "analysis_seconds",
    "Transient analysis time": "tran_seconds",
    "Transient timepoints": "tran_points",
    "Accepted timepoints": "accepted_points",
    "Rejected timepoints": "rejected_points",
    "Transient iterations": "tran_iterations",
    "Circuit Equations": "equations",
}


def _parse_rusage(stdout: str) -> dict[str, float]:
    stats: dict[str, float] = {}
    for line in stdout.splitlines():
        key, sep, val = line.partition("=")
        if not sep:
            continue
        name = _RUSAGE_KEYS.get(key.strip())
        if name is None:
            continue
        try:
            stats[name] = float(val.split()[0])
        except (ValueError, IndexError):
            pass
    return stats


# ----------------------------------------------------------------------------- post-processing

def window_integral(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float:
    """Trapezoidal integral of samples ``y(t)`` over ``[t0, t1]`` (endpoints interpolated)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if not t[0] <= t0 < t1 <= t[-1] * (1 + 1e-12):
        raise ValueError(f"window ({t0}, {t1}) outside the simulated span [{t[0]}, {t[-1]}]")
    t1 = min(t1, t[-1])
    inner = (t > t0) & (t < t1)
    tt = np.concatenate(([t0], t[inner], [t1]))
    yy = np.concatenate(([np.interp(t0, t, y)], y[inner], [np.interp(t1, t, y)]))
    return _trapz(yy, tt)


def _trapz(y: np.ndarray, x: np.ndarray) -> float:
    f = getattr(np, "trapezoid", None) or np.trapz
    return float(f(y, x))


def _default_window(f_pwm: float, t_end: float) -> tuple[float, float]:
    """Last whole number of PWM periods covering (about) the second half of the run."""
    T = 1.0 / f_pwm
    n = math.floor(0.5 * t_end / T + 1e-9)
    if n < 1:
        return (0.5 * t_end, t_end)
    return (t_end - n * T, t_end)


def run_braking(
    *,
    emf: float,
    f_pwm: float,
    duty: float,
    V_uc0: float,
    t_end: float,
    Rm: float = DEFAULTS["Rm"],
    Lm: float = DEFAULTS["Lm"],
    R_on: float = DEFAULTS["R_on"],
    V_f: float = DEFAULTS["V_f"],
    R_d: float = DEFAULTS["R_d"],
    C_uc: float = DEFAULTS["C_uc"],
    R_leak: float | None = None,
    t_step: float | None = None,
    max_step: float | None = None,
    window: tuple[float, float] | None = None,
    t_edge: float = 1e-9,
    reltol: float = 1e-5,
    probes: bool = True,
    ngspice: str = "ngspice",
    timeout: float = 600.0,
    keep_dir: str | None = None,
) -> dict[str, Any]:
    """Simulate the braking circuit in ngspice and return waveforms and window means.

    Parameters are those of :func:`braking_netlist`, plus ``window=(t0, t1)`` for the means
    (default: the last whole number of PWM periods covering the second half of the run),
    ``ngspice`` (executable), ``timeout`` (s) and ``keep_dir`` (if given, the netlist, raw file and
    logs are written there and kept; otherwise a temporary directory is used and removed).

    Returns a dict with

    * ``t``, ``i_motor`` (A, through Lm, positive out of terminal A), ``v_uc``, ``v_a``, ``v_b``
      (V), and with ``probes`` the element currents ``i_q1, i_q2, i_d1, i_d2, i_d3, i_d4, i_cuc``;
    * ``window`` (t0, t1) and over it: ``mean_current`` (A), ``mean_power_emf`` = mean of
      ``emf*i_motor`` (W), ``mean_power_cap`` = ``(E_C(t1)-E_C(t0))/(t1-t0)`` with
      ``E_C = C_uc v_uc^2/2`` (W), ``energy_emf`` and ``energy_cap`` (J), ``efficiency`` =
      energy_cap / energy_emf (nan if no energy was delivered);
    * ``wall_seconds`` (ngspice subprocess wall time), ``ngspice_stats`` (rusage numbers),
      ``netlist`` (str), ``params`` (dict), ``stdout``/``stderr`` of ngspice.

    Raises :class:`NgspiceError` if ngspice is missing, fails, or writes no data.
    """
    params = dict(
        emf=emf, f_pwm=f_pwm, duty=duty, V_uc0=V_uc0, t_end=t_end, Rm=Rm, Lm=Lm, R_on=R_on,
        V_f=V_f, R_d=R_d, C_uc=C_uc, R_leak=R_leak, t_step=t_step, max_step=max_step, t_edge=t_edge,
        reltol=reltol,
    )
    exe = shutil.which(ngspice)
    if exe is None:
        raise NgspiceError(
            f"ngspice executable {ngspice!r} not found on PATH "
            "(Debian/Ubuntu: apt-get install ngspice)"
        )
    if window is None:
        window = _default_window(float(f_pwm), float(t_end))
    t0, t1 = (float(window[0]), float(window[1]))
    if not 0.0 <= t0 < t1 <= float(t_end):
        raise ValueError(f"window must satisfy 0 <= t0 < t1 <= t_end, got {window!r}")

    netlist = braking_netlist(probes=probes, raw_path="out.raw", **params)

    tmp = None
    if keep_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="ngspice_braking_")
        workdir = tmp.name
    else:
        workdir = keep_dir
        os.makedirs(workdir, exist_ok=True)
    try:
        cir = os.path.join(workdir, "braking.cir")
        raw = os.path.join(workdir, "out.raw")
        if os.path.exists(raw):
            os.remove(raw)
        with open(cir, "w") as fh:
            fh.write(netlist)
        start = time.perf_counter()
        try:
            proc = subprocess.run(
                [exe, "-b", "braking.cir"], cwd=workdir, capture_output=True, text=True,
                timeout=timeout, stdin=subprocess.DEVNULL,
            )
        except subprocess.TimeoutExpired as exc:
            raise NgspiceError(f"ngspice timed out after {timeout} s") from exc
        wall = time.perf_counter() - start
        if keep_dir is not None:
            with open(os.path.join(workdir, "ngspice.stdout"), "w") as fh:
                fh.write(proc.stdout)
            with open(os.path.join(workdir, "ngspice.stderr"), "w") as fh:
                fh.write(proc.stderr)
        bad = re.search(
            r"(?im)^.*(error|aborted|timestep too small|singular matrix|"
            r"could not find|unknown model|no such).*$",
            proc.stderr + "\n" + proc.stdout,
        )
        if proc.returncode != 0 or not os.path.exists(raw) or bad:
            raise NgspiceError(
                f"ngspice failed (exit code {proc.returncode}"
                + (f", matched {bad.group(0).strip()!r}" if bad else "")
                + (", no raw file" if not os.path.exists(raw) else "")
                + f")\n--- stderr ---\n{proc.stderr[-4000:]}\n--- stdout (tail) ---\n"
                + proc.stdout[-2000:]
            )
        vec = read_raw(raw)
    finally:
        if tmp is not None:
            tmp.cleanup()

    try:
        t = vec["time"]
        out: dict[str, Any] = {
            "t": t,
            "i_motor": vec["i(lm)"],
            "v_uc": vec["v(rail)"],
            "v_a": vec["v(a)"],
            "v_b": vec["v(b)"],
        }
        if probes:
            for name, key in zip(_PROBE_NAMES, ("i(vpq1)", "i(vpq2)", "i(vpd1)", "i(vpd2)",
                                                 "i(vpd3)", "i(vpd4)")):
                # ngspice: i(V) flows from + node through the source to - node
                out[name] = vec[key]
            # KCL at RAIL (only D3, D4 and Cuc meet there).  Not a probe in series with Cuc: for
            # a farad-size capacitor ngspice's branch current is round-off dominated at the
            # femtosecond steps it takes at switch events (quantum ~ eps*v*2C/h: amperes).
            out["i_cuc"] = out["i_d3"] + out["i_d4"]
    except KeyError as exc:
        raise NgspiceError(f"raw file lacks vector {exc}; has {sorted(vec)}") from exc
    if len(t) < 2 or t[-1] < t1 * (1 - 1e-9):
        raise NgspiceError(f"ngspice stopped early at t = {t[-1] if len(t) else 'n/a'} s")

    # sanitize: strictly increasing time (ngspice may repeat a point at a breakpoint)
    keep = np.concatenate(([True], np.diff(t) > 0))
    if not keep.all():
        for k in list(out):
            out[k] = out[k][keep]
        t = out["t"]

    i = out["i_motor"]
    dt = t1 - t0
    q = window_integral(t, i, t0, t1)
    e_emf = float(emf) * q
    v0 = float(np.interp(t0, t, out["v_uc"]))
    v1 = float(np.interp(t1, t, out["v_uc"]))
    e_cap = 0.5 * float(C_uc) * (v1 * v1 - v0 * v0)
    out.update(
        window=(t0, t1),
        mean_current=q / dt,
        mean_power_emf=e_emf / dt,
        mean_power_cap=e_cap / dt,
        energy_emf=e_emf,
        energy_cap=e_cap,
        efficiency=(e_cap / e_emf) if e_emf != 0 else float("nan"),
        wall_seconds=wall,
        ngspice_stats=_parse_rusage(proc.stdout),
        netlist=netlist,
        params=params,
        stdout=proc.stdout,
        stderr=proc.stderr,
    )
    return out
