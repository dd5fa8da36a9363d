"""Window statistics inside the exact engine's hot loop (numba, packed ``F``/``I``).

Per mode, over the window, the kernel accumulates the integrals of the
products ``w = vech(y y^T)`` and of the degree-4 products ``w4`` of
``y = [x, 1]`` (see :mod:`solvers.statistics`), and the extremes of the
mode's tracked signals (rows ``r`` over ``w``).

* An interval that uses a cached propagator ``(mode, h)`` short enough to be one
  sub-step (the slot's ``CBULK``) only buffers its start time and state. A full
  buffer is processed in bulk, with the loop over the intervals innermost
  (vectorized): the sums of their products, and every tracked signal's value and
  rate at their starts and ends (the ends through ``expm(M h)``). The slot's sums
  are *flushed* (times ``int_0^h exp(K s) ds``) when the slot is reused and at
  the end of the run.
* Any other stretch (an event inside the interval, a window end) adds
  ``int_0^tau exp(K s) w0 ds`` directly: a Taylor series of ``K`` when
  ``||K|| tau`` is small, else the exponential of ``[[K, I], [0, 0]]``
  (Van Loan, IEEE TAC 23 (1978) 395-404).
* Extremes: every tracked signal is evaluated at the start of each interval
  (in the mode in force) and at its end (the left limit); an interior
  extremum is located where the signal's derivative changes sign between the
  ends (and the scan's sub-steps, for modes that need them), by safeguarded
  secant/bisection on the closed-form solution.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .layout import (BCAP, I_CA1, I_CA4, I_CBN, I_CBULK, I_CBY, I_CPH, I_FBC, I_FBT, I_FBV, I_FMF,
                     I_FPR, I_FS0, I_FS1, I_FS2, I_FS3, I_FST, I_FTDR, I_FW1, I_FW2, I_FWV, I_FWV2,
                     I_FYBUF, I_FYS, I_GMAX, I_IMI, I_LF, I_LI, I_LST, I_N1, I_NEXPM, I_NW, I_NW4,
                     I_OD2, I_OD4, I_OEIG, I_ODB, I_OK2, I_OK4, I_OLAM, I_OM, I_OMB, I_ONK2,
                     I_ONK4, I_ONM, I_ONMB, I_OOM, I_OTA, I_OTAD, I_OTD, I_OTR, I_SM1, I_SM4,
                     I_SMAX, I_SMIN, I_STF, I_STMAX, I_STMIN)
from .eig import eig_apply, eig_integral, stiff_eigen
from .kmath import EXPMV_FALLBACK, expmv, expmv_int, rdot
from .step import products
from .._linalg import expm_nb

EPS = 2.220446049250313e-16
ROOT_TOL = 1e-9          # interior extrema: their time, relative to the stretch searched
# reductions may be reordered (vectorized); no NaN meets them (the states are checked finite
# after every step); no "no infinities" flag: a running min may start at +inf
_FAST = {"nnan", "nsz", "reassoc", "contract", "arcp"}


@njit(cache=True, inline="always")
def kahan(F, s, c, v):
    """``F[s] += v`` compensated, ``F[c]`` the carried error (true sum ``F[s] - F[c]``)."""
    y = v - F[c]
    t = F[s] + y
    F[c] = (t - F[s]) - y
    F[s] = t


@njit(cache=True, inline="always")
def products4(F, y, n1, w):
    """``F[w:]`` = the degree-4 products of ``F[y:y+n1]``, ``i <= j <= k <= l``."""
    p = 0
    for i in range(n1):
        yi = F[y + i]
        for j in range(i, n1):
            yij = yi * F[y + j]
            for k in range(j, n1):
                yijk = yij * F[y + k]
                for q in range(k, n1):
                    F[w + p] = yijk * F[y + q]
                    p += 1


@njit(cache=True)
def _integral_pade(F, a, ld, d, tau, v, out):
    """``F[out:out+d] = int_0^tau exp(s A) ds @ F[v:]`` with ``A`` (d x d, leading
    dimension ``ld``) at ``F[a:]``: the exponential of ``[[A, I], [0, 0]]``."""
    B = np.zeros((2 * d, 2 * d))
    for i in range(d):
        for k in range(d):
            B[i, k] = F[a + i * ld + k]
        B[i, d + i] = 1.0
    E = expm_nb(B, tau)
    for i in range(d):
        s = 0.0
        for k in range(d):
            s += E[i, d + k] * F[v + k]
        F[out + i] = s


@njit(cache=True)
def integral_apply(F, I, a, ld, d, nrm, tau, v, out):
    """``F[out:] = int_0^tau exp(s A) ds @ F[v:]``, Taylor or Pade by ``nrm * tau``.
    Uses the scratch ``FW1``, ``FW2``, ``FS3``."""
    if nrm * tau <= EXPMV_FALLBACK:
        expmv_int(F, a, ld, d, nrm, tau, v, out, I[I_FW1], I[I_FW2], I[I_FS3])
    else:
        _integral_pade(F, a, ld, d, tau, v, out)
        I[I_NEXPM] += 1


@njit(cache=True, inline="always")
def buffer_add(F, I, mi, crow, t, y0):
    """A cached interval inside the window (one sub-step resolves it): buffer its start
    time and state; a full buffer is processed in bulk."""
    n1 = I[I_N1]
    k = int(F[crow + I[I_CBN]])
    b = crow + I[I_CBY]
    F[b + k] = t
    for i in range(n1):
        F[b + (1 + i) * BCAP + k] = F[y0 + i]
    F[crow + I[I_CBN]] = k + 1.0
    if k + 1 == BCAP:
        process_buffer(F, I, mi, crow)


@njit(cache=True, fastmath=_FAST)
def _bulk_moments(F, I, crow, cnt):
    """Sums over the buffered states of their products (and degree-4 products)."""
    n1, nw4 = I[I_N1], I[I_NW4]
    Y = crow + I[I_CBY] + BCAP
    a = crow + I[I_CA1]
    p = 0
    for i in range(n1):
        for j in range(i, n1):
            s = 0.0
            for b in range(cnt):
                s += F[Y + i * BCAP + b] * F[Y + j * BCAP + b]
            F[a + p] += s
            p += 1
    if nw4 == 0:
        return
    a4 = crow + I[I_CA4]
    q = 0
    for i in range(n1):
        for j in range(i, n1):
            for k in range(j, n1):
                for l4 in range(k, n1):
                    s = 0.0
                    for b in range(cnt):
                        s += (F[Y + i * BCAP + b] * F[Y + j * BCAP + b] *
                              F[Y + k * BCAP + b] * F[Y + l4 * BCAP + b])
                    F[a4 + q] += s
                    q += 1


@njit(cache=True, fastmath=_FAST)
def _bulk_values(F, I, crow, cnt, coef, d, quad, out):
    """``F[out:out+cnt]`` = the form ``F[coef:]`` (over y, or over vech(y y^T) when
    ``quad``) at each buffered state (the loop over the states is innermost)."""
    n1 = I[I_N1]
    Y = crow + I[I_CBY] + BCAP
    for b in range(cnt):
        F[out + b] = 0.0
    if not quad:
        for k in range(d):
            c = F[coef + k]
            for b in range(cnt):
                F[out + b] += c * F[Y + k * BCAP + b]
        return
    p = 0
    for i in range(n1):
        for j in range(i, n1):
            c = F[coef + p]
            p += 1
            if c == 0.0:
                continue
            for b in range(cnt):
                F[out + b] += c * F[Y + i * BCAP + b] * F[Y + j * BCAP + b]


@njit(cache=True, fastmath=_FAST)
def _bulk_extremes(F, v, cnt):
    """Min and max of ``F[v:v+cnt]`` (vectorized reductions)."""
    mn, mx = F[v], F[v]
    for b in range(cnt):
        x = F[v + b]
        mn = min(mn, x)
        mx = max(mx, x)
    return mn, mx


@njit(cache=True, fastmath=_FAST)
def _bulk_flips(F, d0, d1, cnt):
    """How many buffered stretches have rates of opposite signs at their ends."""
    k = 0
    for b in range(cnt):
        k += F[d0 + b] * F[d1 + b] < 0.0
    return k


@njit(cache=True)
def _propagator(F, I, crow, P):
    """``F[P:]`` = expm(M h) of the slot (n1 x n1), from its increment form."""
    n1 = I[I_N1]
    a = crow + I[I_CPH]
    fl = a + n1 * n1
    for i in range(n1):
        for k in range(n1):
            F[P + i * n1 + k] = F[a + i * n1 + k] + (F[fl + i] if i == k else 0.0)


@njit(cache=True)
def _vech_map(F, I, P, T):
    """``F[T:]`` (nw x nw): ``vech(Py Py^T) = T vech(y y^T)`` for the n1 x n1 ``F[P:]``."""
    n1, nw = I[I_N1], I[I_NW]
    for q in range(nw * nw):
        F[T + q] = 0.0
    r = 0
    for i in range(n1):
        for j in range(i, n1):
            for k in range(n1):
                for m in range(n1):
                    c = F[P + i * n1 + k] * F[P + j * n1 + m]
                    if c == 0.0:
                        continue
                    a, b = (k, m) if k <= m else (m, k)
                    col = a * n1 - a * (a - 1) // 2 + (b - a)
                    F[T + r * nw + col] += c
            r += 1


@njit(cache=True)
def process_buffer(F, I, mi, crow):
    """Statistics of the buffered intervals of a cache slot: their products' sums and,
    when one sub-step resolves the slot (``CBULK``), the extremes of every tracked signal
    at their starts, their ends and inside (where the rate changes sign between the
    ends); other slots track their extremes interval by interval."""
    cnt = int(F[crow + I[I_CBN]])
    if cnt == 0:
        return
    _bulk_moments(F, I, crow, cnt)
    n1, nw = I[I_N1], I[I_NW]
    irow = I[I_IMI] + mi * I[I_LI]
    ka = I[irow + 2 + 2 * I[I_GMAX]]
    kq = I[irow + 3 + 2 * I[I_GMAX]]
    if ka + kq > 0 and F[crow + I[I_CBULK]] == 1.0:   # else tracked per interval
        mb = I[I_FMF] + mi * I[I_LF]
        st = I[I_FST] + mi * I[I_LST]
        smin, smax = st + I[I_SMIN], st + I[I_SMAX]
        tmin, tmax = st + I[I_STMIN], st + I[I_STMAX]
        h = F[crow]
        P, Tm, C = I[I_FPR], I[I_FBT], I[I_FBC]
        _propagator(F, I, crow, P)
        if kq:
            _vech_map(F, I, P, Tm)
        V = I[I_FBV]
        Tb = crow + I[I_CBY]
        Y = Tb + BCAP
        ys = I[I_FYS]
        for r in range(ka + kq):
            quad = r >= ka
            d = nw if quad else n1
            rows = mb + (I[I_OTR] + (r - ka) * nw if quad else I[I_OTA] + r * n1)
            drows = mb + (I[I_OTD] + (r - ka) * nw if quad else I[I_OTAD] + r * n1)
            # coefficients of: value and rate at the start, value and rate at the end
            for k in range(d):
                F[C + k] = F[rows + k]
                F[C + d + k] = F[drows + k]
            for k in range(d):
                e, de = 0.0, 0.0
                for q in range(d):
                    m = F[Tm + q * nw + k] if quad else F[P + q * n1 + k]
                    e += F[rows + q] * m
                    de += F[drows + q] * m
                F[C + 2 * d + k] = e
                F[C + 3 * d + k] = de
            for part in range(4):
                _bulk_values(F, I, crow, cnt, C + part * d, d, quad, V + part * BCAP)
            for part in (0, 2):
                mn, mx = _bulk_extremes(F, V + part * BCAP, cnt)
                if mn < F[smin + r] or mx > F[smax + r]:
                    dt = h if part == 2 else 0.0
                    for b in range(cnt):
                        _extreme(F, smin, smax, tmin, tmax, r, F[V + part * BCAP + b],
                                 F[Tb + b] + dt)
            if _bulk_flips(F, V + BCAP, V + 3 * BCAP, cnt):
                for b in range(cnt):
                    da, db = F[V + BCAP + b], F[V + 3 * BCAP + b]
                    if da * db < 0.0:
                        for i in range(n1):
                            F[ys + i] = F[Y + i * BCAP + b]
                        tm = _interior(F, I, mi, ys, 0.0, h, da, db, r, ka,
                                       F[V + 2 * BCAP + b] - F[V + b])
                        _point(F, I, mi, ys, tm, I[I_FYBUF])
                        _extreme(F, smin, smax, tmin, tmax, r,
                                 _row_at(F, I, mi, r, ka, False), F[Tb + b] + tm)
    st = I[I_FST] + mi * I[I_LST]
    t0 = F[crow + I[I_CBY]]                           # the earliest buffered start
    if F[st + I[I_STF]] != F[st + I[I_STF]] or t0 < F[st + I[I_STF]]:
        F[st + I[I_STF]] = t0
    F[crow + I[I_CBN]] = 0.0


@njit(cache=True)
def _integrate_into(F, I, mi, degree, tau, v, out, sm):
    """``S[sm:] += int_0^tau exp(K s) ds @ F[v:]`` (compensated) for the products of
    ``degree`` (2 or 4) of mode ``mi``: with its balanced generator ``Dw^-1 K Dw`` and scales
    ``Dw``, or, beyond the Taylor range, in its eigen coordinates (:mod:`solvers.exact.eig`).
    ``v`` is overwritten."""
    mb = I[I_FMF] + mi * I[I_LF]
    if degree == 2:
        k2, d, nrm, sc = mb + I[I_OK2], I[I_NW], F[mb + I[I_ONK2]], mb + I[I_OD2]
    else:
        k2, d, nrm, sc = mb + I[I_OK4], I[I_NW4], F[mb + I[I_ONK4]], mb + I[I_OD4]
    for p in range(d):
        F[v + p] /= F[sc + p]
    if nrm * tau > EXPMV_FALLBACK and F[mb + I[I_OEIG]] == 1.0:
        eig_integral(F, I, mi, degree, v, tau, out)
    else:
        integral_apply(F, I, k2, d, d, nrm, tau, v, out)
    for p in range(d):
        kahan(F, sm + p, sm + d + p, F[out + p] * F[sc + p])


@njit(cache=True)
def flush_slot(F, I, mi, crow):
    """Move a cache slot's window sums into its mode's window integrals (and clear them)."""
    nw, nw4 = I[I_NW], I[I_NW4]
    st = I[I_FST] + mi * I[I_LST]
    h = F[crow]
    wv, wv2 = I[I_FWV], I[I_FWV2]
    process_buffer(F, I, mi, crow)
    a = crow + I[I_CA1]
    if F[a + nw - 1] != 0.0:            # the products' constant: a count of intervals
        for p in range(nw):
            F[wv + p] = F[a + p]
            F[a + p] = 0.0
        _integrate_into(F, I, mi, 2, h, wv, wv2, st + I[I_SM1])
    if nw4 > 0:
        a4 = crow + I[I_CA4]
        if F[a4 + nw4 - 1] != 0.0:
            for q in range(nw4):
                F[wv + q] = F[a4 + q]
                F[a4 + q] = 0.0
            _integrate_into(F, I, mi, 4, h, wv, wv2, st + I[I_SM4])


@njit(cache=True)
def moments_direct(F, I, mi, y0, tau):
    """A stretch ``[0, tau]`` of mode ``mi`` from ``y0`` inside the window, not cached:
    add its integrals of the products to the mode's window integrals."""
    n1, nw4 = I[I_N1], I[I_NW4]
    st = I[I_FST] + mi * I[I_LST]
    wv, wv2 = I[I_FWV], I[I_FWV2]
    products(F, y0, n1, wv)
    _integrate_into(F, I, mi, 2, tau, wv, wv2, st + I[I_SM1])
    if nw4 > 0:
        products4(F, y0, n1, wv)
        _integrate_into(F, I, mi, 4, tau, wv, wv2, st + I[I_SM4])


