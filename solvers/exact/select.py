"""Consistent mode selection for the exact engine (numba, packed ``F``/``I``).

Keys are int64 bit masks (bit ``i`` = switch ``i`` closed/conducting). The
algorithm mirrors :func:`solvers.selection.select_mode` (the Python
version used by the stiff engine); see that docstring for the rules, and
:mod:`solvers.exact.layout` for the table layout.
"""
from __future__ import annotations

from numba import njit

from .. import _linalg  # noqa: F401  (drops stale numba caches before any is loaded)

from .layout import (F_DT, F_REL, I_AUTO, I_FDA, I_FFL, I_FMF, I_FRF, I_FSA, I_FSG, I_GMAX, I_GS,
                     I_IBITS, I_IINFO, I_IMI, I_IRI, I_IVIS, I_LF, I_LI, I_LRI, I_M, I_N, I_N1,
                     I_NMODES, I_NRES, I_OGD, MEMO)

SEL_OK, SEL_NEED_MODE, SEL_NEED_RESET, SEL_INCONSISTENT = 0, 1, 2, 3
MAX_COMBO_BITS = 12
EPS = 2.220446049250313e-16


@njit(cache=True, inline="always")
def lookup_mode(I, key):
    """Index of ``key`` in the mode table, -1 if not derived yet."""
    base, li = I[I_IMI], I[I_LI]
    for i in range(I[I_NMODES]):
        if I[base + i * li] == key:
            return i
    return -1


@njit(cache=True, inline="always")
def lookup_reset(I, old, new):
    """Index of the reset map ``old -> new``, -1 if unknown."""
    base, lri = I[I_IRI], I[I_LRI]
    for i in range(I[I_NRES]):
        if I[base + lri * i] == old and I[base + lri * i + 1] == new:
            return i
    return -1


@njit(cache=True, inline="always")
def popcount(v):
    c = 0
    while v:
        v &= v - 1
        c += 1
    return c


@njit(cache=True, inline="always")
def violators(F, I, mi, x, first=False, only=-1):
    """Bit mask of the switches whose guards in mode ``mi`` are violated at ``F[x:]``
    (``first``: stop at the first violated one, only zero or not is then meant; ``only``:
    the guards of these switches alone).

    With ``s = dir * g``: violated when ``s > tol``, or ``|s| <= tol`` and
    ``ds/dt`` along the mode's flow exceeds its round-off tolerance. ``tol``
    is the scale-aware noise of :func:`solvers.selection.guard_noise` with the
    state noise at ``F[I_FSG:]`` (set at the event by the kernel). Leaves
    ``s``, ``ds/dt`` and the noise floor of each guard in ``F[I_FSA:]``,
    ``F[I_FDA:]``, ``F[I_FFL:]`` (the scan of the selected mode starts from them).
    The magnitude sums of ``tol`` are skipped for a guard clearly below ``-tol``
    (bounded with ``sum |c_i| max |x_i|``, see the code): the same decision.
    """
    n, n1, gs = I[I_N], I[I_N1], I[I_GS]
    rel, dt = F[F_REL], F[F_DT]
    sg, sa, da, fo = I[I_FSG], I[I_FSA], I[I_FDA], I[I_FFL]
    row = I[I_FMF] + mi * I[I_LF] + I[I_OGD]
    irow = I[I_IMI] + mi * I[I_LI]
    ng = I[irow + 1]
    xmax = 0.0
    for i in range(n):
        xmax = max(xmax, abs(F[x + i]))
    mask = 0
    for j in range(ng):
        if not (only >> I[irow + 3 + 2 * j]) & 1:
            continue
        b = row + j * gs
        d = float(I[irow + 2 + 2 * j])
        s = F[b + n]
        fl = 0.0
        sd = F[b + n1 + n]
        for i in range(n):
            s += F[b + i] * F[x + i]
            fl += F[b + 3 * n1 + i] * F[sg + i]
            sd += F[b + n1 + i] * F[x + i]
        s *= d
        sd *= d
        F[sa + j] = s
        F[da + j] = sd
        F[fo + j] = fl
        # sum |c_i||x_i| <= (sum |c_i|) max |x_i|: twice that bounds the rounding too
        if s < -(2.0 * rel * (F[b + 3 * n1 + n] + F[b + 5 * n1 + 1] * xmax) + fl
                 + dt * abs(sd)):
            continue                            # below -tol: not violated
        ta = F[b + 3 * n1 + n]
        tol_d = F[b + 4 * n1 + n]
        for i in range(n):
            ta += F[b + 3 * n1 + i] * abs(F[x + i])
            tol_d += F[b + 4 * n1 + i] * abs(F[x + i])
        tol = rel * ta + fl + dt * abs(sd)
        if s > tol or (s >= -tol and sd > rel * tol_d):
            mask |= 1 << I[irow + 3 + 2 * j]
            if first:
                return mask
    return mask


