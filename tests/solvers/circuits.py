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


def parabola(k=8.0, x0=-0.5, v0=4.0):
    """A point under constant acceleration ``-k`` (x' = v, v' = -k) with one
    autonomous switch toggled when ``x`` crosses 0 (up in mode 0, down in 1).

    States ``[x, v, W]`` with ``W = int -k v dt`` (work of the force), so that
    ``W = v^2/2 - v0^2/2``.
    """
    A, b = [[0.0, 1.0], [0.0, 0.0]], [0.0, -k]
    quad = (np.zeros((1, 2, 2)), np.array([[0.0, -k]]), np.zeros(1))
    modes = {
        (False,): affine_mode((False,), A, b, [lin_guard(0, [1.0, 0.0], 0.0, +1, "up")], quad),
        (True,): affine_mode((True,), A, b, [lin_guard(0, [1.0, 0.0], 0.0, -1, "down")], quad),
    }
    return HybridSystem(n_states=3, n_dynamic=2, controlled=[False], mode=modes,
                        switch_names=["Z"]), np.array([x0, v0, 0.0])


def bouncing_ball(e=0.5, g=9.81, h0=1.0):
    """Ball ``[h, v, W]`` (W = work of gravity) bouncing with restitution ``e``:
    the contact switch toggles at every impact, and the reset ``v -> -e v``."""
    A, b = [[0.0, 1.0], [0.0, 0.0]], [0.0, -g]
    quad = (np.zeros((1, 2, 2)), np.array([[0.0, -g]]), np.zeros(1))
    guard = [lin_guard(0, [1.0, 0.0], 0.0, -1, "impact")]
    modes = {(False,): affine_mode((False,), A, b, guard, quad),
             (True,): affine_mode((True,), A, b, guard, quad)}
    R = np.diag([1.0, -e, 1.0])
    return HybridSystem(n_states=3, n_dynamic=2, controlled=[False], mode=modes,
                        reset_affine=lambda old, new: (R, np.zeros(3)),
                        switch_names=["contact"]), np.array([h0, 0.0, 0.0])


def series_pair():
    """Two diodes that can only conduct together (a series pair) driven by a
    ramp ``x' = 1`` that is clamped (``x' = 0``) once both conduct.

    States ``[x, P]`` with ``P = int x x' dt`` (so ``P = x^2/2 - x0^2/2``).
    """
    ramp = dict(A=[[0.0]], b=[1.0], quad=(np.zeros((1, 1, 1)), np.ones((1, 1)), np.zeros(1)))
    clamp = dict(A=[[0.0]], b=[0.0], quad=(np.zeros((1, 1, 1)), np.zeros((1, 1)), np.zeros(1)))
    on = lambda sw: lin_guard(sw, [1.0], 0.0, +1, f"D{sw + 1} on")            # noqa: E731
    alone = lambda sw: lin_guard(sw, [0.0], -1.0, -1, f"D{sw + 1} alone")     # noqa: E731
    both = lambda sw: lin_guard(sw, [0.0], 1.0, -1, f"D{sw + 1} held")        # noqa: E731
    modes = {
        (False, False): affine_mode((False, False), guards=[on(0), on(1)], **ramp),
        (True, False): affine_mode((True, False), guards=[alone(0), on(1)], **ramp),
        (False, True): affine_mode((False, True), guards=[on(0), alone(1)], **ramp),
        (True, True): affine_mode((True, True), guards=[both(0), both(1)], **clamp),
    }
    return HybridSystem(n_states=2, n_dynamic=1, controlled=[False, False], mode=modes,
                        switch_names=["D1", "D2"])


def edge_guard():
    """Inductor current ``i`` (L = 1) discharged into a unit sink through a
    switch S (controlled) and a diode D: the current reaches 0 exactly at
    the instant S opens (t = 0.5), where D must turn off as well.

    States ``[i, E]`` with ``E = int i dt`` the energy given to the sink.
    """
    sink = dict(A=[[0.0]], b=[-1.0], quad=(np.zeros((1, 1, 1)), np.ones((1, 1)), np.zeros(1)))
    hold = dict(A=[[0.0]], b=[0.0], quad=(np.zeros((1, 1, 1)), np.ones((1, 1)), np.zeros(1)))
    d_off = lin_guard(1, [1.0], 0.0, -1, "D off")
    d_on = lin_guard(1, [1.0], 0.0, +1, "D on")
    modes = {(True, True): affine_mode((True, True), guards=[d_off], **sink),
             (False, True): affine_mode((False, True), guards=[d_off], **sink),
             (True, False): affine_mode((True, False), guards=[d_on], **hold),
             (False, False): affine_mode((False, False), guards=[d_on], **hold)}
    sched = lambda t0, t1: (np.array([t0, 0.5]), np.array([[True], [False]]))  # noqa: E731
    return HybridSystem(n_states=2, n_dynamic=1, controlled=[True, False], mode=modes,
                        schedule=sched, switch_names=["S", "D"])


def push_back():
    """A sliding surface: mode 0 (x' = +1) switches at x = 0 up into mode 1
    (x' = -1), whose guard is at once violated too: no mode is consistent.
    States ``[x, P]``, ``P = int x x' dt``."""
    up = (np.zeros((1, 1, 1)), np.ones((1, 1)), np.zeros(1))
    down = (np.zeros((1, 1, 1)), -np.ones((1, 1)), np.zeros(1))
    modes = {(False,): affine_mode((False,), [[0.0]], [1.0],
                                   [lin_guard(0, [1.0], 0.0, +1, "up")], up),
             (True,): affine_mode((True,), [[0.0]], [-1.0],
                                  [lin_guard(0, [1.0], 0.0, -1, "down")], down)}
    return HybridSystem(n_states=2, n_dynamic=1, controlled=[False], mode=modes,
                        switch_names=["relay"])
