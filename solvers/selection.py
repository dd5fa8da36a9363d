"""Consistent mode selection after an event (Python version, any guards).

Rules (shared with the compiled version in :mod:`solvers.exact.select`):

1. Start from the *forced* key: the key before the event with what fired
   flipped (the guard's switch, or the controlled switches a schedule edge
   sets).
2. In the candidate mode evaluate every guard at ``(t, x)``. With
   ``s = direction * g``, the guard is violated when ``s > tol``, or when
   ``|s| <= tol`` (a tie) and ``ds/dt > 0`` along the candidate's own
   flow (exact for affine guards: ``c @ (A x + b)``). Flip every violated
   switch and repeat. ``tol`` is the noise of ``s`` itself (see
   :func:`guard_noise`), so it scales with the guard: a guard ``10^12 i - 0.7``
   is not a tie at ``i = 0``.
3. If the flips cycle back to a key already tried, try the combinations
   of all the switches involved, fewest flips from the forced key first.
4. Phase 1 judges candidates on the state at the event, and admits only
   those entered without a jump (their reset, if any, moves no state beyond
   its noise, :func:`jump_free`): an inductor's current carries on through
   a freewheeling diode rather than being destroyed by the mode whose
   constraint would zero it. A candidate that needs a jump sends the search
   to the combinations of every autonomous switch. Only if no mode is
   consistent there (and the system has resets) phase 2 judges each
   candidate on the state its reset would give (a bouncing contact: the
   jump itself is what makes the new mode admissible).
5. Nothing consistent: :class:`InconsistentModeError` naming the switches.

Examples
--------
>>> import numpy as np
>>> from solvers import Guard, Mode
>>> off = Mode((False,), lambda t, x: np.array([1.0]), None,
...            (Guard(0, lambda t, x: x[0], +1, c=np.array([1.0])),))
>>> on = Mode((True,), lambda t, x: np.array([1.0]), None,
...           (Guard(0, lambda t, x: x[0], -1, c=np.array([1.0])),))
>>> modes = {0: off, 1: on}
>>> select_mode(modes.__getitem__, 0, 0, 1, 0.0, np.array([2.0]), 1)
1
"""
from __future__ import annotations

import numpy as np

from .nonlinear import kernel_loaded

__all__ = ["InconsistentModeError", "violators", "select_mode", "guard_noise",
           "state_noise", "time_resolution", "jump_free"]

MAX_COMBO_BITS = 12
REL_GUARD_TOL = 1e-10       # round-off of a guard value, relative to its terms
REL_STATE_TOL = 2.0 ** -40  # noise of a state near 0, relative to its largest |x| so far
EPS = 2.220446049250313e-16


def time_resolution(t0, t1):
    """Time resolution of a run over ``[t0, t1]``: a few ulps of its largest time."""
    return 4.0 * EPS * max(abs(t0), abs(t1))


def state_noise(xscale, rate=None, dt=0.0):
    """Noise of each state at an event: round-off near 0 relative to its largest
    ``|x|`` so far (``REL_STATE_TOL * xscale``), plus what it moves within the
    time resolution ``dt`` in the flow that led there (``dt |dx/dt|``: the
    residual of a located crossing).

    Examples
    --------
    >>> import numpy as np
    >>> state_noise(np.array([2.0 ** 40]), np.array([-1e4]), 1e-16).tolist()
    [1.000000000001]
    """
    out = REL_STATE_TOL * np.abs(xscale)
    if rate is not None:
        out = out + dt * np.abs(rate)
    return out


def guard_noise(c, d, x, xnoise, sd, rel=REL_GUARD_TOL, dt=0.0):
    """Noise level of an affine guard value ``g = c @ x + d`` (scale-aware).

    The round-off of ``g`` at ``x`` (``rel`` times its terms), the states'
    own noise seen through the guard (``|c| @ xnoise``, see
    :func:`state_noise`) and what ``g`` moves within the time resolution
    ``dt`` (``|dg/dt| dt``). Every part scales with ``c`` and ``d``, unlike
    an absolute state tolerance times ``sum |c|``, which at ``|c| ~ 3e12``
    (a node held by a 1 Gohm leak) exceeded a diode's 0.7 V.

    Examples
    --------
    >>> import numpy as np
    >>> c, x = np.array([3e12]), np.array([0.0])
    >>> bool(guard_noise(c, -0.7, x, state_noise(np.array([1e-3])), 0.0) < 0.01)
    True
    """
    ac = np.abs(c)
    return rel * (ac @ np.abs(x) + abs(d)) + ac @ np.abs(xnoise) + abs(sd) * dt