@njit(cache=True, inline="always")
def apply_reset(F, I, ri, x, out):
    """``F[out:] = R F[x:] + r`` of reset ``ri``; True if the state changed beyond its
    noise (a few ulps, or the state noise at ``F[I_FSG:]`` set at the event): a reset
    that only recomputes a constraint on a state carrying round-off is no jump.

    Only the rows listed in the reset's int entry are computed; the others
    are ``x_i -> x_i`` (what the dense product gives for a finite state).
    """
    n = I[I_N]
    N = n + I[I_M]
    base = I[I_FRF] + ri * (N * N + N)
    rb = I[I_IRI] + ri * I[I_LRI]
    sg = I[I_FSG]
    for i in range(N):
        F[out + i] = F[x + i]
    changed = False
    for q in range(I[rb + 3]):
        i = I[rb + 4 + q]
        s = F[base + N * N + i]
        for k in range(N):
            s += F[base + i * N + k] * F[x + k]
        F[out + i] = s
        tol = 8.0 * EPS * max(abs(s), abs(F[x + i]))
        if i < n:
            tol = max(tol, F[sg + i])
        changed = changed or abs(s - F[x + i]) > tol
    return changed


@njit(cache=True, inline="always")
def memo_get(I, old_mi, forced):
    """The key last selected after an event from mode ``old_mi`` forcing ``forced``, or -1."""
    if old_mi < 0:
        return -1
    base = I[I_IMI] + old_mi * I[I_LI] + 4 + 2 * I[I_GMAX]
    for q in range(MEMO):
        if I[base + 2 * q] == forced + 1:
            return I[base + 2 * q + 1]
    return -1


@njit(cache=True, inline="always")
def memo_put(I, old_mi, forced, key):
    """Remember ``forced -> key`` for mode ``old_mi`` (in the first free or the oldest pair)."""
    if old_mi < 0:
        return
    base = I[I_IMI] + old_mi * I[I_LI] + 4 + 2 * I[I_GMAX]
    q = 0
    while q < MEMO - 1 and I[base + 2 * q] != 0 and I[base + 2 * q] != forced + 1:
        q += 1
    for r in range(q, 0, -1):              # most recent first
        I[base + 2 * r] = I[base + 2 * r - 2]
        I[base + 2 * r + 1] = I[base + 2 * r - 1]
    I[base] = forced + 1
    I[base + 1] = key