@njit(cache=True, inline="always")
def _extreme(F, smin, smax, tmin, tmax, r, v, t):
    if v < F[smin + r]:
        F[smin + r] = v
        F[tmin + r] = t
    if v > F[smax + r]:
        F[smax + r] = v
        F[tmax + r] = t


@njit(cache=True)
def track_at(F, I, mi, y, t):
    """Update the extremes of mode ``mi``'s tracked signals with their values at ``y``."""
    n1, nw = I[I_N1], I[I_NW]
    irow = I[I_IMI] + mi * I[I_LI]
    ka = I[irow + 2 + 2 * I[I_GMAX]]
    kq = I[irow + 3 + 2 * I[I_GMAX]]
    mb = I[I_FMF] + mi * I[I_LF]
    st = I[I_FST] + mi * I[I_LST]
    smin, smax = st + I[I_SMIN], st + I[I_SMAX]
    tmin, tmax = st + I[I_STMIN], st + I[I_STMAX]
    rows = mb + I[I_OTA]
    for r in range(ka):
        v = 0.0
        for k in range(n1):
            v += F[rows + r * n1 + k] * F[y + k]
        _extreme(F, smin, smax, tmin, tmax, r, v, t)
    if kq:
        w = I[I_FS2]
        products(F, y, n1, w)
        rows = mb + I[I_OTR]
        for r in range(kq):
            _extreme(F, smin, smax, tmin, tmax, ka + r, rdot(F, rows + r * nw, w, nw), t)


