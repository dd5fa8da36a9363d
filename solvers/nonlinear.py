"""Compiled segments for smooth nonlinear modes: the stiff engine's ``method="EXPRB"``.

A mode that brings :class:`CompiledMode` tapes (plain arrays: straight-line programs of
its right-hand side, Jacobian, guards and signals) is integrated between events by one
call of :func:`solvers._nl_kernel.segment`: exponential Rosenbrock steps (``exprb32``)
with error control over the state, the energy integrals and each step's own ledger,
guard checks at the midpoints of eight parts of every step (on its continuous
extension), crossings refined there, and the window statistics by quadrature on the same
points, without a Python call. The event loop, mode selection and resets stay those of
:func:`solvers.stiff.run_stiff`. A mode without tapes is integrated by Radau there.
:func:`warm_up` runs a whole example.

Examples
--------
The plain data a mode carries: one tape, ``out0 = -(p0 * x0)``, and its registers
``[t, x0, p0, ...]``:

>>> import numpy as np
>>> from solvers.nonlinear import CompiledMode
>>> code = np.array([[3, 4, 1, 2], [6, 5, 4, 0], [15, 0, 5, 0]])   # out0 = -(p0*x0)
>>> cm = CompiledMode.single(code, np.zeros(0), n_regs=6, n=1, nu=0, p=[2.0])
>>> cm.registers[:3].tolist()
[0.0, 0.0, 2.0]
"""
from __future__ import annotations

import glob
import os
import sys
from dataclasses import dataclass, field

import numpy as np

__all__ = ["CompiledMode", "run_segment", "kernel_ready", "kernel_loaded", "warm_up",
           "SEG_END", "SEG_CROSS", "SEG_NONFINITE", "SEG_SMALL", "SEG_VIOLATED"]

SEG_END, SEG_CROSS, SEG_NONFINITE, SEG_SMALL, SEG_VIOLATED = 0, 1, 2, 4, 5
# (as solvers._nl_kernel)

#: The segments' error control runs at ``TOL_FACTOR * (rtol, atol)``. Its estimate is that
#: of the embedded second-order solution, and what it lets through in a slow nonlinear
#: state (a storage slaved to the knee through the linkage) is re-projected, unbooked, at
#: every mode change: on pwm_swing.yaml over 0.2 s the ledger closed to 1.5e-8 relative at
#: the user's rtol 1e-9 and to 4e-10 at a thirtieth of it (Radau: 3e-10), for 1.5x the time
#: (bench/bench_nonlinear.py).
TOL_FACTOR = 1.0 / 30.0


@dataclass
class CompiledMode:
    """A mode's tapes for the compiled segments.

    Parameters
    ----------
    code : ndarray (K, 4) of int64
        The concatenated tapes, rows ``(op, dst, a, b)``; tape ``i`` is rows
        ``starts[i]:starts[i + 1]``. Tape 0 is the right-hand side over the full state
        (``N`` outputs), tape 1 its Jacobian (``N * N``, row-major).
    consts : ndarray of float
    starts : ndarray of int64
    registers : ndarray of float
        The register file, with the inputs and parameters in place (``[t, x, u, p]``
        first).
    guard_tapes : ndarray of int64
        Per guard of the mode (in order), its tape, or -1 for an affine guard (``c, d``).
    obs_tape : int
        Tape of the observed signals, or -1.
    obs_size : int
        Its number of outputs.
    sig_src, sig_idx : ndarray of int64
        Per statistics signal: 0 and a full-state index, or 1 and an observed output.
    n, N : int
        Dynamic states and the full state (with the energy integrals).
    energy_tape : int
        Tape of the stored energy ``H(x)`` (one output), or -1.
    balance : ndarray of float
        Per energy integral, +1 (supplied) or -1 (dissipated). With ``energy_tape``,
        every step's own ledger ``H(x1) - H(x0) - sum(balance * dE)`` is part of its
        error estimate, against ``rtol`` times the energy that moved in the step.
    """

    code: np.ndarray
    consts: np.ndarray
    starts: np.ndarray
    registers: np.ndarray
    guard_tapes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    obs_tape: int = -1
    obs_size: int = 0
    sig_src: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    sig_idx: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    n: int = 0
    N: int = 0
    energy_tape: int = -1
    balance: np.ndarray = field(default_factory=lambda: np.zeros(0))
    prepared: dict = field(default_factory=dict, repr=False, compare=False)

    def rhs(self, t, x):
        """The full-state rate at ``(t, x)`` (the compiled tape 0)."""
        out = np.empty(self.N)
        kernel_ready().rhs_eval(self.code, self.consts, self.starts, self.registers.copy(),
                                float(t), np.asarray(x, dtype=float), self.n, out)
        return out

    @classmethod
    def single(cls, code, consts, *, n_regs, n, nu, p, u=()):
        """One tape (no Jacobian), for examples and tests of the interpreter."""
        R = np.zeros(n_regs)
        R[1 + n:1 + n + nu] = u
        R[1 + n + nu:1 + n + nu + len(p)] = p
        code = np.ascontiguousarray(code, dtype=np.int64).reshape(-1, 4)
        return cls(code, np.asarray(consts, float), np.array([0, code.shape[0]]), R)


