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


def product_form(f, f0, g, g0):
    """``(Q, L, c)`` of the product of two affine forms ``(f @ x + f0)(g @ x + g0)``."""
    f, g = np.asarray(f, dtype=float), np.asarray(g, dtype=float)
    Q = 0.5 * (np.outer(f, g) + np.outer(g, f))
    return Q, f * g0 + g * f0, f0 * g0


def _add(a, b):
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


def _damping(beta, n):
    """``beta w^2`` with ``w = x[0]``, over ``n`` states."""
    Q = np.zeros((n, n))
    Q[0, 0] = beta
    return Q, np.zeros(n), 0.0


def stack_forms(forms):
    """Stack ``(Q, L, c)`` triples into the ``quadratic`` arrays of a Mode."""
    return (np.array([q for q, _, _ in forms]), np.array([lv for _, lv, _ in forms]),
            np.array([c for _, _, c in forms], dtype=float))


# A DC motor's coil (back-EMF ke*w, Rm, Lm) with the terminal leak resistors R of a
# half-bridge (pwm_braking.yaml), w a momentum imposed by a dynamometer: rate exactly 0.
COIL = dict(ke=5.45, Rm=1.6, L=3.29e-4, C=10.0, Vf=0.7, Rd=0.01, beta=4.55)


def leak_charge_mode(R, p=COIL):
    """Mode of the coil charging a capacitor through a diode (Vf, Rd) from terminal A,
    returning through the leak R of terminal B, with the leak of A in parallel:
    a fast current (eigenvalue ~ -2 R / L) coupled to the slow capacitor.

    States ``[w, p, q]`` (imposed momentum, coil flux, charge); integrals
    ``[supplied beta w^2 + ke w i, damping beta w^2, Rm i^2, diode, leak A, leak B]``. Returns
    ``(A, b, quad, stored)`` with ``stored(x) = p^2/2L + q^2/2C``.
    """
    ke, Rm, L, C, Vf, Rd, beta = (p[k] for k in ("ke", "Rm", "L", "C", "Vf", "Rd", "beta"))
    i = np.array([0.0, 1.0 / L, 0.0])                       # coil current
    # node A: V_A = R/(R+Rd) (Rd i + q/C + Vf); diode current i3 = i - V_A/R
    k = R / (R + Rd)
    va, va0 = k * (Rd * i + np.array([0.0, 0.0, 1.0 / C])), k * Vf
    i3, i30 = i - va / R, -va0 / R
    emf = np.array([ke, 0.0, 0.0])
    dp, dp0 = emf - Rm * i - va - R * i, -va0               # ke w - Rm i - V_A + V_B
    A = np.array([np.zeros(3), dp, i3])
    b = np.array([0.0, dp0, i30])
    forms = [_add(product_form(emf, 0.0, i, 0.0), _damping(beta, 3)), _damping(beta, 3),
             product_form(Rm * i, 0.0, i, 0.0), product_form(Rd * i3, Vf + Rd * i30, i3, i30),
             product_form(va / R, va0 / R, va, va0), product_form(R * i, 0.0, i, 0.0)]
    return A, b, stack_forms(forms), lambda x: x[1] ** 2 / (2 * L) + x[2] ** 2 / (2 * C)


def leaky_diode(R, guard_scale=1.0, p=COIL):
    """The coil with both terminal leaks R to ground and a diode D from ground to
    terminal B (pwm_braking's DQ2): with D off the current is ``ke w / (Rm + 2R)``
    and node B sits at ``-R i``; D turns on when that is below ``-Vf``.

    Guards have ``|c| ~ R/L`` (3e12 at R = 1 Gohm); ``guard_scale`` multiplies
    them (an equivalent guard). States ``[w, p]``; integrals
    ``[supplied, damping beta w^2, Rm, leak A, leak B, diode]``.
    """
    ke, Rm, L, Vf, Rd, beta = (p[k] for k in ("ke", "Rm", "L", "Vf", "Rd", "beta"))
    i = np.array([0.0, 1.0 / L])
    emf = np.array([ke, 0.0])
    # D on: node B at -(Vf + Rd i_d), i_d = kap (i - Vf/R) (the rest returns via leak B)
    kap = 1.0 / (1.0 + Rd / R)
    idd, idd0 = kap * i, -kap * Vf / R
    vb, vb0 = Rd * idd, Vf + Rd * idd0                      # -V_B
    sup, damp = _add(product_form(emf, 0.0, i, 0.0), _damping(beta, 2)), _damping(beta, 2)
    off = stack_forms([sup, damp,
                       product_form(Rm * i, 0.0, i, 0.0), product_form(R * i, 0.0, i, 0.0),
                       product_form(R * i, 0.0, i, 0.0), (np.zeros((2, 2)), np.zeros(2), 0.0)])
    on = stack_forms([sup, damp,
                      product_form(Rm * i, 0.0, i, 0.0), product_form(R * i, 0.0, i, 0.0),
                      product_form(vb / R, vb0 / R, vb, vb0), product_form(vb, vb0, idd, idd0)])
    g = guard_scale
    modes = {
        (False,): affine_mode((False,), [[0, 0], emf - (Rm + 2 * R) * i], [0, 0],
                              [lin_guard(0, g * R * i, -g * Vf, +1, "D on: V_B < -Vf")], off),
        (True,): affine_mode((True,), [[0, 0], emf - (Rm + R) * i - vb], [0, -vb0],
                             [lin_guard(0, g * idd, g * idd0, -1, "D off: i_d < 0")], on),
    }
    return HybridSystem(n_states=8, n_dynamic=2, controlled=[False], mode=modes,
                        switch_names=["D"])


def with_imposed_state(system, w0=1.1, beta=4.55):
    """``system`` plus a state ``w`` of rate 0 that every mode change resets to ``w0``
    (pwm_braking's imposed ``p_Jeq``) and the integral ``beta w^2`` of a constant
    power: any drift of ``w`` would show as a recorded reset.

    ``w`` is appended to the dynamic states, ``beta w^2`` to the integrals.
    """
    n, N = system.n_dynamic, system.n_states
    m = N - n

    def mode(key):
        md = system.mode(key)
        A, b = (np.asarray(v, dtype=float) for v in md.affine)
        Q, L, c = (np.asarray(v, dtype=float) for v in md.quadratic)
        A1, b1 = np.zeros((n + 1, n + 1)), np.append(b, 0.0)
        A1[:n, :n] = A
        Q1, L1 = np.zeros((m + 1, n + 1, n + 1)), np.zeros((m + 1, n + 1))
        Q1[:m, :n, :n], L1[:m, :n] = Q, L
        Q1[m, n, n] = beta
        guards = [lin_guard(g.switch, np.append(g.c, 0.0), g.d, g.direction, g.name)
                  for g in md.guards]
        return affine_mode(key, A1, b1, guards, (Q1, L1, np.append(c, 0.0)))

    def reset_affine(old, new):
        res = system.reset_affine(old, new) if system.reset_affine else None
        R, r = (np.eye(N), np.zeros(N)) if res is None else res
        R1, r1 = np.eye(N + 2), np.zeros(N + 2)
        idx = list(range(n)) + list(range(n + 1, N + 1))      # old states in the new order
        R1[np.ix_(idx, idx)] = R
        r1[idx] = r
        R1[n, n], r1[n] = 0.0, w0                             # w <- w0
        return R1, r1

    return HybridSystem(n_states=N + 2, n_dynamic=n + 1, controlled=list(system.controlled),
                        mode=mode, schedule=system.schedule, reset_affine=reset_affine,
                        switch_names=system.switch_names)