def jump_free(x_after, x, xnoise=None) -> bool:
    """True when a reset moves no state beyond its noise: a few ulps, or ``xnoise``
    (:func:`state_noise`, per state; the first ``len(xnoise)`` entries are compared)."""
    k = len(x) if xnoise is None else len(xnoise)
    a, b = np.asarray(x_after, dtype=float)[:k], np.asarray(x, dtype=float)[:k]
    noise = 8.0 * EPS * np.maximum(np.abs(a), np.abs(b))
    if xnoise is not None:
        noise = np.maximum(noise, np.abs(np.asarray(xnoise, dtype=float)))
    return bool(np.all(np.abs(a - b) <= noise))


class InconsistentModeError(RuntimeError):
    """No mode is consistent with the state after an event."""

    def __init__(self, message, t, involved):
        super().__init__(message)
        self.t = t
        self.involved = involved


def _rate(mode, t, x):
    """The mode's full-state rate at ``(t, x)``: compiled when the mode brings tapes and
    the compiled kernel is loaded (the stiff loop loads it, outside the solve time, before
    its first compiled segment)."""
    cm = getattr(mode, "compiled", None) if kernel_loaded() else None
    if cm is not None:
        return cm.rhs(t, x)
    return np.asarray(mode.rhs(t, x), dtype=float)


def _guard_terms(mode, g, t, x, n, rel, atol, xnoise, dt, f=None):
    """``(s, tol, ds/dt, tol_d)`` of one guard with ``s = direction * g``; ``f``: the
    mode's rate at ``(t, x)`` if known."""
    d = float(g.direction)
    if g.c is not None:
        c = np.asarray(g.c, dtype=float)
        xd = x[:n]
        s = d * (c @ xd + g.d)
        if mode.affine is not None:
            A, b = (np.asarray(v, dtype=float) for v in mode.affine)
            f = A @ xd + b
            tol_d = rel * (np.abs(c) @ (np.abs(A) @ np.abs(xd) + np.abs(b)))
        else:
            f = (_rate(mode, t, x) if f is None else f)[:n]
            tol_d = rel * (np.abs(c) @ np.abs(f))
        sd = d * (c @ f)
        xn = state_noise(xd) if xnoise is None else xnoise
        return s, guard_noise(c, g.d, xd, xn, sd, rel, dt), sd, tol_d
    # general guard: derivative by a central difference along the flow
    s = d * float(g.fun(t, x))
    f = _rate(mode, t, x) if f is None else f
    dt = 1e-7 * max(1.0, abs(t))
    gp = float(g.fun(t + dt, x + dt * f))
    gm = float(g.fun(t - dt, x - dt * f))
    sd = d * (gp - gm) / (2 * dt)
    return s, atol, sd, 1e-6 * (abs(gp) + abs(gm)) / (2 * dt)


def _affine_guards(mode):
    """The mode's guards stacked ``(C, |C|, d, direction, switch bits)`` when all are affine
    (None otherwise), kept on the mode object."""
    tab = getattr(mode, "_bg_affine_guards", False)
    if tab is False:
        gs = mode.guards
        tab = None
        if gs and all(g.c is not None for g in gs):
            C = np.array([np.asarray(g.c, dtype=float) for g in gs])
            tab = (C, np.abs(C), np.array([float(g.d) for g in gs]),
                   np.array([float(g.direction) for g in gs]),
                   np.array([1 << g.switch for g in gs], dtype=np.int64))
        try:
            object.__setattr__(mode, "_bg_affine_guards", tab)
        except (AttributeError, TypeError):
            pass
    return tab


def violators(mode, t, x, n, rel=REL_GUARD_TOL, atol=1e-10, xnoise=None, dt=0.0):
    """Bit mask of the switches whose guards in ``mode`` are violated at ``(t, x)``.

    ``xnoise`` (noise of each dynamic state, :func:`state_noise`; default
    from ``|x|``) and ``dt`` (time resolution) set the noise of affine guards
    (:func:`guard_noise`); ``atol`` is the absolute tolerance of guards
    without ``c``.
    """
    tab = _affine_guards(mode)
    if tab is not None:                 # every guard affine: all at once
        C, AC, D, sgn, bits = tab
        xd = np.asarray(x[:n], dtype=float)
        ax = np.abs(xd)
        if mode.affine is not None:
            A, b = (np.asarray(v, dtype=float) for v in mode.affine)
            f = A @ xd + b
            tol_d = rel * (AC @ (np.abs(A) @ ax + np.abs(b)))
        else:
            f = _rate(mode, t, x)[:n]
            tol_d = rel * (AC @ np.abs(f))
        s = sgn * (C @ xd + D)
        sd = sgn * (C @ f)
        xn = state_noise(xd) if xnoise is None else xnoise
        tol = rel * (AC @ ax + np.abs(D)) + AC @ np.abs(xn) + np.abs(sd) * dt
        hit = (s > tol) | ((s >= -tol) & (sd > tol_d))
        return int(np.bitwise_or.reduce(bits[hit])) if hit.any() else 0
    mask = 0
    f = None if mode.affine is not None or not mode.guards else _rate(mode, t, x)
    for g in mode.guards:
        s, tol, sd, tol_d = _guard_terms(mode, g, t, x, n, rel, atol, xnoise, dt, f)
        if s > tol or (s >= -tol and sd > tol_d):
            mask |= 1 << g.switch
    return mask


