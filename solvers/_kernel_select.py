"""Consistent mode selection for the exact engine (numba).

Keys are int64 bit masks (bit ``i`` = switch ``i`` closed/conducting).
The mode table ``MT`` holds, per derived mode, the guard rows over
``y = [x_dyn, 1]``: ``G0 = [c, d]`` (value), ``G1 = G0 M`` (d/dt) and their
magnitude rows used for the round-off tolerances. The algorithm mirrors
:func:`solvers.selection.select_mode` (the Python version used by the
stiff engine): see that docstring for the rules.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ._linalg import copy1

# selection outcomes
SEL_OK = 0
SEL_NEED_MODE = 1
SEL_NEED_RESET = 2
SEL_INCONSISTENT = 3
MAX_COMBO_BITS = 12


@njit(cache=True)
def lookup_mode(mode_key, n_modes, key):
    """Index of ``key`` in the derived-mode table, -1 if not derived yet."""
    for i in range(n_modes):
        if mode_key[i] == key:
            return i
    return -1


@njit(cache=True)
def lookup_reset(r_old, r_new, n_res, old, new):
    """Index of the reset map for the transition ``old -> new``, -1 if unknown."""
    for i in range(n_res):
        if r_old[i] == old and r_new[i] == new:
            return i
    return -1


@njit(cache=True)
def popcount(v):
    c = 0
    while v:
        v &= v - 1
        c += 1
    return c


@njit(cache=True)
def violators(mi, x, n, MT, rel, atol):
    """Bit mask of the switches whose guards in mode ``mi`` are violated at ``x``.

    A guard with direction ``dir`` is violated when ``s = dir * g > tol``,
    or when ``|s| <= tol`` and ``ds/dt`` along the mode's flow is > its
    own round-off tolerance (the tie-break).
    """
    (mode_key, mode_M, mode_G, mode_om, mode_ng, g_G0, g_G1, g_G2,
     g_A0, g_A1, g_cs, g_dir, g_sw) = MT
    mask = 0
    for j in range(mode_ng[mi]):
        d = float(g_dir[mi, j])
        s = g_G0[mi, j, n]
        tol = g_A0[mi, j, n]
        for i in range(n):
            s += g_G0[mi, j, i] * x[i]
            tol += g_A0[mi, j, i] * abs(x[i])
        s *= d
        tol = rel * tol + atol * g_cs[mi, j]
        bit = np.int64(1) << g_sw[mi, j]
        if s > tol:
            mask |= bit
        elif s >= -tol:
            sd = g_G1[mi, j, n]
            tol_d = g_A1[mi, j, n]
            for i in range(n):
                sd += g_G1[mi, j, i] * x[i]
                tol_d += g_A1[mi, j, i] * abs(x[i])
            if d * sd > rel * tol_d:
                mask |= bit
    return mask


@njit(cache=True)
def _state_for(phase, old_key, key, x, RT, n_res, out):
    """Candidate state: x itself (phase 1) or x after the reset old->key (phase 2).

    Returns the reset index used (-1 identity), or -2 when the map is unknown.
    """
    r_old, r_new, r_id, r_R, r_r = RT
    N = x.shape[0]
    copy1(out, x, N, 0, 0)
    if phase == 1 or key == old_key:
        return -1
    ri = lookup_reset(r_old, r_new, n_res, old_key, key)
    if ri < 0:
        return -2
    if r_id[ri] == 1:
        return -1
    for i in range(N):
        s = r_r[ri, i]
        for k in range(N):
            s += r_R[ri, i, k] * x[k]
        out[i] = s
    return ri


@njit(cache=True)
def _check(phase, old_key, key, x, n, MT, RT, n_modes, n_res, rel, atol, xc, info):
    """Violator mask of ``key`` or a negative need-code (with ``info`` filled)."""
    mi = lookup_mode(MT[0], n_modes, key)
    if mi < 0:
        info[0] = key
        return -SEL_NEED_MODE
    if _state_for(phase, old_key, key, x, RT, n_res, xc) == -2:
        info[0] = old_key
        info[1] = key
        return -SEL_NEED_RESET
    return violators(mi, xc, n, MT, rel, atol)


@njit(cache=True)
def _select_phase(phase, old_key, forced, x, n, MT, RT, n_modes, n_res, auto_mask,
                  rel, atol, info):
    xc = np.empty(x.shape[0])
    visited = np.empty(65, dtype=np.int64)
    nv = 1
    visited[0] = forced
    key = forced
    involved = 0
    for _ in range(64):
        v = _check(phase, old_key, key, x, n, MT, RT, n_modes, n_res, rel, atol, xc, info)
        if v < 0:
            return -v
        if v == 0:
            info[0] = key
            return SEL_OK
        v &= auto_mask
        involved |= v
        key = key ^ v
        seen = False
        for q in range(nv):
            if visited[q] == key:
                seen = True
        if seen or v == 0:
            break
        visited[nv] = key
        nv += 1
    # the flip iteration cycles: try the combinations of the switches involved,
    # closest to the forced key first
    k = popcount(involved)
    info[2] = involved
    if k == 0 or k > MAX_COMBO_BITS:
        return SEL_INCONSISTENT
    bits = np.empty(k, dtype=np.int64)
    q = 0
    for b in range(63):
        if (involved >> b) & 1:
            bits[q] = b
            q += 1
    fsub = 0
    for q in range(k):
        if (forced >> bits[q]) & 1:
            fsub |= 1 << q
    base = forced & ~involved
    for dist in range(1, k + 1):
        for sub in range(1 << k):
            if popcount(sub ^ fsub) != dist:
                continue
            cand = base
            for q in range(k):
                if (sub >> q) & 1:
                    cand |= np.int64(1) << bits[q]
            v = _check(phase, old_key, cand, x, n, MT, RT, n_modes, n_res, rel, atol, xc, info)
            if v < 0:
                return -v
            if v == 0:
                info[0] = cand
                return SEL_OK
    info[2] = involved
    return SEL_INCONSISTENT


@njit(cache=True)
def select(old_key, forced, x, n, MT, RT, n_modes, n_res, auto_mask, two_phase,
           rel, atol, info):
    """Consistent key after an event, or a request for Python.

    Phase 1 judges candidates on the state at the event; phase 2 (only
    when resets exist) on the state each candidate would get after its
    reset. Returns an ``SEL_*`` code; ``info[0]`` is the key (OK / need
    mode), ``info[0:2]`` the transition (need reset), ``info[2]`` the
    switches involved (inconsistent).
    """
    inv = 0
    code = SEL_INCONSISTENT
    for phase in range(1, 3 if two_phase else 2):
        code = _select_phase(phase, old_key, forced, x, n, MT, RT, n_modes, n_res,
                             auto_mask, rel, atol, info)
        if code != SEL_INCONSISTENT:
            return code
        inv |= info[2]
    info[2] = inv
    return code