@njit(cache=True)
def _point(F, I, mi, y0, tau, yb):
    """``F[yb:] = y(tau)`` in mode ``mi`` from ``y0`` and its products at ``FS3``; the
    exponential of the balanced ``M`` when that is smaller (``D exp(Mb tau) D^-1 y0``: a
    badly scaled state would otherwise leave the Taylor range for the Pade fallback)."""
    n1 = I[I_N1]
    mb = I[I_FMF] + mi * I[I_LF]
    if stiff_eigen(F, I, mi, tau):
        eig_apply(F, I, mi, y0, tau, yb, False)
    elif F[mb + I[I_ONMB]] < F[mb + I[I_ONM]]:
        db, v = mb + I[I_ODB], I[I_FS2]
        for i in range(n1):
            F[v + i] = F[y0 + i] / F[db + i]
        expmv(F, mb + I[I_OMB], n1, F[mb + I[I_ONMB]], tau, v, yb, I[I_FS0], I[I_FS1])
        for i in range(n1):
            F[yb + i] *= F[db + i]
    else:
        expmv(F, mb + I[I_OM], n1, F[mb + I[I_ONM]], tau, y0, yb, I[I_FS0], I[I_FS1])
    products(F, yb, n1, I[I_FS3])


@njit(cache=True)
def _row_at(F, I, mi, r, ka, rate):
    """Tracked row ``r`` (its rate if ``rate``) at the point of the last :func:`_point`."""
    n1, nw = I[I_N1], I[I_NW]
    mb = I[I_FMF] + mi * I[I_LF]
    if r < ka:
        base = mb + (I[I_OTAD] if rate else I[I_OTA]) + r * n1
        return rdot(F, base, I[I_FYBUF], n1)
    base = mb + (I[I_OTD] if rate else I[I_OTR]) + (r - ka) * nw
    return rdot(F, base, I[I_FS3], nw)


