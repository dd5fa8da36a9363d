"""Exact window statistics of signals that are quadratic forms of an affine state (numpy).

In a mode with ``dx/dt = A x + b`` write ``y = [x, 1]``, ``dy/dt = M y``. A signal
that is an affine or quadratic function of ``x`` is a linear form ``h . w`` over
the products ``w = vech(y y^T)`` (pairs ``i <= j``, row by row), and its square is a
linear form over the products of degree 4 of ``y``. Both product vectors evolve
linearly (``dw/dt = K w``, ``dw4/dt = K4 w4``), so the integrals of ``w`` and ``w4``
over each interval are exact matrix-exponential integrals; the engine
accumulates them per mode over the window, and :func:`window_statistics` turns
them into every signal's integral, integral of the square, min and max.

Examples
--------
>>> monomials(2, 2)
[(0, 0), (0, 1), (1, 1)]
>>> import numpy as np
>>> generator(np.array([[0.0, 1.0], [0.0, 0.0]]), 2).tolist()   # y = [t, 1]: w = [t^2, t, 1]
[[0.0, 2.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]
"""
from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass

import numpy as np

__all__ = ["monomials", "generator", "lift", "balance_scales", "monomial_scales",
           "square_coefficients", "track_rows", "WindowStats", "window_statistics", "MAX_NW4"]

MAX_NW4 = 126          # degree-4 products kept exactly (n <= 5 states); beyond, no exact RMS
                       # of quadratic signals (their generator would be 210 x 210 and more)


def monomials(n1: int, degree: int) -> list[tuple[int, ...]]:
    """Sorted index tuples of the monomials of ``degree`` in ``n1`` variables
    (lexicographic: the engine's loop order)."""
    return list(itertools.combinations_with_replacement(range(n1), degree))


@functools.lru_cache(maxsize=None)
def _generator_pattern(n1: int, degree: int):
    """Index arrays of the product rule: ``K[row, col] += M[i, j]`` for each entry."""
    basis = monomials(n1, degree)
    index = {mono: k for k, mono in enumerate(basis)}
    rows, cols, ii, jj = [], [], [], []
    for r, mono in enumerate(basis):
        for pos, i in enumerate(mono):
            rest = mono[:pos] + mono[pos + 1:]
            for j in range(n1):
                rows.append(r)
                cols.append(index[tuple(sorted(rest + (j,)))])
                ii.append(i)
                jj.append(j)
    return (len(basis), np.array(rows, dtype=np.intp), np.array(cols, dtype=np.intp),
            np.array(ii, dtype=np.intp), np.array(jj, dtype=np.intp))


def generator(M, degree: int) -> np.ndarray:
    """``K`` with ``d/dt w = K w`` for the monomials ``w`` of ``degree`` in ``y``,
    ``dy/dt = M y`` (product rule)."""
    M = np.asarray(M, dtype=float)
    size, rows, cols, ii, jj = _generator_pattern(M.shape[0], degree)
    K = np.zeros(size * size)
    np.add.at(K, rows * size + cols, M[ii, jj])
    return K.reshape(size, size)


@functools.lru_cache(maxsize=None)
def _lift_pattern(n1: int, degree: int):
    """Flat target index and the ``degree`` flat factor indices of each term of ``lift``."""
    basis = monomials(n1, degree)
    index = {mono: k for k, mono in enumerate(basis)}
    target, factors = [], []
    for r, mono in enumerate(basis):
        for J in itertools.product(range(n1), repeat=degree):
            target.append(r * len(basis) + index[tuple(sorted(J))])
            factors.append([i * n1 + j for i, j in zip(mono, J)])
    return len(basis), np.array(target, dtype=np.intp), np.array(factors, dtype=np.intp).T


def lift(A, degree: int) -> np.ndarray:
    """``L`` with ``w(A y) = L w(y)`` for the monomials ``w`` of ``degree`` of ``y``.

    Examples
    --------
    >>> A = np.array([[2.0, 0.0], [1.0, 1.0]])
    >>> y = np.array([3.0, 5.0])
    >>> w = lambda v: np.array([v[0] * v[0], v[0] * v[1], v[1] * v[1]])
    >>> bool(np.allclose(lift(A, 2) @ w(y), w(A @ y)))
    True
    """
    a = np.asarray(A, dtype=float).ravel()
    size, target, factors = _lift_pattern(int(round(np.sqrt(a.size))), degree)
    terms = a[factors[0]].copy()
    for f in factors[1:]:
        terms *= a[f]
    return np.bincount(target, weights=terms, minlength=size * size).reshape(size, size)


