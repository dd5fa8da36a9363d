"""Compiled segments for smooth nonlinear modes: the stiff engine's ``method="EXPRB"``.

A mode that brings :class:`CompiledMode` tapes (plain arrays: straight-line programs of
its right-hand side, Jacobian, guards and signals) is integrated between events by one
call of :func:`solvers._nl_kernel.segment`: exponential Rosenbrock steps (``exprb32``)
with error control over the state and the energy integrals, guard checks at eight points
of every step, crossings refined on re-taken steps, and the window statistics by
Gauss-Legendre quadrature, without a Python call. The event loop, mode selection and
resets stay those of :func:`solvers.stiff.run_stiff`. A mode without tapes is
integrated by Radau there.

Examples
--------
A linear decay with a diode-like guard, through the plain data a mode carries:

>>> import numpy as np
>>> from solvers.nonlinear import CompiledMode
>>> code = np.array([[3, 4, 1, 2], [6, 5, 4, 0], [15, 0, 5, 0]])   # out0 = -(p0*x0)
>>> cm = CompiledMode.single(code, np.zeros(0), n_regs=6, n=1, nu=0, p=[2.0])
>>> cm.registers[:3].tolist()
[0.0, 0.0, 2.0]
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["CompiledMode", "run_segment", "kernel_ready", "SEG_END", "SEG_CROSS",
           "SEG_NONFINITE", "SEG_SMALL"]

SEG_END, SEG_CROSS, SEG_NONFINITE, SEG_STEPS, SEG_SMALL = 0, 1, 2, 3, 4   # as _nl_kernel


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

    @classmethod
    def single(cls, code, consts, *, n_regs, n, nu, p, u=()):
        """One tape (no Jacobian), for examples and tests of the interpreter."""
        R = np.zeros(n_regs)
        R[1 + n:1 + n + nu] = u
        R[1 + n + nu:1 + n + nu + len(p)] = p
        code = np.ascontiguousarray(code, dtype=np.int64).reshape(-1, 4)
        return cls(code, np.asarray(consts, float), np.array([0, code.shape[0]]), R)


_KERNEL = []


def kernel_ready():
    """The compiled segment function (numba: compiled on first use, then cached)."""
    if not _KERNEL:
        from . import _nl_kernel
        _KERNEL.append(_nl_kernel)
    return _KERNEL[0]


def run_segment(cm: CompiledMode, mode, t, x, t_next, h, n, *, theta, tie, xnoise, rtol,
                atol, max_step, rel, dt_res, quad=None, inside=False, counters=None):
    """Integrate ``mode`` from ``(t, x)`` toward ``t_next`` on the compiled kernel.

    Returns ``(status, t_stop, x_stop, guard index or -1, h_next)``; status is one of
    the kernel's ``SEG_*`` codes.
    """
    K = kernel_ready()
    N = x.size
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
    G = (gkind, gtape, gdir, gc, gd)
    T = (cm.code, cm.consts, cm.starts)
    R = cm.registers.copy()
    y = np.array(x, dtype=float)
    F = np.array([t, t_next, h, rtol, atol, max_step, rel, dt_res])
    Icnt = np.zeros(5, dtype=np.int64)
    Icnt[3] = -1
    k = 0 if quad is None else quad.k
    if quad is not None and k:
        Q = (quad.integral, quad.integral_sq, quad.error, quad.vmin, quad.vmax, quad.tmin,
             quad.tmax, np.array([1 if inside else 0], dtype=np.int64))
        S = (int(cm.obs_tape), np.asarray(cm.sig_src, np.int64), np.asarray(cm.sig_idx, np.int64))
    else:
        z = np.zeros(0)
        Q = (z, z, z, z, z, z, z, np.zeros(1, dtype=np.int64))
        S = (-1, np.zeros(0, np.int64), np.zeros(0, np.int64))
    tmp_obs = np.empty(max(int(cm.obs_size), 1))
    status = K.segment(T, R, G, np.asarray(theta, float), np.asarray(tie, np.bool_),
                       np.asarray(xnoise, float), S, Q, y, F, Icnt, tmp_obs)
    if counters is not None:
        counters["nsteps"] += int(Icnt[0])
        counters["nfev"] += int(Icnt[1])
        counters["njev"] += int(Icnt[2])
        counters["nrefine"] = counters.get("nrefine", 0) + int(Icnt[4])
    return int(status), float(F[0]), y, int(Icnt[3]), float(F[2])