@njit(cache=True, inline="always")
def _quadratic_root(a, b, da, db, rise):
    """Root in ``(a, b)`` of ``q``, the quadratic with ``q(a) = da``, ``q(b) = db`` (of
    opposite signs) and integral ``rise`` over ``[a, b]``; NaN without ``rise``."""
    h = b - a
    if not (rise == rise) or h <= 0.0:
        return math.nan
    g = 3.0 * (da + db) - 6.0 * rise / h      # q(u) = da + (db - da - g) u + g u^2
    c1 = db - da - g
    if g == 0.0:
        return a - h * da / c1
    disc = c1 * c1 - 4.0 * g * da
    if disc < 0.0:
        return math.nan
    sq = math.sqrt(disc)
    q = -0.5 * (c1 + (sq if c1 >= 0.0 else -sq))    # the stable pair of roots
    u1 = q / g
    u2 = da / q if q != 0.0 else math.nan
    u = u1 if 0.0 < u1 < 1.0 else u2
    return a + h * u


@njit(cache=True)
def _interior(F, I, mi, y0, a, b, da, db, r, ka, rise=math.nan):
    """Root in ``(a, b)`` of the rate of tracked row ``r`` (``da``, ``db`` of opposite
    signs): Illinois secant with bisection; returns ``tau``. The extremum's value is taken
    at ``tau`` in closed form, so ``tau`` needs only ``ROOT_TOL (b - a)``: the value is then
    within ``|s''| (ROOT_TOL (b - a))^2 / 2`` of the extremum, below rounding. With
    ``rise = s(b) - s(a)``, the first point is the root of the quadratic through the end
    rates that integrates to the rise (else the secant's)."""
    yb = I[I_FYBUF]
    lo, hi, flo, fhi = a, b, da, db
    tol = max(4.0 * EPS * b, ROOT_TOL * (b - a))
    side = 0
    tau = _quadratic_root(a, b, da, db, rise)
    for it in range(100):
        if it > 0 or not (lo < tau < hi):
            tau = (lo * fhi - hi * flo) / (fhi - flo)
        if not (lo < tau < hi):
            tau = 0.5 * (lo + hi)
        _point(F, I, mi, y0, tau, yb)
        f = _row_at(F, I, mi, r, ka, True)
        if f == 0.0 or hi - lo <= tol:
            break
        if (f > 0.0) == (flo > 0.0):
            lo, flo = tau, f
            if side == -1:
                fhi *= 0.5
            side = -1
        else:
            hi, fhi = tau, f
            if side == 1:
                flo *= 0.5
            side = 1
    return tau