def balance_scales(M, max_iter: int = 100) -> np.ndarray:
    """Powers of two ``d`` with ``D^-1 M D`` balanced (``D = diag(d)``; Parlett & Reinsch,
    Numer. Math. 13 (1969) 293-304; LAPACK's ``gebal`` without permutations).

    The products of a badly scaled state (a coil flux of 1e-4 beside a momentum of 1)
    span many orders of magnitude; their exponential integrals lost 4e-11 relative
    unbalanced and keep 3e-15 balanced (the scaling itself is exact).

    Examples
    --------
    >>> balance_scales(np.array([[1.0, 1024.0], [1.0, 1.0]])).tolist()
    [32.0, 1.0]
    """
    M = np.array(M, dtype=float)
    n = M.shape[0]
    d = np.ones(n)
    for _ in range(max_iter):
        done = True
        for i in range(n):
            c = np.abs(M[:, i]).sum() - abs(M[i, i])
            r = np.abs(M[i, :]).sum() - abs(M[i, i])
            if c == 0.0 or r == 0.0:
                continue
            f = 1.0
            s = c + r
            while c < r / 2.0:
                c, r, f = c * 2.0, r / 2.0, f * 2.0
            while c >= r * 2.0:
                c, r, f = c / 2.0, r * 2.0, f / 2.0
            if c + r < 0.95 * s:
                done = False
                d[i] *= f
                M[i, :] /= f
                M[:, i] *= f
        if done:
            break
    return d


@functools.lru_cache(maxsize=None)
def _monomial_index(n1: int, degree: int) -> np.ndarray:
    return np.array(monomials(n1, degree), dtype=np.intp).reshape(-1, degree)


def monomial_scales(d, degree: int) -> np.ndarray:
    """``prod(d[i] for i in mono)`` for each monomial: ``w = diag(.) w~`` when ``y = D y~``."""
    d = np.asarray(d, dtype=float)
    return np.prod(d[_monomial_index(d.size, degree)], axis=1)


@functools.lru_cache(maxsize=None)
def _square_map(n1: int) -> np.ndarray:
    """0/1 matrix ``S`` (nw^2 x nw4): ``vec(w w^T) -> degree-4 products``."""
    pairs = monomials(n1, 2)
    index4 = {mono: k for k, mono in enumerate(monomials(n1, 4))}
    nw = len(pairs)
    S = np.zeros((nw * nw, len(index4)))
    for p in range(nw):
        for q in range(nw):
            S[p * nw + q, index4[tuple(sorted(pairs[p] + pairs[q]))]] = 1.0
    return S


def square_coefficients(H, n1: int) -> np.ndarray:
    """Rows over the degree-4 products of ``(h . w)^2`` for each row ``h`` of ``H``
    (over ``vech(y y^T)``)."""
    H = np.atleast_2d(np.asarray(H, dtype=float))
    k, nw = H.shape
    return (H[:, :, None] * H[:, None, :]).reshape(k, nw * nw) @ _square_map(n1)


def affine_square_coefficients(H, n1: int):
    """For the rows ``h`` of ``H`` (over ``vech(y y^T)``) that are affine in the state (no
    product of two states): rows over ``vech(y y^T)`` of ``(h . w)^2``, so their mean
    squares need no degree-4 products. Returns ``(C, affine)``, ``C`` NaN where not affine.

    >>> C, ok = affine_square_coefficients([[0.0, 2.0, 1.0], [1.0, 0.0, 0.0]], 2)
    >>> C.tolist(), ok.tolist()      # over [x^2, x, 1]: (2 x + 1)^2; x^2 is not affine
    ([[4.0, 4.0, 1.0], [nan, nan, nan]], [True, False])
    """
    H = np.atleast_2d(np.asarray(H, dtype=float))
    pairs = monomials(n1, 2)
    lin = [k for k, (i, j) in enumerate(pairs) if j == n1 - 1]     # y_i * 1
    affine = ~np.any(np.delete(H, lin, axis=1) != 0.0, axis=1)
    h = H[:, lin]                                                   # rows over y
    C = np.full(H.shape, np.nan)
    for k, (i, j) in enumerate(pairs):
        C[:, k] = h[:, i] * h[:, j] * (1.0 if i == j else 2.0)
    C[~affine] = np.nan
    return C, affine


