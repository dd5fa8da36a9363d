"""Guard-crossing search on the closed-form affine solution (numba).

Within an interval of length ``h`` the augmented state is
``y(tau) = expm(M tau) y0``. Each guard ``s_j(tau) = dir_j * G0_j . y(tau)``
is sampled at ``nsub`` equal sub-steps (``nsub`` a power of two, enough
for a quarter of the fastest oscillation per sub-step) together with its
exact derivative ``dir_j * G1_j . y``. A crossing is either a sample above
the threshold or an interior maximum (derivative + then -) that exceeds
it: the latter catches a guard that goes up through 0 and back within one
sub-step. Roots and extrema are refined by safeguarded Newton/bisection
(``rtsafe``) on ``y(tau)`` evaluated exactly, to a few ulps of ``t``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._linalg import copy1, copy2, expm_nb, matmul_nb

EPS = 2.220446049250313e-16
MAX_SUB = 1024


@njit(cache=True)
def _dot(a, y):
    s = 0.0
    for i in range(y.shape[0]):
        s += a[i] * y[i]
    return s


@njit(cache=True)
def eval_y(M, ya, dt, out):
    """out = expm(M dt) @ ya."""
    n1 = ya.shape[0]
    if dt == 0.0:
        copy1(out, ya, n1, 0, 0)
        return out
    P = expm_nb(M, dt)
    for i in range(n1):
        s = 0.0
        for k in range(n1):
            s += P[i, k] * ya[k]
        out[i] = s
    return out


@njit(cache=True)
def rtsafe(M, ya, a, lo, hi, flo, fhi, R0, R1, sgn, target, tol_t, ybuf):
    """Root of ``f = sgn * R0 . y(tau) - target`` with ``f(lo) <= 0 < f(hi)``.

    ``f' = sgn * R1 . y(tau)``. Newton steps are taken when they stay
    inside the bracket, bisection otherwise; regula falsi starts it.
    Returns ``(tau, n_evaluations)``; ``ybuf`` holds ``y(tau)``.
    """
    tau = lo - flo * (hi - lo) / (fhi - flo)
    if not (lo < tau < hi):
        tau = 0.5 * (lo + hi)
    nev = 0
    for _ in range(200):
        eval_y(M, ya, tau - a, ybuf)
        nev += 1
        f = sgn * _dot(R0, ybuf) - target
        fp = sgn * _dot(R1, ybuf)
        if f > 0.0:
            hi = tau
        else:
            lo = tau
        if f == 0.0 or hi - lo <= tol_t:
            break
        tn = tau - f / fp if fp != 0.0 else 0.5 * (lo + hi)
        if not (lo < tn < hi):
            tn = 0.5 * (lo + hi)
        if abs(tn - tau) <= 0.25 * tol_t:
            break
        tau = tn
    return tau, nev


@njit(cache=True)
def props(mi, h, full, tscale, nsub_min, n, m, MT, CT, counters):
    """Propagators of mode ``mi`` over ``h``: ``(Psub, Ph, PE, nsub)``.

    ``Psub = expm(M h/nsub)``, ``Ph = Psub^nsub = expm(M h)``, ``PE`` the
    energy rows ``expm(G h)[nw:, :nw]``. Full intervals (starting at a
    schedule edge) are cached per mode and reused when ``h`` matches to
    a few ulps of ``t``; ``counters = [n_expm, n_cache_hits]``.
    """
    mode_M, mode_G, mode_om = MT[1], MT[2], MT[3]
    c_h, c_n, c_Psub, c_Ph, c_PE, c_cnt, c_next = CT
    if full:
        tol = 16.0 * EPS * tscale
        for s in range(c_cnt[mi]):
            if abs(c_h[mi, s] - h) <= tol:
                counters[1] += 1
                return c_Psub[mi, s], c_Ph[mi, s], c_PE[mi, s], c_n[mi, s]
    n1 = n + 1
    nw = n1 * (n1 + 1) // 2
    nsub = nsub_min
    need = h * mode_om[mi] / (0.5 * math.pi)
    while nsub < need and nsub < MAX_SUB:
        nsub *= 2
    M = mode_M[mi]
    Psub = expm_nb(M, h / nsub)
    Ph = np.empty((n1, n1))
    copy2(Ph, Psub, n1, n1, 0, 0)
    tmp = np.empty((n1, n1))
    q = 1
    while q < nsub:
        matmul_nb(Ph, Ph, tmp)
        Ph, tmp = tmp, Ph
        q *= 2
    PE = np.zeros((m, nw))
    counters[0] += 1
    if m > 0:
        Pg = expm_nb(mode_G[mi], h)
        copy2(PE, Pg, m, nw, nw, 0)
        counters[0] += 1
    if full:
        s = c_next[mi]
        c_h[mi, s] = h
        c_n[mi, s] = nsub
        copy2(c_Psub[mi, s], Psub, n1, n1, 0, 0)
        copy2(c_Ph[mi, s], Ph, n1, n1, 0, 0)
        copy2(c_PE[mi, s], PE, m, nw, 0, 0)
        c_next[mi] = (s + 1) % c_h.shape[1]
        if c_cnt[mi] < c_h.shape[1]:
            c_cnt[mi] += 1
    return Psub, Ph, PE, nsub


@njit(cache=True)
def _crossing_in(M, ya, a, b, sa, da, sb, db, thr, theta, G0, G1, G2, d, tol_t, ybuf):
    """First time in ``[a, b]`` where guard ``s`` reaches ``theta`` on a rise
    above ``thr``, or -1. Also returns the number of exact evaluations."""
    nev = 0
    hi = -1.0
    shi = 0.0
    if sb > thr:
        hi = b
        shi = sb
    elif da > 0.0 and db < 0.0:
        # interior maximum: root of -s'
        tm, k = rtsafe(M, ya, a, a, b, -da, -db, G1, G2, -d, 0.0, tol_t, ybuf)
        nev += k
        sm = d * _dot(G0, ybuf)
        if sm > thr:
            hi = tm
            shi = sm
    if hi < 0.0:
        return -1.0, nev
    lo = a
    slo = sa
    if slo >= theta:
        if da > 0.0:
            return a, nev            # already rising from theta: leaves now
        # dips first: find the minimum, the crossing is after it
        eval_y(M, ya, hi - a, ybuf)
        dh = d * _dot(G1, ybuf)
        nev += 1
        if dh <= 0.0:
            return a, nev
        tm, k = rtsafe(M, ya, a, a, hi, da, dh, G1, G2, d, 0.0, tol_t, ybuf)
        nev += k
        sm = d * _dot(G0, ybuf)
        if sm >= theta:
            return tm, nev
        lo = tm
        slo = sm
    tau, k = rtsafe(M, ya, a, lo, hi, slo - theta, shi - theta, G0, G1, d, theta, tol_t, ybuf)
    return tau, nev + k


@njit(cache=True)
def scan(mi, y0, h, tabs, Psub, nsub, n, MT, rel, atol, ybest):
    """Earliest guard crossing of mode ``mi`` within ``(0, h]``.

    Returns ``(j, tau, n_evaluations)``, ``j = -1`` if none; ``ybest`` holds
    ``y(tau)``. ``tabs`` is the absolute start time (for the tolerance).
    """
    (mode_key, mode_M, mode_G, mode_om, mode_ng, g_G0, g_G1, g_G2,
     g_A0, g_A1, g_cs, g_dir, g_sw) = MT
    ng = mode_ng[mi]
    n1 = n + 1
    nev = 0
    if ng == 0 or h <= 0.0:
        return -1, 0.0, nev
    M = mode_M[mi]
    tol_t = max(2.0 * EPS * (abs(tabs) + h), 1e-300)
    theta = np.empty(ng)
    sa = np.empty(ng)
    da = np.empty(ng)
    ya = np.empty(n1)
    copy1(ya, y0, n1, 0, 0)
    yb = np.empty(n1)
    ybuf = np.empty(n1)
    absa = np.empty(n1)
    for i in range(n1):
        absa[i] = abs(ya[i])
    for j in range(ng):
        d = float(g_dir[mi, j])
        sa[j] = d * _dot(g_G0[mi, j], ya)
        da[j] = d * _dot(g_G1[mi, j], ya)
        tol = rel * _dot(g_A0[mi, j], absa) + atol * g_cs[mi, j]
        if sa[j] > tol:
            # violated at the start (after a reset): fires now
            copy1(ybest, ya, n1, 0, 0)
            return j, 0.0, nev
        theta[j] = max(sa[j], 0.0)
    dt = h / nsub
    for q in range(nsub):
        a = q * dt
        b = h if q == nsub - 1 else (q + 1) * dt
        for i in range(n1):
            s = 0.0
            for k in range(n1):
                s += Psub[i, k] * ya[k]
            yb[i] = s
        jbest = -1
        tbest = 0.0
        for j in range(ng):
            d = float(g_dir[mi, j])
            sb = d * _dot(g_G0[mi, j], yb)
            db = d * _dot(g_G1[mi, j], yb)
            tol = 0.0
            for i in range(n1):
                tol += g_A0[mi, j, i] * max(abs(ya[i]), abs(yb[i]))
            tol = rel * tol + atol * g_cs[mi, j]
            tau, k = _crossing_in(M, ya, a, b, sa[j], da[j], sb, db, theta[j] + tol,
                                  theta[j], g_G0[mi, j], g_G1[mi, j], g_G2[mi, j], d,
                                  tol_t, ybuf)
            nev += k
            if tau >= 0.0 and (jbest < 0 or tau < tbest):
                jbest = j
                tbest = tau
            sa[j] = sb
            da[j] = db
        if jbest >= 0:
            eval_y(M, ya, tbest - a, ybest)
            nev += 1
            return jbest, tbest, nev
        copy1(ya, yb, n1, 0, 0)
    return -1, 0.0, nev