def _phase(get_mode, old, forced, auto_mask, t, x, n, state_for, rel, atol, xnoise, dt,
           jumps=None):
    """One phase of the search. ``jumps(key)``, when given, is True for a candidate
    entered with a jump: not admitted here, and the search goes on over every
    autonomous switch."""
    def check(key):
        return violators(get_mode(key), t, state_for(old, key), n, rel, atol, xnoise, dt)

    def admissible(key):
        v = check(key)
        return v == 0 and (jumps is None or key == old or not jumps(key))

    visited = {forced}
    key, involved = forced, 0
    for _ in range(64):
        v = check(key)
        if v == 0:
            if jumps is None or key == old or not jumps(key):
                return key, involved
            involved |= auto_mask          # entered with a jump: look for one without
            break
        v &= auto_mask
        involved |= v
        key ^= v
        if key in visited or v == 0:
            break
        visited.add(key)
    bits = [b for b in range(63) if (involved >> b) & 1]
    k = len(bits)
    if k == 0 or k > MAX_COMBO_BITS:
        return None, involved
    fsub = sum(1 << q for q, b in enumerate(bits) if (forced >> b) & 1)
    base = forced & ~involved
    for dist in range(1, k + 1):
        for sub in range(1 << k):
            if bin(sub ^ fsub).count("1") != dist:
                continue
            cand = base | sum(1 << b for q, b in enumerate(bits) if (sub >> q) & 1)
            if admissible(cand):
                return cand, involved
    return None, involved


def select_mode(get_mode, old, forced, auto_mask, t, x, n, *, reset=None,
                rel=REL_GUARD_TOL, atol=1e-10, xnoise=None, dt=0.0, memo=None,
                jump_noise=None):
    """Consistent key (bit mask) after an event.

    Parameters
    ----------
    get_mode : callable
        ``get_mode(mask) -> Mode`` (cached by the caller).
    old, forced : int
        Key before the event, and with what fired flipped.
    auto_mask : int
        Bits of the autonomous switches (the only ones selection may flip).
    t, x : float, ndarray
        Event time and full state (before any reset).
    n : int
        Number of dynamic states.
    reset : callable, optional
        ``reset(old, new, t, x) -> x`` on masks; enables phase 2.
    rel, atol, xnoise, dt : float, float, ndarray or None, float
        Guard noise: see :func:`violators`.
    jump_noise : ndarray, optional
        Per dynamic state, how far a reset may move it and still be no jump (default
        ``xnoise``): the engine's own criterion for recording a jump, so that what the
        selection admits as jump-free is what the engine then does not record.
    memo : dict, optional
        ``(old, forced) -> key`` selected at earlier events of the run. When ``forced``
        is not consistent, a remembered key that is consistent now is taken without the
        search: the same answer whenever the consistent key is unique (the kernel keeps
        the same kind of memory, four keys per mode).

    Returns
    -------
    int
        The selected key mask.

    Raises
    ------
    InconsistentModeError
    """
    x = np.asarray(x, dtype=float)

    if jump_noise is None:
        jump_noise = xnoise if xnoise is not None else state_noise(x[:n])

    def jumps(key):
        return not jump_free(reset(old, key, t, x), x, jump_noise)
    jumps = None if reset is None else jumps
    hint = None if memo is None else memo.get((old, forced))
    if hint is not None and hint != forced and \
            violators(get_mode(forced), t, x, n, rel, atol, xnoise, dt) != 0 and \
            violators(get_mode(hint), t, x, n, rel, atol, xnoise, dt) == 0 and \
            (jumps is None or hint == old or not jumps(hint)):
        return hint                 # (the search takes ``forced`` first when consistent)
    key, inv = _phase(get_mode, old, forced, auto_mask, t, x, n, lambda o, k: x, rel, atol,
                      xnoise, dt, jumps)
    if key is not None:
        if memo is not None:
            memo[(old, forced)] = key
        return key
    if reset is not None:
        def state_for(o, k):
            return x if k == o else reset(o, k, t, x)
        key, inv2 = _phase(get_mode, old, forced, auto_mask, t, x, n, state_for, rel, atol,
                           xnoise, dt)
        if key is not None:
            return key
        inv |= inv2
    raise InconsistentModeError(f"no consistent mode at t={t:.17g}", t, inv)