@njit(cache=True, inline="always")
def _pieces(a, b, om):
    """Uniform pieces of ``[a, b]``: at most a quarter period of the fastest oscillation."""
    k = 1
    if om > 0.0:
        k = int(math.ceil((b - a) * om / (0.5 * math.pi)))
        k = min(max(k, 1), 64)
    return k


@njit(cache=True)
def _rates(F, I, mi, y, w, ka, kq, out):
    """``F[out:]`` = the rates of the tracked rows at ``y`` (products of ``y`` at ``w``)."""
    n1, nw = I[I_N1], I[I_NW]
    mb = I[I_FMF] + mi * I[I_LF]
    rows = mb + I[I_OTAD]
    for r in range(ka):
        F[out + r] = rdot(F, rows + r * n1, y, n1)
    rows = mb + I[I_OTD]
    for r in range(kq):
        F[out + ka + r] = rdot(F, rows + r * nw, w, nw)


@njit(cache=True)
def track_stretch(F, I, mi, y0, y1, t, tau):
    """Extremes over a stretch ``[t, t + tau]`` of mode ``mi`` from ``y0`` to ``y1``: the
    end values (the left limit) and the interior extrema, located where a signal's rate
    changes sign between consecutive points of a sub-step grid. The grid is geometric
    from the fastest time constant (``h 2^-K``, ..., ``h/2``, ``h``: a fast transient is
    resolved at its own scale) and at most a quarter period of the fastest oscillation
    per sub-step; a stretch short against both is one sub-step."""
    n1 = I[I_N1]
    irow = I[I_IMI] + mi * I[I_LI]
    ka = I[irow + 2 + 2 * I[I_GMAX]]
    kq = I[irow + 3 + 2 * I[I_GMAX]]
    kt = ka + kq
    st = I[I_FST] + mi * I[I_LST]
    if F[st + I[I_STF]] != F[st + I[I_STF]]:
        F[st + I[I_STF]] = t
    if kt == 0:
        return
    mb = I[I_FMF] + mi * I[I_LF]
    track_at(F, I, mi, y1, t + tau)
    smin, smax = st + I[I_SMIN], st + I[I_SMAX]
    tmin, tmax = st + I[I_STMIN], st + I[I_STMAX]
    prev_r, cur_r = I[I_FTDR], I[I_FTDR] + kt
    w = I[I_FWV]
    if kq:
        products(F, y0, n1, w)
    _rates(F, I, mi, y0, w, ka, kq, prev_r)
    x = F[mb + I[I_OLAM]] * tau
    K = 0 if x <= 2.0 else min(int(math.ceil(math.log2(x / 2.0))), 60)
    om = F[mb + I[I_OOM]]
    yb = I[I_FYBUF]
    prev = 0.0
    for k in range(K + 1):
        b_seg = tau * 2.0 ** (k - K)
        q = _pieces(prev, b_seg, om)
        for j in range(q):
            a = prev + j * (b_seg - prev) / q
            b = b_seg if j == q - 1 else prev + (j + 1) * (b_seg - prev) / q
            if b == tau:
                if kq:
                    products(F, y1, n1, w)
                _rates(F, I, mi, y1, w, ka, kq, cur_r)
            else:
                _point(F, I, mi, y0, b, yb)
                _rates(F, I, mi, yb, I[I_FS3], ka, kq, cur_r)
            for r in range(kt):
                da, db = F[prev_r + r], F[cur_r + r]
                if da * db < 0.0:
                    tm = _interior(F, I, mi, y0, a, b, da, db, r, ka)
                    _point(F, I, mi, y0, tm, yb)
                    _extreme(F, smin, smax, tmin, tmax, r, _row_at(F, I, mi, r, ka, False),
                             t + tm)
                F[prev_r + r] = db
        prev = b_seg
