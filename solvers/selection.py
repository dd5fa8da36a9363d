"""Consistent mode selection after an event (Python version, any guards).

Rules (shared with the compiled version in :mod:`solvers._kernel_select`):

1. Start from the *forced* key: the key before the event with what fired
   flipped (the guard's switch, or the controlled switches a schedule edge
   sets).
2. In the candidate mode evaluate every guard at ``(t, x)``. With
   ``s = direction * g``, the guard is violated when ``s > tol``, or when
   ``|s| <= tol`` (a tie) and ``ds/dt > 0`` along the candidate's own
   flow (exact for affine guards: ``c @ (A x + b)``). Flip every violated
   switch and repeat.
3. If the flips cycle back to a key already tried, try the combinations
   of all the switches involved, fewest flips from the forced key first.
4. Phase 1 judges candidates on the state at the event. Only if no mode is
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

__all__ = ["InconsistentModeError", "violators", "select_mode"]

MAX_COMBO_BITS = 12
REL_GUARD_TOL = 1e-10


class InconsistentModeError(RuntimeError):
    """No mode is consistent with the state after an event."""

    def __init__(self, message, t, involved):
        super().__init__(message)
        self.t = t
        self.involved = involved


def _guard_terms(mode, g, t, x, n, rel, atol):
    """``(s, tol, ds/dt, tol_d)`` of one guard with ``s = direction * g``."""
    d = float(g.direction)
    if g.c is not None:
        c = np.asarray(g.c, dtype=float)
        xd = x[:n]
        s = d * (c @ xd + g.d)
        tol = rel * (np.abs(c) @ np.abs(xd) + abs(g.d)) + atol * np.abs(c).sum()
        if mode.affine is not None:
            A, b = (np.asarray(v, dtype=float) for v in mode.affine)
            f = A @ xd + b
            tol_d = rel * (np.abs(c) @ (np.abs(A) @ np.abs(xd) + np.abs(b)))
        else:
            f = np.asarray(mode.rhs(t, x), dtype=float)[:n]
            tol_d = rel * (np.abs(c) @ np.abs(f))
        return s, tol, d * (c @ f), tol_d
    # general guard: derivative by a central difference along the flow
    s = d * float(g.fun(t, x))
    f = np.asarray(mode.rhs(t, x), dtype=float)
    dt = 1e-7 * max(1.0, abs(t))
    gp = float(g.fun(t + dt, x + dt * f))
    gm = float(g.fun(t - dt, x - dt * f))
    sd = d * (gp - gm) / (2 * dt)
    return s, atol, sd, 1e-6 * (abs(gp) + abs(gm)) / (2 * dt)


def violators(mode, t, x, n, rel=REL_GUARD_TOL, atol=1e-10):
    """Bit mask of the switches whose guards in ``mode`` are violated at ``(t, x)``."""
    mask = 0
    for g in mode.guards:
        s, tol, sd, tol_d = _guard_terms(mode, g, t, x, n, rel, atol)
        if s > tol or (s >= -tol and sd > tol_d):
            mask |= 1 << g.switch
    return mask


def _phase(get_mode, old, forced, auto_mask, t, x, n, state_for, rel, atol):
    def check(key):
        return violators(get_mode(key), t, state_for(old, key), n, rel, atol)

    visited = {forced}
    key, involved = forced, 0
    for _ in range(64):
        v = check(key)
        if v == 0:
            return key, involved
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
            if check(cand) == 0:
                return cand, involved
    return None, involved


def select_mode(get_mode, old, forced, auto_mask, t, x, n, *, reset=None,
                rel=REL_GUARD_TOL, atol=1e-10):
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

    Returns
    -------
    int
        The selected key mask.

    Raises
    ------
    InconsistentModeError
    """
    x = np.asarray(x, dtype=float)
    key, inv = _phase(get_mode, old, forced, auto_mask, t, x, n, lambda o, k: x, rel, atol)
    if key is not None:
        return key
    if reset is not None:
        def state_for(o, k):
            return x if k == o else reset(o, k, t, x)
        key, inv2 = _phase(get_mode, old, forced, auto_mask, t, x, n, state_for, rel, atol)
        if key is not None:
            return key
        inv |= inv2
    raise InconsistentModeError(f"no consistent mode at t={t:.17g}", t, inv)
