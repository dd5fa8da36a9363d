"""Guard-crossing search on the closed-form affine solution (numba, packed ``F``/``I``).

Within an interval of length ``h`` the augmented state is
``y(tau) = expm(M tau) y0``. Each guard ``s_j(tau) = dir_j * G0_j . y(tau)``
is sampled at ``nsub`` equal sub-steps (a power of two, enough for a
quarter of the fastest oscillation per sub-step) with its exact derivative
``dir_j * G1_j . y``. A crossing is a sample above the threshold, or an
interior maximum (derivative + then -) above it: this catches a guard that
goes up through 0 and back within one sub-step. Roots and extrema are
refined by safeguarded Newton/bisection (``rtsafe``) on ``y(tau)``
evaluated exactly (``expmv`` from the sub-step start) to a few ulps of t.

Sub-steps use the cached ``expm(M h/nsub)`` when the interval starts at a
schedule edge (cache row ``crow >= 0``), else ``expmv``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .layout import (F_DT, F_PVA, F_REL, I_CPE, I_CPG, I_CPH, I_CPS, I_FCF, I_FDA, I_FFL, I_FMF,
                     I_FPC, I_FPV, I_FRESH, I_FSA, I_FSG, I_FTH, I_FW1, I_FW2, I_FY0, I_FYA, I_FYB,
                     I_FYBUF, I_GS, I_ICI, I_ICNT, I_IMI, I_LC, I_LCI, I_LF, I_LI, I_M, I_N, I_N1,
                     I_NB, I_NEXPM, I_NSUBMIN, I_NW, I_OAL, I_OG, I_OGD, I_OM, I_ONM, I_OOM, I_ORK,
                     I_PVK, I_S, I_STATS, I_FX, I_OLAM, I_CBULK, I_CBN)
from .kmath import copyv, expmv, mvinc, newton_or_bisect, rdot
from .stats import flush_slot
from .step import flush_energy_slot
from .roots import THETA_POLY, crossing_poly, guard_poly, taylor_vectors
from .._linalg import expm2_inc_nb, expm2_nb, expm_nb

EPS = 2.220446049250313e-16
MAX_SUB = 1024


@njit(cache=True, inline="always")
def nsub_for(F, I, mi, h):
    """Sub-steps for scanning ``h`` in mode ``mi``.

    One sub-step when ``M`` has at most 2 nonzero rows and a real spectrum.
    Then ``s'(tau) = d G0 exp(M tau) (M y0)`` with ``M y0`` in ``range(M)``,
    an invariant subspace of dimension ``r = rank(M) <= 2`` (a state whose
    row of ``A`` and entry of ``b`` are zero is a constant of the mode and
    adds nothing). With real exponents ``s'`` is then ``a e^(l1 t)``,
    ``a e^(l1 t) + b e^(l2 t)`` or ``(a + b t) e^(l1 t)``: each has at most one
    real zero unless it vanishes identically (``e^((l1 - l2) t) = -b/a`` is
    monotone). So ``s`` is monotone or has one extremum, and the end value
    with the end-derivative test finds every crossing (also a double one).
    This covers any ``n`` with at most 2 states that move (the ``n + 1 <= 3``
    case, or a flywheel whose speed is imposed beside an RL-C pair).
    Otherwise ``NSUBMIN``, doubled until each sub-step covers at most a
    quarter period of the fastest oscillation.
    """
    mb = I[I_FMF] + mi * I[I_LF]
    om = F[mb + I[I_OOM]]
    if om == 0.0 and F[mb + I[I_ORK]] <= 2.0:
        return 1
    nsub = I[I_NSUBMIN]
    need = h * om / (0.5 * math.pi)
    while nsub < need and nsub < MAX_SUB:
        nsub *= 2
    return nsub


@njit(cache=True, inline="always")
def cache_lookup(F, I, mi, h, nsub, tscale):
    """F offset of the cache row of ``(mi, h, nsub)``, -1 if absent (a leaf).
    ``h`` matches to a few ulps of ``t`` (PWM lengths jitter by rounding)."""
    ci = I[I_ICI] + mi * I[I_LCI]
    tol = 16.0 * EPS * tscale
    for s in range(I[ci]):
        crow = I[I_FCF] + (mi * I[I_S] + s) * I[I_LC]
        if abs(F[crow] - h) <= tol and I[ci + 2 + s] == nsub:
            return crow
    return -1


@njit(cache=True)
def cache_fill(F, I, mi, h, nsub):
    """Compute and cache the propagators of ``(mi, h)``; returns the cache row.

    The row holds ``h``, ``expm(M h/nsub)`` (+CPS), ``expm(M h)`` (+CPH),
    ``expm(G h/nsub)`` (+CPG, with the stored, alpha-scaled ``G``) and the
    energy rows of ``expm(G h)`` (+CPE, unscaled, stored by column); slots are reused
    round-robin. Pade exponentials (allocating), once per (mode, interval
    length); ``expm(. h)`` is not the ``nsub``-th power of ``expm(. h/nsub)``
    by plain squaring (that amplifies the rounding of slow modes).
    """
    n1, nw, nb, m, S = I[I_N1], I[I_NW], I[I_NB], I[I_M], I[I_S]
    mb = I[I_FMF] + mi * I[I_LF]
    ci = I[I_ICI] + mi * I[I_LCI]
    s = I[ci + 1]
    crow = I[I_FCF] + (mi * S + s) * I[I_LC]
    if I[ci] == S:                             # the slot is reused: its sums first
        flush_energy_slot(F, I, crow, I[I_FX])
        if I[I_STATS] == 1:
            flush_slot(F, I, mi, crow)
    F[crow] = h
    alpha = F[mb + I[I_OAL]]
    lq = 0
    while (1 << lq) < nsub:
        lq += 1
    A = np.empty((n1, n1))
    for i in range(n1 * n1):
        A[i // n1, i % n1] = F[mb + I[I_OM] + i]
    if (1 << lq) == nsub:                      # one Pade approximant for both
        Sa, fa, Sb, fb = expm2_inc_nb(A, h / nsub, lq)
    else:
        Sa, fa, _, _ = expm2_inc_nb(A, h / nsub, 0)
        Sb, fb, _, _ = expm2_inc_nb(A, h, 0)
    I[I_NEXPM] += 1
    for i in range(n1):
        F[crow + I[I_CPS] + n1 * n1 + i] = fa[i]
        F[crow + I[I_CPH] + n1 * n1 + i] = fb[i]
        for k in range(n1):
            F[crow + I[I_CPS] + i * n1 + k] = Sa[i, k]
            F[crow + I[I_CPH] + i * n1 + k] = Sb[i, k]
    if m > 0:
        G = np.empty((nb, nb))
        for i in range(nb * nb):
            G[i // nb, i % nb] = F[mb + I[I_OG] + i]
        if (1 << lq) == nsub:
            P, Q = expm2_nb(G, h / nsub, lq)
        else:
            P, Q = expm_nb(G, h / nsub), expm_nb(G, h)
        I[I_NEXPM] += 1
        for i in range(nb):
            for k in range(nb):
                F[crow + I[I_CPG] + i * nb + k] = P[i, k]
        for r in range(m):
            for p in range(nw):
                F[crow + I[I_CPE] + p * m + r] = Q[nw + r, p] / alpha
    I[ci + 2 + s] = nsub
    lam, om = F[mb + I[I_OLAM]], F[mb + I[I_OOM]]
    F[crow + I[I_CBULK]] = 1.0 if (lam * h <= 2.0 and om * h <= 0.5 * math.pi) else 0.0
    F[crow + I[I_CBN]] = 0.0
    I[ci + 1] = (s + 1) % S
    if I[ci] < S:
        I[ci] += 1
    return crow


@njit(cache=True, inline="always")
def rtsafe(F, I, ma, nrm, ya, a, lo, hi, flo, fhi, r0, r1, rabs, sgn, target, tol_t):
    """Root of ``f = sgn * F[r0:] . y(tau) - target`` with ``f(lo) <= 0 < f(hi)``;
    ``f' = sgn * F[r1:] . y``, ``y(tau) = exp(M (tau - a)) F[ya:]`` (``M`` at ``ma``).

    Newton inside the bracket, bisection otherwise, regula falsi to start.
    Stops when the bracket or the Newton step is below ``tol_t`` or ``|f|``
    is at its rounding level (``F[rabs:]`` bounds the term magnitudes).
    Returns ``tau``; ``F[ybuf:]`` holds ``y(tau)``.
    """
    n1, ybuf, w1, w2 = I[I_N1], I[I_FYBUF], I[I_FW1], I[I_FW2]
    tau = lo - flo * (hi - lo) / (fhi - flo)
    if not (lo < tau < hi):
        tau = 0.5 * (lo + hi)
    # rounding level of f: the term magnitudes at the sub-step start
    noise = 0.0
    for k in range(n1):
        noise += F[rabs + k] * abs(F[ya + k])
    noise *= 8.0 * EPS
    for _ in range(200):
        expmv(F, ma, n1, nrm, tau - a, ya, ybuf, w1, w2)
        I[I_NEXPM] += 1
        f = sgn * rdot(F, r0, ybuf, n1) - target
        fp = sgn * rdot(F, r1, ybuf, n1)
        tau, lo, hi, done = newton_or_bisect(tau, f, fp, lo, hi, noise, tol_t)
        if done:
            break
    return tau


@njit(cache=True)
def _dip_by_values(F, I, ma, nrm, ya, a, hi, gb, d, theta, tol_t):
    """A time in ``(a, hi)`` where the guard is below ``theta``, halving the distance
    from ``a`` (the guard leaves ``a`` downwards and has at most one minimum), and its
    value; ``(-1, 0)`` if none above the time resolution."""
    n1, ybuf = I[I_N1], I[I_FYBUF]
    step = hi - a
    for _ in range(64):
        step *= 0.5
        if step <= tol_t:
            break
        expmv(F, ma, n1, nrm, step, ya, ybuf, I[I_FW1], I[I_FW2])
        I[I_NEXPM] += 1
        s = d * rdot(F, gb, ybuf, n1)
        if s < theta:
            return a + step, s
    return -1.0, 0.0


@njit(cache=True)
def _crossing_in(F, I, ma, nrm, a, b, sa, da, sb, db, thr, theta, gb, d, tol_t):
    """First time in ``[a, b]`` where the guard with rows at ``F[gb:]`` reaches
    ``theta`` on a rise above ``thr``, or -1. ``y(a)`` is at ``F[I[I_FYA]:]``."""
    n1, ya, ybuf = I[I_N1], I[I_FYA], I[I_FYBUF]
    hi = -1.0
    shi = 0.0
    if sb > thr:
        hi = b
        shi = sb
    elif da > 0.0 and db < 0.0:
        # interior maximum: root of -s'
        tm = rtsafe(F, I, ma, nrm, ya, a, a, b, -da, -db, gb + n1, gb + 2 * n1, gb + 4 * n1,
                    -d, 0.0, tol_t)
        sm = d * rdot(F, gb, ybuf, n1)
        if sm > thr:
            hi = tm
            shi = sm
    if hi < 0.0:
        return -1.0
    lo = a
    slo = sa
    if slo >= theta or da < 0.0:
        if slo >= theta and da > 0.0:
            return a                  # already rising from theta: leaves now
        # dips first: the crossing is after the minimum (also from just below theta:
        # a start within rounding of theta must not end the root's bracket at a)
        expmv(F, ma, n1, nrm, hi - a, ya, ybuf, I[I_FW1], I[I_FW2])
        dh = d * rdot(F, gb + n1, ybuf, n1)
        tm = -1.0
        if dh > 0.0:
            tm = rtsafe(F, I, ma, nrm, ya, a, a, hi, da, dh, gb + n1, gb + 2 * n1, gb + 4 * n1,
                        d, 0.0, tol_t)
            sm = d * rdot(F, gb, ybuf, n1)
            if sm < theta:
                lo = tm
                slo = sm
        if lo == a and da < 0.0:
            # it falls from the start yet ends above: it dipped. A stiff guard's rate can
            # be below its own rounding once the fast part has decayed (the rate at the
            # end, and its root, are then noise): find the dip by the values themselves
            tq, sq = _dip_by_values(F, I, ma, nrm, ya, a, hi, gb, d, theta, tol_t)
            if tq >= 0.0:
                lo = tq
                slo = sq
        if lo == a and slo >= theta:
            return tm if tm >= 0.0 else a
    return rtsafe(F, I, ma, nrm, ya, a, lo, hi, slo - theta, shi - theta, gb, gb + n1,
                  gb + 3 * n1, d, theta, tol_t)


@njit(cache=True, inline="always")
def scan(F, I, mi, h, tabs, crow, nsub):
    """Earliest guard crossing of mode ``mi`` within ``(0, h]`` from ``y0``.

    Returns ``(j, tau)``, ``j = -1`` if none; on a crossing ``I[icnt]`` holds
    the sub-step index, and ``I[I_PVK] > 0`` if the Taylor vectors of that
    sub-step (start ``F[F_PVA]``) are at ``F[I_FPV:]``. Guards constant in
    the mode (``G1 = 0``) are checked at the start only; right after the
    mode's selection (``I[I_FRESH]``) the start values come from it.
    """
    n, n1, gs = I[I_N], I[I_N1], I[I_GS]
    rel, dt = F[F_REL], F[F_DT]
    y0, ya, yb = I[I_FY0], I[I_FYA], I[I_FYB]
    w1, w2 = I[I_FW1], I[I_FW2]
    th, sa, da, fl, sg, pc = I[I_FTH], I[I_FSA], I[I_FDA], I[I_FFL], I[I_FSG], I[I_FPC]
    mb = I[I_FMF] + mi * I[I_LF]
    ma = mb + I[I_OM]
    nrm = F[mb + I[I_ONM]]
    irow = I[I_IMI] + mi * I[I_LI]
    ng = I[irow + 1]
    copyv(F, y0, ya, n1)
    tol_t = 2.0 * EPS * (abs(tabs) + h)
    I[I_PVK] = 0
    pv = I[I_FPV]
    moving = False
    fresh = I[I_FRESH] == 1
    for j in range(ng):
        gb = mb + I[I_OGD] + j * gs
        moving = moving or F[gb + 5 * n1] != 0.0
        if fresh:                   # values and noise from the selection: not violated
            F[th + j] = max(F[sa + j], 0.0)
            continue
        d = float(I[irow + 2 + 2 * j])
        F[sa + j] = d * rdot(F, gb, ya, n1)
        F[da + j] = d * rdot(F, gb + n1, ya, n1)
        tol = 0.0
        for i in range(n1):
            tol += F[gb + 3 * n1 + i] * abs(F[ya + i])
        f = 0.0
        for i in range(n):
            f += F[gb + 3 * n1 + i] * F[sg + i]
        F[fl + j] = f                           # noise of the guard from the state's noise
        tol = rel * tol + F[fl + j] + dt * abs(F[da + j])
        if F[sa + j] > tol:
            # violated at the start (after a reset): fires now
            I[I[I_ICNT]] = 0
            return j, 0.0
        F[th + j] = max(F[sa + j], 0.0)
    if not moving:
        return -1, 0.0
    hs = h / nsub
    for q in range(nsub):
        a = q * hs
        b = h if q == nsub - 1 else (q + 1) * hs
        if crow >= 0:
            mvinc(F, crow + I[I_CPS], n1, ya, yb)
        else:
            expmv(F, ma, n1, nrm, b - a, ya, yb, w1, w2)
        jbest = -1
        tbest = 0.0
        for j in range(ng):
            gb = mb + I[I_OGD] + j * gs
            if F[gb + 5 * n1] == 0.0:
                continue                        # constant in this mode
            d = float(I[irow + 2 + 2 * j])
            sb = d * rdot(F, gb, yb, n1)
            db = d * rdot(F, gb + n1, yb, n1)
            rises = F[da + j] > 0.0 and db < 0.0
            tol = 0.0
            if sb > F[th + j] or rises:         # else sb > th + tol fails for any tol >= 0
                for i in range(n1):
                    tol += F[gb + 3 * n1 + i] * max(abs(F[ya + i]), abs(F[yb + i]))
                tol = rel * tol + F[fl + j]
            if sb > F[th + j] + tol or rises:
                x = nrm * (b - a)
                if x <= THETA_POLY:             # Newton on the Taylor polynomial
                    if I[I_PVK] == 0 or F[F_PVA] != a:
                        I[I_PVK] = taylor_vectors(F, I, ma, ya, x, pv)
                        F[F_PVA] = a
                    K = guard_poly(F, I, gb, d, I[I_PVK], pv, pc)
                    tau = crossing_poly(F, I, pc, K, a, b, F[sa + j], F[da + j], sb, db,
                                        F[th + j] + tol, F[th + j], gb, ya, tol_t)
                else:
                    tau = _crossing_in(F, I, ma, nrm, a, b, F[sa + j], F[da + j], sb, db,
                                       F[th + j] + tol, F[th + j], gb, d, tol_t)
                if tau >= 0.0 and (jbest < 0 or tau < tbest):
                    jbest = j
                    tbest = tau
            F[sa + j] = sb
            F[da + j] = db
        if jbest >= 0:
            I[I[I_ICNT]] = q
            return jbest, tbest
        copyv(F, yb, ya, n1)
    return -1, 0.0
