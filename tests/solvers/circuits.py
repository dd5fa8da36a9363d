"""Hand-built hybrid systems used by the solver tests (no compiler involved).

Each builder returns a ``HybridSystem`` whose modes are written out by hand
with their affine and quadratic forms, plus the parameters needed for the
closed forms the tests compare against.
"""
from __future__ import annotations

import numpy as np

from solvers import Guard, HybridSystem, Mode, pwm_schedule


def affine_mode(key, A, b, guards, quad=None):
    """Mode from (A, b) and (Q, L, c): rhs/jac built from the same matrices."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    b = np.asarray(b, dtype=float).reshape(-1)
    n = A.shape[0]
    if quad is None:
        Q, L, c = np.zeros((0, n, n)), np.zeros((0, n)), np.zeros(0)
    else:
        Q, L, c = (np.asarray(v, dtype=float) for v in quad)
    m = Q.shape[0]

    def rhs(t, z):
        x = z[:n]
        dE = np.einsum("kij,i,j->k", Q, x, x) + L @ x + c
        return np.concatenate([A @ x + b, dE])

    def jac(t, z):
        x = z[:n]
        J = np.zeros((n + m, n + m))
        J[:n, :n] = A
        J[n:, :n] = np.einsum("kij,j->ki", Q + Q.transpose(0, 2, 1), x) + L
        return J

    return Mode(tuple(key), rhs, jac, tuple(guards), affine=(A, b),
                quadratic=(Q, L, c) if m else None)


def lin_guard(switch, c, d, direction, name=""):
    c = np.asarray(c, dtype=float)
    return Guard(switch, lambda t, z, c=c, d=d: float(c @ z[:c.size] + d), direction,
                 c=c, d=float(d), name=name)


def rl_freewheel(V=10.0, R=2.0, L=1e-3, E=4.0, f=1e3, duty=0.5, reset="affine"):
    """Switch S (controlled, 0) feeds an R-L-EMF load; diode D (1) freewheels it.

    States ``[i, E_V, E_R, E_E]``: inductor current and the integrals of the
    source power ``V i`` (S on), Joule loss ``R i^2`` and EMF power ``E i``.
    """
    def quad(src):
        Q = np.zeros((3, 1, 1))
        Q[1, 0, 0] = R
        Lk = np.array([[V if src else 0.0], [0.0], [E]])
        return Q, Lk, np.zeros(3)

    never_on = lin_guard(1, [0.0], -V, +1, "D reverse biased")
    modes = {
        (True, False): affine_mode((True, False), [[-R / L]], [(V - E) / L], [never_on], quad(True)),
        # D on while S on would short the source: immediately inconsistent
        (True, True): affine_mode((True, True), [[-R / L]], [(V - E) / L],
                                  [lin_guard(1, [0.0], -V, -1, "D shorts V")], quad(True)),
        (False, True): affine_mode((False, True), [[-R / L]], [-E / L],
                                   [lin_guard(1, [1.0], 0.0, -1, "D off at i=0")], quad(False)),
        # no current path: i held (at 0); D turns on if the current would flow
        (False, False): affine_mode((False, False), [[0.0]], [0.0],
                                    [lin_guard(1, [1.0], 0.0, +1, "D on")], quad(False)),
    }
    zero_i = np.diag([0.0, 1.0, 1.0, 1.0])
    kw = {}
    if reset == "affine":
        kw["reset_affine"] = lambda old, new: ((zero_i, np.zeros(4))
                                               if old == (False, True) and new == (False, False)
                                               else None)
    elif reset == "callable":
        kw["reset"] = lambda old, new, t, x: (zero_i @ x if old == (False, True)
                                              and new == (False, False) else x)
    sys_ = HybridSystem(n_states=4, n_dynamic=1, controlled=[True, False], mode=modes,
                        schedule=pwm_schedule(f, duty), switch_names=["S", "D"], **kw)
    return sys_, dict(V=V, R=R, L=L, E=E, T=1.0 / f, Ton=duty / f, Toff=(1 - duty) / f)