def track_rows(H):
    """Distinct directions of the rows of ``H`` (over ``vech(y y^T)``, constant last).

    Returns ``(R, which, scale, offset)``: ``R`` holds unit directions (max-norm 1, first
    nonzero entry positive, zero constant); signal ``k`` is
    ``scale[k] * (R[which[k]] . w) + offset[k]`` (``which[k] = -1``: constant in the mode).
    Extremes of signals that differ only by a positive factor and an offset (to a few ulps
    in each coefficient) are tracked once.
    """
    H = np.atleast_2d(np.asarray(H, dtype=float))
    V, offset = H[:, :-1], H[:, -1].copy()
    k = H.shape[0]
    which = np.full(k, -1, dtype=np.int64)
    scale = np.zeros(k)
    live = np.flatnonzero(np.any(V != 0.0, axis=1))
    if live.size == 0:
        return np.zeros((0, H.shape[1])), which, scale, offset
    Vl = V[live]
    first = Vl[np.arange(live.size), np.argmax(Vl != 0.0, axis=1)]
    a = np.max(np.abs(Vl), axis=1) * np.sign(first)
    D = Vl / a[:, None]
    # rows that agree to a few ulps in every coefficient (zeros exactly) are one direction,
    # whatever the scale of the state a coefficient multiplies: candidates by rounding,
    # each confirmed against its group's first row (a failure keeps its own row)
    keys = np.round(D, 12) + 0.0               # (+ 0.0: no negative zeros in the keys)
    seen: dict = {}
    rep = np.empty(D.shape[0], dtype=np.int64)
    for r, row in enumerate(keys):
        rep[r] = seen.setdefault(row.tobytes(), r)
    same = np.all(np.abs(D[rep] - D) <= 4 * np.finfo(float).eps * np.abs(D), axis=1)
    pick, slot = np.unique(np.where(same, rep, np.arange(D.shape[0])), return_inverse=True)
    which[live] = slot.ravel()
    R = np.hstack([D[pick], np.zeros((len(pick), 1))])
    scale[live] = a
    return R, which, scale, offset


@dataclass(frozen=True)
class WindowStats:
    """Statistics of every tracked signal over ``[t0, t1]``.

    ``integral``, ``integral_sq`` (NaN where not available), ``min``, ``max`` and the times
    ``t_min``, ``t_max`` of the extremes, one entry per signal; ``error`` bounds the
    quadrature error of ``integral`` (0 on the exact engine).
    """

    t0: float
    t1: float
    integral: np.ndarray
    integral_sq: np.ndarray
    min: np.ndarray
    max: np.ndarray
    t_min: np.ndarray
    t_max: np.ndarray
    error: np.ndarray


def window_statistics(t0, t1, per_mode, k) -> WindowStats:
    """Combine the engine's per-mode accumulators into per-signal statistics.

    ``per_mode`` holds, for each mode visited in the window, a dict with ``forms`` (k x nw),
    ``S1`` (integral of ``w``), ``S4`` (of ``w4``, or None), ``n1``, and the tracked
    extremes ``which, scale, offset, rmin, rmax, tmin, tmax``.
    """
    integral = np.zeros(k)
    integral_sq = np.zeros(k)
    vmin, vmax = np.full(k, np.inf), np.full(k, -np.inf)
    tmin, tmax = np.full(k, np.nan), np.full(k, np.nan)
    for md in per_mode:
        H = md["forms"]
        integral += H @ md["S1"]
        if md["S4"] is None:           # no degree-4 products: the affine signals' squares
            C, _ = affine_square_coefficients(H, md["n1"])
            integral_sq += C @ md["S1"]
        else:
            integral_sq += square_coefficients(H, md["n1"]) @ md["S4"]
        which, scale, offset = md["which"], md["scale"], md["offset"]
        seen = md["duration"] > 0.0
        for j in range(k):
            r = which[j]
            if r < 0:
                if seen:
                    lo = hi = offset[j]
                    tlo, thi = md["t_first"], md["t_first"]
                else:
                    continue
            else:
                if not np.isfinite(md["rmin"][r]):
                    continue
                a, b = scale[j] * md["rmin"][r], scale[j] * md["rmax"][r]
                ta, tb = md["tmin"][r], md["tmax"][r]
                lo, hi, tlo, thi = (a, b, ta, tb) if scale[j] > 0 else (b, a, tb, ta)
                lo, hi = lo + offset[j], hi + offset[j]
            if lo < vmin[j]:
                vmin[j], tmin[j] = lo, tlo
            if hi > vmax[j]:
                vmax[j], tmax[j] = hi, thi
    return WindowStats(float(t0), float(t1), integral, integral_sq, vmin, vmax, tmin, tmax,
                       np.zeros(k))