_KERNEL = []
_WARM = []


def kernel_ready(load=False):
    """The compiled kernel module (numba: compiled on first use, then cached); with
    ``load``, its functions are loaded (or compiled) now, by :func:`warm_up`."""
    if not _KERNEL:
        from . import _nl_kernel
        _KERNEL.append(_nl_kernel)
    if load and not _WARM:
        if not _cached() and sys.stderr is not None:   # said, never hidden in a first run
            print("solvers: compiling the EXPRB segments into numba's cache (once, about "
                  "20 s; `python -m solvers.build_kernel` does it ahead)", file=sys.stderr,
                  flush=True)
        warm_up()
        _WARM.append(True)
    return _KERNEL[0]


def _cached() -> bool:
    """True when numba's cache holds the segment function (or lives elsewhere: unknown)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return True
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "__pycache__")
    return bool(glob.glob(os.path.join(here, "_nl_kernel.segment-*.nbi")))


def kernel_loaded() -> bool:
    """True once ``kernel_ready(load=True)`` has loaded the compiled kernel."""
    return bool(_WARM)


_NO_STATS = ((np.zeros(0),) * 7 + (np.zeros(1, dtype=np.int64),),
             (-1, np.zeros(0, np.int64), np.zeros(0, np.int64)))


def _prepared(cm, mode, n, N):
    """The kernel's per-mode arguments (tapes, registers, guards, ledger, signals), built
    once per compiled mode."""
    key = (id(mode), n, N)
    hit = cm.prepared.get(key)
    if hit is not None:
        return hit
    guards = mode.guards
    ng = len(guards)
    gkind = np.array([0 if g.c is not None else 1 for g in guards], dtype=np.int64)
    gtape = np.asarray(cm.guard_tapes, dtype=np.int64) if ng else np.zeros(0, np.int64)
    if gtape.size != ng:
        gtape = np.full(ng, -1, dtype=np.int64)
    gdir = np.array([float(g.direction) for g in guards])
    gc = np.zeros((max(ng, 1), n))
    gd = np.zeros(max(ng, 1))
    for j, g in enumerate(guards):
        if g.c is not None:
            gc[j] = np.asarray(g.c, float)
            gd[j] = float(g.d)
    bal = np.asarray(cm.balance, dtype=float)
    hit = ((cm.code, cm.consts, cm.starts), cm.registers.copy(), (gkind, gtape, gdir, gc, gd),
           (int(cm.energy_tape) if bal.size == N - n else -1,
            bal if bal.size else np.zeros(1)),
           (int(cm.obs_tape), np.asarray(cm.sig_src, np.int64),
            np.asarray(cm.sig_idx, np.int64)),
           np.empty(max(int(cm.obs_size), 1)))
    cm.prepared.clear()                 # one mode object at a time
    cm.prepared[key] = hit
    return hit


def run_segment(cm: CompiledMode, mode, t, x, t_next, h, n, *, theta, tie, xnoise, rtol,
                atol, max_step, rel, dt_res, quad=None, inside=False, counters=None,
                init=False, rate=None):
    """Integrate ``mode`` from ``(t, x)`` toward ``t_next`` on the compiled kernel.

    ``theta``/``tie`` (float and bool arrays, one entry per guard): the guards' levels;
    with ``init`` they are set here from the state at ``t`` (and a guard violated there
    returns ``SEG_VIOLATED``). ``rate`` (out, optional): the rate at the final state.

    Returns ``(status, t_stop, x_stop, guard index or -1, (h_next, h_first))``: status
    is one of the kernel's ``SEG_*`` codes, ``h_next`` the step proposed to go on and
    ``h_first`` the first step accepted (0 if none).
    """
    K = kernel_ready()
    N = x.size
    T, R, G, B, S_sig, tmp_obs = _prepared(cm, mode, n, N)
    y = np.array(x, dtype=float)
    F = np.array([t, t_next, h, TOL_FACTOR * rtol, TOL_FACTOR * atol, max_step, rel, dt_res,
                  1.0 if init else 0.0, atol, 0.0])
    Icnt = np.zeros(6, dtype=np.int64)
    Icnt[3] = -1
    k = 0 if quad is None else quad.k
    if quad is not None and k:
        Q = (quad.integral, quad.integral_sq, quad.error, quad.vmin, quad.vmax, quad.tmin,
             quad.tmax, np.array([1 if inside else 0], dtype=np.int64))
        S = S_sig
    else:
        Q, S = _NO_STATS
    fend = np.empty(N) if rate is None else rate
    try:
        status = K.segment(T, R, G, theta, tie, np.asarray(xnoise, float), S, Q, y, F, Icnt,
                           tmp_obs, fend, B)
    except (OverflowError, ZeroDivisionError, ValueError):    # a math domain error
        status = SEG_NONFINITE
    if counters is not None:
        counters["nsteps"] += int(Icnt[0])
        counters["nfev"] += int(Icnt[1])
        counters["njev"] += int(Icnt[2])
        counters["nrefine"] = counters.get("nrefine", 0) + int(Icnt[4])
        counters["nreject"] = counters.get("nreject", 0) + int(Icnt[5])
    return int(status), float(F[0]), y, int(Icnt[3]), (float(F[2]), float(F[10]))


def warm_up():
    """Compile the kernel into numba's cache (``python -m solvers.build_kernel`` does it
    at install; otherwise the first ``EXPRB`` run compiles it, about 20 s), by integrating
    ``x' = -x`` with a guard ``x - 0.5`` and one signal. Returns the crossing time
    (``ln 2``).

    Examples
    --------
    >>> from solvers.nonlinear import warm_up
    >>> round(warm_up(), 7)
    0.6931472
    """
    from .hybrid import Guard
    # rhs: out0 = -x, out1 = x^2 (an energy); jac: [[-1, 0], [2x, 0]]
    code = np.array([[6, 2, 1, 0], [15, 0, 2, 0], [14, 3, 1, 2], [15, 1, 3, 0],
                     [0, 4, 0, 0], [0, 5, 1, 0], [3, 6, 5, 1], [0, 7, 2, 0],
                     [15, 0, 4, 0], [15, 1, 7, 0], [15, 2, 6, 0], [15, 3, 7, 0]],
                    dtype=np.int64)
    cm = CompiledMode(code, np.array([-1.0, 2.0, 0.0]), np.array([0, 4, 12]), np.zeros(8),
                      np.array([-1], dtype=np.int64), sig_src=np.zeros(1, np.int64),
                      sig_idx=np.zeros(1, np.int64))

    class _Mode:
        guards = (Guard(0, lambda t, x: x[0] - 0.5, -1, c=np.array([1.0]), d=-0.5),)

    class _Quad:
        k = 1
        integral, integral_sq, error = np.zeros(1), np.zeros(1), np.zeros(1)
        vmin, vmax = np.full(1, np.inf), np.full(1, -np.inf)
        tmin, tmax = np.full(1, np.nan), np.full(1, np.nan)

    _, t, _, _, _ = run_segment(cm, _Mode, 0.0, np.array([1.0, 0.0]), 2.0, 0.0, 1,
                                theta=np.zeros(1), tie=np.zeros(1, dtype=np.bool_),
                                xnoise=np.zeros(1), rtol=1e-10, atol=1e-12, max_step=np.inf,
                                rel=1e-10, dt_res=1e-15, quad=_Quad, inside=True, init=True)
    cm.n, cm.N = 1, 2
    cm.rhs(0.0, np.array([1.0, 0.0]))
    return t