@njit(cache=True, inline="always")
def select(F, I, old_key, forced, x, xc, two_phase, old_mi=-1):
    """Consistent key after an event at state ``F[x:]``, or a request for Python.

    Phase 1 judges candidates on the state at the event; phase 2 (only
    when resets exist) on the state each would get after its reset (into
    scratch ``F[xc:]``). Within a phase: flip every violated switch and
    repeat; on a cycle, try the combinations of the switches involved,
    fewest flips from ``forced`` first. Only leaf functions are called
    (cheap for numba's reference counting).

    Returns a ``SEL_*`` code; ``info[0]`` is the key (OK / need mode),
    ``info[0:2]`` the transition (need reset), ``info[2]`` the switches
    involved (inconsistent).
    """
    info, vis, bits = I[I_IINFO], I[I_IVIS], I[I_IBITS]
    auto_mask = I[I_AUTO]
    inv_all = 0
    # the key selected the last time this mode met this event, if it is consistent now and
    # forced is not: the same answer as the search below whenever the consistent key is unique
    hint = memo_get(I, old_mi, forced)
    if hint >= 0 and hint != forced:
        # the search takes forced first when consistent: the guard of a switch the hint
        # flips is the one forced violates, as a rule (checked first, then the others)
        mf = lookup_mode(I, forced)
        if mf >= 0 and (violators(F, I, mf, x, True, hint ^ forced) != 0 or
                        violators(F, I, mf, x, True) != 0):
            mi = lookup_mode(I, hint)
            if mi >= 0 and violators(F, I, mi, x, True) == 0:
                ok = True
                if two_phase and hint != old_key:   # entered without a jump, as in phase 1
                    ri = lookup_reset(I, old_key, hint)
                    ok = ri >= 0 and (I[I[I_IRI] + I[I_LRI] * ri + 2] != 0 or
                                      not apply_reset(F, I, ri, x, xc))
                if ok:
                    I[info] = hint
                    return SEL_OK
    for phase in range(1, 3 if two_phase else 2):
        nv = 1
        I[vis] = forced
        key = forced
        involved = 0
        combos = False
        k = 0
        fsub = 0
        base = 0
        dist = 1
        sub = -1
        it = 0
        while True:
            mi = lookup_mode(I, key)
            if mi < 0:
                I[info] = key
                return SEL_NEED_MODE
            # the candidate's reset: phase 1 admits a mode entered without a jump only,
            # phase 2 judges a mode on the state its jump gives
            xs = x
            jump = False
            if two_phase and key != old_key:
                ri = lookup_reset(I, old_key, key)
                if ri < 0:
                    I[info] = old_key
                    I[info + 1] = key
                    return SEL_NEED_RESET
                if I[I[I_IRI] + I[I_LRI] * ri + 2] == 0:
                    jump = apply_reset(F, I, ri, x, xc)
                    if phase == 2:
                        xs = xc
            v = violators(F, I, mi, xs)
            if v == 0 and (phase == 2 or not jump):
                I[info] = key
                if phase == 1:
                    memo_put(I, old_mi, forced, key)
                return SEL_OK
            if not combos:
                if v == 0:                      # entered with a jump: search all for one
                    involved |= auto_mask
                    seen = True
                else:
                    v &= auto_mask
                    involved |= v
                    key = key ^ v
                    it += 1
                    seen = v == 0 or it >= 64
                    for q in range(nv):
                        if I[vis + q] == key:
                            seen = True
                if not seen:
                    I[vis + nv] = key
                    nv += 1
                    continue
                # the flips cycle: combinations of the switches involved
                k = popcount(involved)
                if k == 0 or k > MAX_COMBO_BITS:
                    break
                q = 0
                for b in range(63):
                    if (involved >> b) & 1:
                        I[bits + q] = b
                        q += 1
                fsub = 0
                for q in range(k):
                    if (forced >> I[bits + q]) & 1:
                        fsub |= 1 << q
                base = forced & ~involved
                combos = True
            # next combination at the current Hamming distance from the forced key
            found = False
            while dist <= k:
                sub += 1
                if sub >= (1 << k):
                    dist += 1
                    sub = -1
                    continue
                if popcount(sub ^ fsub) == dist:
                    found = True
                    break
            if not found:
                break
            key = base
            for q in range(k):
                if (sub >> q) & 1:
                    key |= 1 << I[bits + q]
        inv_all |= involved
    I[info + 2] = inv_all
    return SEL_INCONSISTENT
