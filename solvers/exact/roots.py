"""Guard roots on a sub-step by its Taylor polynomial (numba, packed ``F``/``I``).

On a sub-step ``[a, b]`` with ``||M|| (b - a) <= THETA_POLY`` a guard
``s(tau) = dir G0 exp(M (tau - a)) y(a)`` equals, to rounding, the polynomial
``sum_k c_k (tau - a)^k / k!`` with ``c_k = dir G0 M^k y(a)``: ``K + 3``
matrix-vector products once per sub-step (:func:`taylor_vectors`, also the
state at the crossing), then every Newton iterate (value, slope and
curvature) is a scalar Horner sum instead of an ``expmv``. The logic of
:func:`_crossing_in` (the ``expmv`` version, kept for longer sub-steps of
stiff modes) is the same: interior maximum, dip below ``theta``, crossing.
"""
from __future__ import annotations

from numba import njit

from .layout import I_N1
from .kmath import newton_or_bisect

EPS = 2.220446049250313e-16
KP = 32                 # most Taylor terms kept (per derivative order)
THETA_POLY = 2.0        # ||M|| (b - a) up to which the polynomial is used
_INV = tuple(1.0 / k if k else 0.0 for k in range(64))


@njit(cache=True)
def taylor_vectors(F, I, ma, ya, x, pv):
    """``F[pv + k n1:] = M^k y(a) / k!`` for ``k = 0 .. K + 2`` from ``y(a) = F[ya:]``
    (``M`` at ``ma``), ``x = ||M|| (b - a)``; returns ``K``, the terms kept for
    rounding-level accuracy on the sub-step (``y(a + dt) = sum_k F[pv + k n1:] dt^k``)."""
    n1 = I[I_N1]
    K = 0
    c = 1.0
    while c * x * _INV[K + 1] >= 0.01 * EPS and K < KP:
        K += 1
        c *= x * _INV[K]
    for i in range(n1):
        F[pv + i] = F[ya + i]
    for k in range(1, K + 3):
        src, dst = pv + (k - 1) * n1, pv + k * n1
        f = _INV[k]
        for i in range(n1):
            acc = 0.0
            for q in range(n1):
                acc += F[ma + i * n1 + q] * F[src + q]
            F[dst + i] = f * acc
    return K


@njit(cache=True)
def guard_poly(F, I, gb, d, K, pv, pc):
    """Scaled Taylor coefficients of ``s``, ``s'``, ``s''`` of the guard with rows at
    ``F[gb:]`` (direction ``d``) from the vectors of :func:`taylor_vectors`:
    ``F[pc + j (KP + 1) + k] = c_{k+j} / k!``, ``c_k = d G0 M^k y(a)``."""
    n1 = I[I_N1]
    for k in range(K + 3):
        s = 0.0
        for i in range(n1):
            s += F[gb + i] * F[pv + k * n1 + i]
        s *= d                          # c_k / k!
        scale = 1.0
        for j in range(3):              # c_k is term k - j of the j-th derivative
            kk = k - j
            if 0 <= kk <= K:
                F[pc + j * (KP + 1) + kk] = s * scale
            scale *= k - j              # c_k / (k-j-1)! = (c_k / (k-j)!) (k - j)
    return K


@njit(cache=True, inline="always")
def poly_at(F, pc, K, j, dx):
    """``s^(j)(a + dx)`` from the coefficients of :func:`guard_poly` (Horner)."""
    base = pc + j * (KP + 1)
    s = F[base + K]
    for k in range(K - 1, -1, -1):
        s = s * dx + F[base + k]
    return s


@njit(cache=True, inline="always")
def rtsafe_poly(F, pc, K, j, sgn, a, lo, hi, flo, fhi, target, noise, tol_t):
    """Root of ``f = sgn s^(j) - target`` in ``[lo, hi]`` with ``f(lo) <= 0 < f(hi)``;
    as :func:`solvers.exact.scan.rtsafe`, on the polynomial."""
    tau = lo - flo * (hi - lo) / (fhi - flo)
    if not (lo < tau < hi):
        tau = 0.5 * (lo + hi)
    for _ in range(200):
        f = sgn * poly_at(F, pc, K, j, tau - a) - target
        fp = sgn * poly_at(F, pc, K, j + 1, tau - a)
        tau, lo, hi, done = newton_or_bisect(tau, f, fp, lo, hi, noise, tol_t)
        if done:
            break
    return tau


@njit(cache=True)
def crossing_poly(F, I, pc, K, a, b, sa, da, sb, db, thr, theta, gb, ya, tol_t):
    """First time in ``[a, b]`` where the guard (coefficients at ``F[pc:]``, rows at
    ``F[gb:]``) reaches ``theta`` on a rise above ``thr``, or -1."""
    n1 = I[I_N1]
    # rounding levels: the term magnitudes at the sub-step start
    nv = 0.0
    nd = 0.0
    for k in range(n1):
        nv += F[gb + 3 * n1 + k] * abs(F[ya + k])
        nd += F[gb + 4 * n1 + k] * abs(F[ya + k])
    nv *= 8.0 * EPS
    nd *= 8.0 * EPS
    hi = -1.0
    shi = 0.0
    if sb > thr:
        hi = b
        shi = sb
    elif da > 0.0 and db < 0.0:
        # interior maximum: root of -s'
        tm = rtsafe_poly(F, pc, K, 1, -1.0, a, a, b, -da, -db, 0.0, nd, tol_t)
        sm = poly_at(F, pc, K, 0, tm - a)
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
        dh = poly_at(F, pc, K, 1, hi - a)
        if dh > 0.0:
            tm = rtsafe_poly(F, pc, K, 1, 1.0, a, a, hi, da, dh, 0.0, nd, tol_t)
            sm = poly_at(F, pc, K, 0, tm - a)
            if sm >= theta:
                if slo >= theta:
                    return tm
            else:
                lo = tm
                slo = sm
        elif slo >= theta:
            return a
    return rtsafe_poly(F, pc, K, 0, 1.0, a, lo, hi, slo - theta, shi - theta, theta, nv, tol_t)
