"""Independent ngspice reference for the PWM-braking circuit of Tucker & Fite 2010 (Sec. IV, Fig. 6).

This module does *not* import ``bondgraph``: it builds a SPICE netlist, runs ``ngspice -b`` in a
temporary directory and reads back ngspice's own waveforms, so that our simulator can be checked
against a completely separate solver.  The generic pieces (PWM gate, switch and diode models,
runner, raw reader, window statistics) are reused by ``tests/reference/boost.py``.

Circuit ("dynamometer case")
----------------------------
The knee is driven at an imposed constant speed, so the motor is a back-EMF source ``E = keq*omega_k``
(``emf``, volts) in series with the coil resistance ``Rm`` and inductance ``Lm``::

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

* A positive ``emf`` drives current *out of A* through the external circuit and back into B;
  ``i_motor`` (through ``Lm``) is positive in that direction (the generated current).
* Q1 (A->GND) and Q2 (B->GND) follow ONE PWM command, phase 0: ON during ``[kT, kT + duty T)``.
  Each channel is a voltage-controlled switch (``.model sw``: RON = ``R_on``, ROFF = 1e9 ohm,
  VT = 0.5 V, VH = 0.1 V: on above 0.6 V, off below 0.4 V) driven by a 0/1 V ``PULSE`` with
  rise = fall = ``t_edge``: the state flips ``EDGE_DELAY * t_edge`` = 0.6 ``t_edge`` after each
  ideal edge, so the on-time is exactly ``duty T``.  ``duty`` 0 or 1: DC gate.  (With VH = 0,
  ngspice-39 sometimes stops with "Timestep too small ... trouble with swch-instance" at an
  edge where a diode commutates: 12 of 40 boost start-ups (t_edge 0.1-2 ns, V_c0 0-22 V);
  VH = 0.1 V fixed all of them and moves braking results by <= 2e-6.)
* Each MOSFET has its body diode (GND -> drain); of the idle half-bridge only D3 (A->RAIL) and
  D4 (B->RAIL) remain.  Ultracapacitor ``Cuc`` from RAIL to GND, ``IC=V_uc0`` + ``uic``.

Diode model, signs, defaults
----------------------------
The simulator's diode is ideal (open, or ``V_f`` in series with ``R_d``); ngspice-39's XSPICE
``sidiode(ron=R_d roff=1e9 vfwd=V_f vrev=1e6 rrev=1e9)`` with ``epsilon = 0`` is exactly that
piecewise-linear law (measured), plus 1e9-ohm leakage (~1e-8 A at 12 V).  ``epsilon > 0`` is NOT
C0-continuous in ngspice-39 (inside ``[V_f, V_f+eps]`` it gives ``x^2/(2 R_d eps)``, then jumps).
``i_motor`` as above, ``v_uc`` = V(RAIL), ``v_a``, ``v_b`` terminal voltages; with ``probes``
(default) zero-volt sources give currents in each element's conducting direction: ``i_q1``/
``i_q2`` channels drain->source, ``i_d1``/``i_d2`` body diodes GND->A / GND->B, ``i_d3``/``i_d4``
A->RAIL / B->RAIL; ``i_cuc = i_d3 + i_d4`` (KCL: a probe in series with a farad-size capacitor
reads round-off at the femtosecond steps ngspice takes at switch events).  ``probes=False`` gives
the minimal netlist (timing).  Defaults: ``Rm = 1.6`` ohm, ``Lm = 3.29e-4`` H (Table I),
``R_on = 0.05`` ohm, ``V_f = 0.7`` V, ``R_d = 0.01`` ohm, ``C_uc = 10`` F.

Numerics
--------
``.options reltol=1e-5 abstol=1e-9 vntol=1e-7 chgtol=1e-16 method=trap``.  Max step
``h = min(T/200, min(duty, 1-duty) T/80, tau/k, t_step)``, ``tau = Lm/Rm`` (0.2 ms), ``k = 200``
if ``T < 25 tau`` (f > 194 Hz) else 100.  ngspice's step is pinned at ``h`` almost everywhere:
its waveform error is the trapezoidal rule's, ~``(h/tau)^2/30`` (<1e-5 of the peak vs the exact
RL step and RLC responses).  Window statistics are trapezoidal on ngspice's points (squares as
the trapezoid of ``y^2``, products as the trapezoid of ``v*i``, ends interpolated).  That is
accurate for means at ``T/200, tau/100`` (the earlier rule), but the trapezoid of ``y^2`` errs by
``~(h^2/12) sum |jumps of (y^2)'|``: the RMS was off by up to 2.4e-5 (DCM, 1.6-3.2 kHz, duty 0.3)
and 1.3e-4 (duty 0.1: ~20 steps per on-interval).  The ``duty T/80`` and ``tau/200`` terms are
there for the RMS (1-2x the points where they bind; 25.6 kHz at duty 0.5 keeps T/200).
``t_edge`` defaults to ``min(1 ns, 1e-3 h)``, at most ``1e-4 T``: the step across a switch flip
acts as if the flip were at its midpoint, and those steps differ between rising and falling
edges by ~0.1 ``t_edge`` (1 ns edges: on-time 0.08 ns short, mean current -1.1e-5 at 25.6 kHz,
duty 0.3; now ~1e-6).  ``t_edge = 1e-11`` with ``h = 2 us`` displaced edges (2e-4 errors).
``max_step`` / ``t_edge`` override the rules.  Diode kinks are not breakpoints (each falls inside
a step).  Cost: ~1.2x the max-step grid (femtosecond restarts at edges); 0.1 s at 25.6 kHz takes
~2.3 s (bench/bench_ngspice.py).

Measured accuracy (vs closed forms with v_uc frozen: tests/test_ngspice_reference.py)
--------------------------------------------------------------------------------------
Max relative error over duty 0.1-0.9, CCM and DCM, windows ending inside intervals or 1 ns
from an edge (``min``/``max`` relative to the peak)::

    f (Hz)     100    200    400    800   1600   3200   6400  12800  25600
    mean      1.3e-6 9e-7   8e-7   5e-7   4e-7   6e-7   6e-7   7e-7   1.8e-6
    rms       5.0e-6 2.2e-6 4.4e-6 9.4e-6 1.2e-5 9.4e-6 6.0e-6 4.9e-6 6.2e-6
    min/max   4e-7   5e-7   9e-7   1.0e-6 1.0e-6 7e-7   5e-7   5e-7   8e-7

``mean_power_rm`` twice the rms error (2.5e-5 at most); diode powers <= 7e-6; switch powers the
same plus the 1e9-ohm off-state dissipation in ``v*i`` (~1.6e-7 W per switch at 12.7 V).  Duty 1
RL step (any window): mean, RMS <= 3e-6.  ``power_residual`` (emf power minus every element's
``v*i`` and the Lm, Cuc energy rates) ~1e-6 of the emf power (CCM), ~3e-5 (DCM).
``mean_power_cap`` (energy difference) loses accuracy for a huge ``C_uc``: v_uc carries ~eps v of
round-off per step, i.e. ~``C eps v`` of charge at each femtosecond step: with 1e4 F it was off by
up to 4e-3 (25.6 kHz, DCM); ``mean_power_cap_vi`` stays within 3e-6.  With 10 F both agree to 1e-5.

ngspice behaviour to know: with ``uic`` ngspice-39 does not write t = 0 (the raw file starts at
the first step, ~1e-11 s); the t = 0 row is rebuilt from the initial conditions (states) and a
linear extrapolation of the first two samples.  A breakpoint may be written twice: duplicates are
dropped.  ``wall_seconds`` includes ngspice's start-up (~tens of ms).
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
    "DEFAULTS", "NgspiceError", "braking_netlist", "read_raw", "run_braking", "ngspice_available",
    "window_integral", "window_mean", "window_rms", "window_extrema", "check_window",
    "default_window", "pwm_step", "default_edge", "pwm_gate", "switch_model", "sidiode_model",
    "options_line", "control_block", "run_netlist", "clean_vectors", "R_OFF_SWITCH", "R_OFF_DIODE",
    "EDGE_DELAY",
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
EDGE_DELAY = 0.6     # switch flips 0.6 t_edge after an ideal edge (vt 0.5 V +- vh 0.1 V)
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


# ----------------------------------------------------------------------------- netlist pieces

def pwm_step(f_pwm: float, duty: float, *taus: float) -> float:
    """Default max step: ``min(T/200, min(duty, 1-duty) T/80)`` and, for each time constant,
    ``tau/200`` if ``T < 25 tau`` (transients fill the period) else ``tau/100``."""
    T = 1.0 / f_pwm
    h = T / 200.0
    for tau in taus:
        if tau > 0 and math.isfinite(tau):
            h = min(h, tau / (200.0 if T < 25.0 * tau else 100.0))
    if 0.0 < duty < 1.0:
        h = min(h, min(duty, 1.0 - duty) * T / 80.0)
    return h


def default_edge(f_pwm: float, h_max: float, t_edge: float | None) -> float:
    """Gate edge: ``t_edge`` or ``min(1 ns, 1e-3 h_max)``, clipped to ``1e-4 T``."""
    te = min(1e-9, 1e-3 * h_max) if t_edge is None else _check("t_edge", t_edge, positive=True)
    return min(te, 1e-4 / f_pwm)


def pwm_gate(f_pwm: float, duty: float, t_edge: float, node: str = "g", name: str = "VG") -> str:
    """0/1 V gate source: ON (above the switches' 0.5 V threshold) during ``[kT, kT + duty T)``.

    The PULSE rises from ``kT`` to ``kT + t_edge`` and falls from ``kT + duty T`` to
    ``kT + duty T + t_edge``: the switch (:func:`switch_model`) flips ``EDGE_DELAY * t_edge``
    after both ideal edges, so the on-time is exactly ``duty T``.  ``duty`` 0 / 1 give a DC gate.
    """
    T = 1.0 / f_pwm
    if not 0.0 <= duty <= 1.0:
        raise ValueError(f"duty must be in [0, 1], got {duty!r}")
    if duty <= 0.0:
        return f"{name} {node} 0 DC 0"
    if duty >= 1.0:
        return f"{name} {node} 0 DC 1"
    pw = duty * T - t_edge   # flat top: the fall starts at duty*T
    if pw <= 0:
        raise ValueError(f"duty*T = {duty * T:g} s is shorter than the gate edge {t_edge:g} s")
    if (1.0 - duty) * T <= t_edge:
        raise ValueError(f"(1-duty)*T = {(1 - duty) * T:g} s is shorter than the gate edge")
    te = _fmt(t_edge)
    return f"{name} {node} 0 PULSE(0 1 0 {te} {te} {_fmt(pw)} {_fmt(T)})"


def switch_model(name: str, R_on: float) -> str:
    """``.model`` of the ideal voltage-controlled switch: on above 0.6 V, off below 0.4 V."""
    return f".model {name} sw(vt=0.5 vh=0.1 ron={_fmt(R_on)} roff={_fmt(R_OFF_SWITCH)})"


def sidiode_model(name: str, V_f: float, R_d: float) -> str:
    """``.model`` of the piecewise-linear XSPICE diode (``V_f``, ``R_d``, 1e9 ohm off)."""
    return (f".model {name} sidiode(ron={_fmt(R_d)} roff={_fmt(R_OFF_DIODE)} vfwd={_fmt(V_f)}"
            f" vrev={_fmt(V_REV_DIODE)} rrev={_fmt(R_OFF_DIODE)})")


def options_line(reltol: float) -> str:
    """The accuracy ``.options`` shared by the reference netlists."""
    return (f".options reltol={_fmt(reltol)} abstol=1e-9 vntol=1e-7 chgtol=1e-16"
            " method=trap itl4=100")


def control_block(h_print: float, t_end: float, h_max: float, vecs: list[str],
                  raw_path: str) -> list[str]:
    """``.control`` lines: binary raw file of ``vecs``, ``uic`` transient, rusage, quit."""
    if not raw_path or any(c.isspace() or c in "\"'" for c in raw_path):
        raise ValueError(f"raw_path must be non-empty, without spaces or quotes: {raw_path!r}")
    return [".control", "set filetype=binary",
            f"tran {_fmt(h_print)} {_fmt(t_end)} 0 {_fmt(h_max)} uic",
            f"write {raw_path} {' '.join(vecs)}", "rusage all", "quit", ".endc", ".end"]


def braking_netlist(
    *, emf: float, f_pwm: float, duty: float, V_uc0: float, t_end: float,
    Rm: float = DEFAULTS["Rm"], Lm: float = DEFAULTS["Lm"], R_on: float = DEFAULTS["R_on"],
    V_f: float = DEFAULTS["V_f"], R_d: float = DEFAULTS["R_d"], C_uc: float = DEFAULTS["C_uc"],
    R_leak: float | None = None, t_step: float | None = None, max_step: float | None = None,
    t_edge: float | None = None, reltol: float = 1e-5, probes: bool = True,
    raw_path: str = "out.raw",
) -> str:
    """Return the ngspice netlist (with a ``.control`` block) of the PWM braking circuit.

    All parameters are SI.  ``t_step`` is the ``.tran`` print step and an upper bound on the
    internal step; the internal max step follows the rule of the module docstring unless
    ``max_step`` replaces it; ``t_edge`` defaults to ``min(1 ns, 1e-3 max step)``.  ``raw_path``
    is where ``write`` puts the binary raw file.  ``R_leak``, if given, adds a resistor from each
    motor terminal to ground (off-state leakage of the bridge).
    """
    emf, duty, V_uc0 = _check("emf", emf), _check("duty", duty), _check("V_uc0", V_uc0)
    if not 0.0 <= duty <= 1.0:
        raise ValueError(f"duty must be in [0, 1], got {duty!r}")
    Rm, V_f = _check("Rm", Rm, nonneg=True), _check("V_f", V_f, nonneg=True)
    f_pwm, t_end, Lm, R_on, R_d, C_uc, reltol = (
        _check(n, v, positive=True) for n, v in (("f_pwm", f_pwm), ("t_end", t_end), ("Lm", Lm),
                                                 ("R_on", R_on), ("R_d", R_d), ("C_uc", C_uc),
                                                 ("reltol", reltol)))
    if max_step is not None:
        h_max = _check("max_step", max_step, positive=True)
    else:
        h_max = pwm_step(f_pwm, duty, Lm / Rm if Rm > 0 else math.inf)
        if t_step is not None:
            h_max = min(h_max, _check("t_step", t_step, positive=True))
    h_print = _check("t_step", t_step, positive=True) if t_step is not None else h_max
    gate = pwm_gate(f_pwm, duty, default_edge(f_pwm, h_max, t_edge))

    # node names for the device ends; with probes, 0 V sense sources sit between them
    # zero-volt probes, + node first: i(V) is the element's conducting-direction current
    # (Q1 A->GND, Q2 B->GND, body diodes GND->A / GND->B, D3 A->RAIL, D4 B->RAIL)
    probe = {"q1": ("sq1", "0"), "q2": ("sq2", "0"), "d1": ("0", "sd1"), "d2": ("0", "sd2"),
             "d3": ("a", "sd3"), "d4": ("b", "sd4")}
    if probes:
        n_q1, n_q2, n_d1, n_d2, n_d3, n_d4 = "sq1", "sq2", "sd1", "sd2", "sd3", "sd4"
        sense = [f"VP{k.upper()} {a} {b} DC 0" for k, (a, b) in probe.items()]
    else:
        n_q1 = n_q2 = n_d1 = n_d2 = "0"
        n_d3, n_d4, sense = "a", "b", []
    vecs = ["time", "i(lm)", "v(rail)", "v(a)", "v(b)"]
    vecs += [f"i(vp{k})" for k in probe] if probes else []
    leak = [] if R_leak is None else [
        "* terminal leakage to ground", f"RLKA a 0 {_fmt(R_leak)}", f"RLKB b 0 {_fmt(R_leak)}"]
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
        switch_model("swch", R_on),
        "* body diodes (anode GND, cathode drain) and the other half-bridge's diodes",
        f"AD1 {n_d1} a dideal",
        f"AD2 {n_d2} b dideal",
        f"AD3 {n_d3} rail dideal",
        f"AD4 {n_d4} rail dideal",
        sidiode_model("dideal", V_f, R_d),
        "* ultracapacitor",
        f"CUC rail 0 {_fmt(C_uc)} IC={_fmt(V_uc0)}",
        *leak, *sense,
        options_line(reltol),
        *control_block(h_print, t_end, h_max, vecs, raw_path),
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
        name = _RUSAGE_KEYS.get(key.strip()) if sep else None
        if name is None:
            continue
        try:
            stats[name] = float(val.split()[0])
        except (ValueError, IndexError):
            pass
    return stats


# ----------------------------------------------------------------------------- runner

def run_netlist(netlist: str, *, cir_name: str = "circuit.cir", raw_name: str = "out.raw",
                ngspice: str = "ngspice", timeout: float = 600.0,
                keep_dir: str | None = None) -> dict[str, Any]:
    """Run ``ngspice -b`` on ``netlist`` (which must ``write`` to ``raw_name``); read the raw file.

    Works in a temporary directory (removed afterwards) unless ``keep_dir`` is given, where the
    netlist, raw file and ngspice's stdout/stderr are kept.  Returns ``{"vectors": {name: array},
    "wall_seconds", "ngspice_stats", "stdout", "stderr"}``.  Raises :class:`NgspiceError` if
    ngspice is missing, times out, exits with an error, reports one, or writes no raw file.
    """
    exe = shutil.which(ngspice)
    if exe is None:
        raise NgspiceError(f"ngspice executable {ngspice!r} not found on PATH "
                           "(Debian/Ubuntu: apt-get install ngspice)")
    tmp = None
    if keep_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="ngspice_ref_")
        workdir = tmp.name
    else:
        workdir = keep_dir
        os.makedirs(workdir, exist_ok=True)
    try:
        raw = os.path.join(workdir, raw_name)
        if os.path.exists(raw):
            os.remove(raw)
        with open(os.path.join(workdir, cir_name), "w") as fh:
            fh.write(netlist)
        start = time.perf_counter()
        try:
            proc = subprocess.run([exe, "-b", cir_name], cwd=workdir, capture_output=True,
                                  text=True, timeout=timeout, stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired as exc:
            raise NgspiceError(f"ngspice timed out after {timeout} s") from exc
        wall = time.perf_counter() - start
        if keep_dir is not None:
            for ext, text in (("stdout", proc.stdout), ("stderr", proc.stderr)):
                with open(os.path.join(workdir, f"ngspice.{ext}"), "w") as fh:
                    fh.write(text)
        bad = re.search(r"(?im)^.*(error|aborted|timestep too small|singular matrix|"
                        r"could not find|unknown model|no such).*$",
                        proc.stderr + "\n" + proc.stdout)
        if proc.returncode != 0 or not os.path.exists(raw) or bad:
            raise NgspiceError(
                f"ngspice failed (exit code {proc.returncode}"
                + (f", matched {bad.group(0).strip()!r}" if bad else "")
                + (", no raw file" if not os.path.exists(raw) else "")
                + f")\n--- stderr ---\n{proc.stderr[-4000:]}\n--- stdout (tail) ---\n"
                + proc.stdout[-2000:])
        vec = read_raw(raw)
    finally:
        if tmp is not None:
            tmp.cleanup()
    return {"vectors": vec, "wall_seconds": wall, "ngspice_stats": _parse_rusage(proc.stdout),
            "stdout": proc.stdout, "stderr": proc.stderr}


def clean_vectors(out: dict[str, np.ndarray], initial: dict[str, float],
                  t_need: float) -> dict[str, np.ndarray]:
    """Drop repeated time points and rebuild the t = 0 row that ngspice omits with ``uic``.

    ``initial`` gives the t = 0 values of the states (the initial conditions); every other
    vector is extrapolated linearly from its first two samples (the first step is ~1e-11 s).
    Raises :class:`NgspiceError` if the run stopped before ``t_need``.
    """
    t = out["t"]
    if len(t) < 3 or t[-1] < t_need * (1 - 1e-9):
        raise NgspiceError(f"ngspice stopped early at t = {t[-1] if len(t) else 'n/a'} s")
    keep = np.concatenate(([True], np.diff(t) > 0))
    out = {k: v[keep] for k, v in out.items()}
    t = out["t"]
    if t[0] > 0.0:
        r = t[0] / (t[1] - t[0])
        out = {k: np.concatenate(([initial[k] if k in initial else v[0] - r * (v[1] - v[0])], v))
               for k, v in out.items()}
        out["t"][0] = 0.0
    return out


# ----------------------------------------------------------------------------- window statistics

def _window(t: np.ndarray, y: np.ndarray, t0: float, t1: float):
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if not t[0] <= t0 < t1 <= t[-1] * (1 + 1e-12):
        raise ValueError(f"window ({t0}, {t1}) outside the simulated span [{t[0]}, {t[-1]}]")
    t1 = min(t1, t[-1])
    inner = (t > t0) & (t < t1)
    tt = np.concatenate(([t0], t[inner], [t1]))
    yy = np.concatenate(([np.interp(t0, t, y)], y[inner], [np.interp(t1, t, y)]))
    return tt, yy


def window_integral(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float:
    """Trapezoidal integral of samples ``y(t)`` over ``[t0, t1]`` (endpoints interpolated)."""
    tt, yy = _window(t, y, t0, t1)
    return _trapz(yy, tt)


def window_mean(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float:
    """Time average of ``y`` over ``[t0, t1]`` (trapezoidal, endpoints interpolated)."""
    return window_integral(t, y, t0, t1) / (t1 - t0)


def window_rms(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float:
    """RMS of ``y`` over ``[t0, t1]``: trapezoid of ``y**2`` (endpoint values of ``y**2``
    interpolated between samples)."""
    y = np.asarray(y, dtype=float)
    return math.sqrt(max(window_mean(t, y * y, t0, t1), 0.0))


def window_extrema(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> tuple[float, float]:
    """(min, max) of the piecewise-linear interpolant of the samples over ``[t0, t1]``."""
    _, yy = _window(t, y, t0, t1)
    return float(yy.min()), float(yy.max())


def _trapz(y: np.ndarray, x: np.ndarray) -> float:
    f = getattr(np, "trapezoid", None) or np.trapz
    return float(f(y, x))


def default_window(f_pwm: float, t_end: float) -> tuple[float, float]:
    """Last whole number of PWM periods covering (about) the second half of the run."""
    T = 1.0 / f_pwm
    n = math.floor(0.5 * t_end / T + 1e-9)
    if n < 1:
        return (0.5 * t_end, t_end)
    return (t_end - n * T, t_end)


def check_window(window: tuple[float, float] | None, f_pwm: float,
                 t_end: float) -> tuple[float, float]:
    """Validate ``window`` (``0 <= t0 < t1 <= t_end``); ``None`` gives :func:`default_window`."""
    if window is None:
        window = default_window(float(f_pwm), float(t_end))
    t0, t1 = (float(window[0]), float(window[1]))
    if not 0.0 <= t0 < t1 <= float(t_end):
        raise ValueError(f"window must satisfy 0 <= t0 < t1 <= t_end, got {window!r}")
    return t0, t1


# ----------------------------------------------------------------------------- braking runner

def run_braking(
    *, emf: float, f_pwm: float, duty: float, V_uc0: float, t_end: float,
    Rm: float = DEFAULTS["Rm"], Lm: float = DEFAULTS["Lm"], R_on: float = DEFAULTS["R_on"],
    V_f: float = DEFAULTS["V_f"], R_d: float = DEFAULTS["R_d"], C_uc: float = DEFAULTS["C_uc"],
    R_leak: float | None = None, t_step: float | None = None, max_step: float | None = None,
    window: tuple[float, float] | None = None, t_edge: float | None = None,
    reltol: float = 1e-5, probes: bool = True, ngspice: str = "ngspice",
    timeout: float = 600.0, keep_dir: str | None = None,
) -> dict[str, Any]:
    """Simulate the braking circuit in ngspice and return waveforms and window statistics.

    Parameters are those of :func:`braking_netlist`, plus ``window=(t0, t1)`` (any
    ``0 <= t0 < t1 <= t_end``, also inside a PWM interval; default: the last whole number of PWM
    periods covering the second half of the run), ``ngspice`` (executable), ``timeout`` (s) and
    ``keep_dir`` (keep netlist, raw file and logs there instead of a temporary directory).

    Returns
    -------
    dict
        * ``t``, ``i_motor`` (A), ``v_uc``, ``v_a``, ``v_b`` (V), with ``probes`` also
          ``i_q1, i_q2, i_d1, i_d2, i_d3, i_d4, i_cuc`` (A); t = 0 included.
        * over ``window`` (t0, t1): ``mean_current``, ``rms_current``, ``min_current``,
          ``max_current`` (A, of ``i_motor``), ``mean_v_uc``, ``rms_v_uc`` (V);
          ``mean_power_emf`` = mean of ``emf*i_motor``, ``mean_power_cap`` =
          ``(E_C(t1)-E_C(t0))/(t1-t0)`` with ``E_C = C_uc v_uc^2/2``, ``mean_power_rm`` = mean of
          ``Rm i_motor^2``, ``mean_power_lm`` = ``Lm (i(t1)^2 - i(t0)^2)/(2 (t1-t0))``,
          ``mean_power_leak`` (both ``R_leak``; 0 without), all W; ``energy_emf``, ``energy_cap``
          (J); ``efficiency`` = energy_cap / energy_emf (nan if no energy was delivered).
        * with ``probes``, from ngspice's own element voltages and currents (mean of ``v*i``, W):
          ``mean_power_q1``, ``mean_power_q2`` (channels), ``mean_power_d1`` .. ``mean_power_d4``
          (diodes), their sums ``mean_power_switches``, ``mean_power_diodes``,
          ``mean_power_cap_vi`` = mean of ``v_uc*i_cuc`` (use it for a huge ``C_uc``), and
          ``power_residual`` = ``mean_power_emf`` minus every element's power (rm, switches,
          diodes, leak, lm, cap): zero up to the integration error.
        * ``window``, ``wall_seconds`` (ngspice subprocess), ``ngspice_stats`` (rusage),
          ``netlist``, ``params``, ``stdout``, ``stderr``.

    Raises :class:`NgspiceError` if ngspice is missing, fails, or writes no data.
    """
    params = dict(
        emf=emf, f_pwm=f_pwm, duty=duty, V_uc0=V_uc0, t_end=t_end, Rm=Rm, Lm=Lm, R_on=R_on,
        V_f=V_f, R_d=R_d, C_uc=C_uc, R_leak=R_leak, t_step=t_step, max_step=max_step, t_edge=t_edge,
        reltol=reltol,
    )
    if not ngspice_available(ngspice):
        raise NgspiceError(f"ngspice executable {ngspice!r} not found on PATH "
                           "(Debian/Ubuntu: apt-get install ngspice)")
    t0, t1 = check_window(window, f_pwm, t_end)
    netlist = braking_netlist(probes=probes, raw_path="out.raw", **params)
    run = run_netlist(netlist, cir_name="braking.cir", ngspice=ngspice, timeout=timeout,
                      keep_dir=keep_dir)
    vec = run["vectors"]
    names = {"t": "time", "i_motor": "i(lm)", "v_uc": "v(rail)", "v_a": "v(a)", "v_b": "v(b)"}
    if probes:   # ngspice: i(V) flows from the + node through the source to the - node
        names.update({k: f"i(vp{k[2:]})" for k in _PROBE_NAMES})
    try:
        out: dict[str, Any] = {k: vec[v] for k, v in names.items()}
    except KeyError as exc:
        raise NgspiceError(f"raw file lacks vector {exc}; has {sorted(vec)}") from exc
    out = clean_vectors(out, {"i_motor": 0.0, "v_uc": float(V_uc0)}, t1)
    if probes:
        # KCL at RAIL (only D3, D4 and Cuc meet there), not a probe in series with Cuc (see above)
        out["i_cuc"] = out["i_d3"] + out["i_d4"]

    t, i, v_uc = out["t"], out["i_motor"], out["v_uc"]
    dt = t1 - t0

    def mean(y: np.ndarray) -> float:
        return window_mean(t, y, t0, t1)

    i0, i1 = np.interp([t0, t1], t, i)
    v0, v1 = np.interp([t0, t1], t, v_uc)
    e_emf = float(emf) * window_integral(t, i, t0, t1)
    e_cap = 0.5 * float(C_uc) * (v1 * v1 - v0 * v0)
    lo, hi = window_extrema(t, i, t0, t1)
    stats: dict[str, Any] = dict(
        mean_current=mean(i), rms_current=window_rms(t, i, t0, t1), min_current=lo,
        max_current=hi, mean_v_uc=mean(v_uc), rms_v_uc=window_rms(t, v_uc, t0, t1),
        mean_power_emf=e_emf / dt, mean_power_cap=e_cap / dt,
        mean_power_rm=float(Rm) * mean(i * i),
        mean_power_lm=0.5 * float(Lm) * (i1 * i1 - i0 * i0) / dt,
        mean_power_leak=(mean(out["v_a"] ** 2 + out["v_b"] ** 2) / float(R_leak)
                         if R_leak is not None else 0.0),
        energy_emf=e_emf, energy_cap=e_cap,
        efficiency=(e_cap / e_emf) if e_emf != 0 else float("nan"),
    )
    if probes:
        va, vb = out["v_a"], out["v_b"]
        volts = {"q1": va, "q2": vb, "d1": -va, "d2": -vb, "d3": va - v_uc, "d4": vb - v_uc}
        for k, v in volts.items():   # element voltage (conducting direction) * its current
            stats[f"mean_power_{k}"] = mean(v * out[f"i_{k}"])
        stats["mean_power_cap_vi"] = mean(v_uc * out["i_cuc"])
        stats["mean_power_switches"] = stats["mean_power_q1"] + stats["mean_power_q2"]
        stats["mean_power_diodes"] = sum(stats[f"mean_power_d{n}"] for n in range(1, 5))
        stats["power_residual"] = stats["mean_power_emf"] - sum(
            stats[f"mean_power_{k}"] for k in ("rm", "switches", "diodes", "leak", "lm", "cap"))
    out.update(stats)
    out.update(window=(t0, t1), wall_seconds=run["wall_seconds"],
               ngspice_stats=run["ngspice_stats"], netlist=netlist, params=params,
               stdout=run["stdout"], stderr=run["stderr"])
    return out
