"""Window statistics inside the exact engine's hot loop (numba, packed ``F``/``I``).

Per mode, over the window, the kernel accumulates the integrals of the
products ``w = vech(y y^T)`` and of the degree-4 products ``w4`` of
``y = [x, 1]`` (see :mod:`solvers.statistics`), and the extremes of the
mode's tracked signals (rows ``r`` over ``w``).

* An interval that uses a cached propagator ``(mode, h)`` only adds its
  start products to the cache slot's sums (``nw + nw4`` compensated adds);
  the slot is *flushed* (its sums times ``int_0^h exp(K s) ds``) when the slot
  is reused and at the end of the run.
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

from ._kern_layout import (I_CA1, I_CA4, I_FMF, I_FS0, I_FS1, I_FS2, I_FS3, I_FST, I_FTDR,
                           I_FW1, I_FW2, I_FW4, I_FWV, I_FWV2, I_FYBUF, I_GMAX, I_IMI,
                           I_LF, I_LI, I_LST, I_N1, I_NEXPM, I_NW, I_NW4, I_OD2, I_OD4, I_OK2,
                           I_OK4, I_OLAM, I_OM, I_ONK2, I_ONK4, I_ONM, I_OOM, I_OTD, I_OTR, I_SM1,
                           I_SM4, I_SMAX, I_SMIN, I_STF, I_STMAX, I_STMIN)
from ._kern_math import EXPMV_FALLBACK, expmv, expmv_int
from ._linalg import expm_nb

EPS = 2.220446049250313e-16


@njit(cache=True, inline="always")
def kahan(F, s, c, v):
    """``F[s] += v`` compensated, ``F[c]`` the carried error (true sum ``F[s] - F[c]``)."""
    y = v - F[c]
    t = F[s] + y
    F[c] = (t - F[s]) - y
    F[s] = t


@njit(cache=True, inline="always")
def products2(F, y, n1, w):
    """``F[w:] = vech(y y^T)`` of ``F[y:y+n1]`` (row by row, upper triangle)."""
    p = 0
    for i in range(n1):
        for j in range(i, n1):
            F[w + p] = F[y + i] * F[y + j]
            p += 1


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
def slot_add(F, I, crow, y0):
    """A cached interval inside the window: add its start products to the slot's sums."""
    n1, nw, nw4 = I[I_N1], I[I_NW], I[I_NW4]
    a = crow + I[I_CA1]
    p = 0
    for i in range(n1):
        yi = F[y0 + i]
        for j in range(i, n1):
            kahan(F, a + p, a + nw + p, yi * F[y0 + j])
            p += 1
    if nw4 > 0:
        w4 = I[I_FW4]
        products4(F, y0, n1, w4)
        a4 = crow + I[I_CA4]
        for q in range(nw4):
            kahan(F, a4 + q, a4 + nw4 + q, F[w4 + q])


@njit(cache=True)
def _integrate_into(F, I, mi, k2, ld, d, nrm, sc, tau, v, out, sm):
    """``S[sm:] += int_0^tau exp(K s) ds @ F[v:]`` (compensated), with the balanced
    generator ``Dw^-1 K Dw`` at ``F[k2:]`` and the scales ``Dw`` at ``F[sc:]``; ``v`` is
    overwritten."""
    for p in range(d):
        F[v + p] /= F[sc + p]
    integral_apply(F, I, k2, ld, d, nrm, tau, v, out)
    for p in range(d):
        kahan(F, sm + p, sm + d + p, F[out + p] * F[sc + p])


@njit(cache=True)
def flush_slot(F, I, mi, crow):
    """Move a cache slot's sums into its mode's window integrals (and clear them)."""
    nw, nw4 = I[I_NW], I[I_NW4]
    mb = I[I_FMF] + mi * I[I_LF]
    st = I[I_FST] + mi * I[I_LST]
    h = F[crow]
    wv, wv2 = I[I_FWV], I[I_FWV2]
    a = crow + I[I_CA1]
    if F[a + nw - 1] != 0.0:            # the products' constant: a count of intervals
        for p in range(nw):
            F[wv + p] = F[a + p] - F[a + nw + p]
            F[a + p] = 0.0
            F[a + nw + p] = 0.0
        _integrate_into(F, I, mi, mb + I[I_OK2], nw, nw, F[mb + I[I_ONK2]], mb + I[I_OD2], h,
                        wv, wv2, st + I[I_SM1])
    if nw4 > 0:
        a4 = crow + I[I_CA4]
        if F[a4 + nw4 - 1] != 0.0:
            for q in range(nw4):
                F[wv + q] = F[a4 + q] - F[a4 + nw4 + q]
                F[a4 + q] = 0.0
                F[a4 + nw4 + q] = 0.0
            _integrate_into(F, I, mi, mb + I[I_OK4], nw4, nw4, F[mb + I[I_ONK4]],
                            mb + I[I_OD4], h, wv, wv2, st + I[I_SM4])


@njit(cache=True)
def moments_direct(F, I, mi, y0, tau):
    """A stretch ``[0, tau]`` of mode ``mi`` from ``y0`` inside the window, not cached:
    add its integrals of the products to the mode's window integrals."""
    n1, nw, nw4 = I[I_N1], I[I_NW], I[I_NW4]
    mb = I[I_FMF] + mi * I[I_LF]
    st = I[I_FST] + mi * I[I_LST]
    wv, wv2 = I[I_FWV], I[I_FWV2]
    products2(F, y0, n1, wv)
    _integrate_into(F, I, mi, mb + I[I_OK2], nw, nw, F[mb + I[I_ONK2]], mb + I[I_OD2], tau,
                    wv, wv2, st + I[I_SM1])
    if nw4 > 0:
        products4(F, y0, n1, wv)
        _integrate_into(F, I, mi, mb + I[I_OK4], nw4, nw4, F[mb + I[I_ONK4]], mb + I[I_OD4],
                        tau, wv, wv2, st + I[I_SM4])


@njit(cache=True, inline="always")
def _form(F, r, w, nw):
    s = 0.0
    for p in range(nw):
        s += F[r + p] * F[w + p]
    return s


@njit(cache=True)
def track_at(F, I, mi, y, t):
    """Update the extremes of mode ``mi``'s tracked signals with their values at ``y``."""
    n1, nw = I[I_N1], I[I_NW]
    irow = I[I_IMI] + mi * I[I_LI]
    kt = I[irow + 2 + 2 * I[I_GMAX]]
    if kt == 0:
        return
    mb = I[I_FMF] + mi * I[I_LF]
    st = I[I_FST] + mi * I[I_LST]
    w = I[I_FS2]
    products2(F, y, n1, w)
    rows = mb + I[I_OTR]
    smin, smax = st + I[I_SMIN], st + I[I_SMAX]
    tmin, tmax = st + I[I_STMIN], st + I[I_STMAX]
    for r in range(kt):
        v = _form(F, rows + r * nw, w, nw)
        if v < F[smin + r]:
            F[smin + r] = v
            F[tmin + r] = t
        if v > F[smax + r]:
            F[smax + r] = v
            F[tmax + r] = t


@njit(cache=True)
def _point(F, I, mi, y0, tau, yb):
    """``F[yb:] = y(tau)`` in mode ``mi`` from ``y0``; returns the products' offset (FS3)."""
    n1 = I[I_N1]
    mb = I[I_FMF] + mi * I[I_LF]
    expmv(F, mb + I[I_OM], n1, F[mb + I[I_ONM]], tau, y0, yb, I[I_FS0], I[I_FS1])
    w = I[I_FS3]
    products2(F, yb, n1, w)
    return w


@njit(cache=True)
def _interior(F, I, mi, y0, a, b, da, db, drow):
    """Root in ``(a, b)`` of the rate with row ``F[drow:]`` (``da``, ``db`` of opposite
    signs): Illinois secant with bisection; returns ``tau``."""
    nw, yb = I[I_NW], I[I_FYBUF]
    lo, hi, flo, fhi = a, b, da, db
    tol = 4.0 * EPS * b
    side = 0
    tau = 0.5 * (a + b)
    for _ in range(100):
        tau = (lo * fhi - hi * flo) / (fhi - flo)
        if not (lo < tau < hi):
            tau = 0.5 * (lo + hi)
        f = _form(F, drow, _point(F, I, mi, y0, tau, yb), nw)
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
def track_stretch(F, I, mi, y0, y1, t, tau):
    """Extremes over a stretch ``[t, t + tau]`` of mode ``mi`` from ``y0`` to ``y1``: the
    end values (the left limit) and the interior extrema, located where a signal's rate
    changes sign between consecutive points of a sub-step grid. The grid is geometric
    from the fastest time constant (``h 2^-K``, ..., ``h/2``, ``h``: a fast transient is
    resolved at its own scale) and at most a quarter period of the fastest oscillation
    per sub-step; a stretch short against both is one sub-step."""
    n1, nw = I[I_N1], I[I_NW]
    irow = I[I_IMI] + mi * I[I_LI]
    kt = I[irow + 2 + 2 * I[I_GMAX]]
    if kt == 0:
        return
    mb = I[I_FMF] + mi * I[I_LF]
    st = I[I_FST] + mi * I[I_LST]
    if F[st + I[I_STF]] != F[st + I[I_STF]]:
        F[st + I[I_STF]] = t
    track_at(F, I, mi, y1, t + tau)
    drow = mb + I[I_OTD]
    rate = I[I_FTDR]
    smin, smax = st + I[I_SMIN], st + I[I_SMAX]
    tmin, tmax = st + I[I_STMIN], st + I[I_STMAX]
    w = I[I_FWV]
    products2(F, y0, n1, w)
    for r in range(kt):
        F[rate + r] = _form(F, drow + r * nw, w, nw)
    x = F[mb + I[I_OLAM]] * tau
    K = 0 if x <= 2.0 else int(math.ceil(math.log2(x / 2.0)))
    K = min(K, 60)
    om = F[mb + I[I_OOM]]
    prev = 0.0
    yb = I[I_FYBUF]
    for k in range(K + 1):
        b_seg = tau * 2.0 ** (k - K)
        q = _pieces(prev, b_seg, om)
        for j in range(q):
            b = b_seg if j == q - 1 else prev + (j + 1) * (b_seg - prev) / q
            a = prev + j * (b_seg - prev) / q
            if b == tau:
                products2(F, y1, n1, w)
                wb = w
            else:
                wb = _point(F, I, mi, y0, b, yb)
            for r in range(kt):
                da = F[rate + r]
                db = _form(F, drow + r * nw, wb, nw)
                if da * db < 0.0:
                    tm = _interior(F, I, mi, y0, a, b, da, db, drow + r * nw)
                    v = _form(F, mb + I[I_OTR] + r * nw, _point(F, I, mi, y0, tm, yb), nw)
                    if v < F[smin + r]:
                        F[smin + r] = v
                        F[tmin + r] = t + tm
                    if v > F[smax + r]:
                        F[smax + r] = v
                        F[tmax + r] = t + tm
                    if b != tau:                      # the scratch products were reused
                        wb = _point(F, I, mi, y0, b, yb)
                F[rate + r] = db
        prev = b_seg
