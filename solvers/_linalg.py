"""Small dense linear algebra compiled with numba: matrix exponential and helpers.

The matrices met in the exact engine are tiny (a few to a few tens of rows),
so plain loops beat BLAS/LAPACK calls, and everything can be called from
other ``@njit`` code without a Python round-trip.

The exponential is Higham's scaling and squaring with diagonal Pade
approximants of degree 3, 5, 7, 9 or 13 chosen from the 1-norm
(N. J. Higham, SIAM J. Matrix Anal. Appl. 26 (2005) 1179-1193), with the
squarings done on ``exp - I`` (all but the last three). Plain squaring
multiplies the rounding error of a slow mode's factor ``1 + mu*tau`` by
``2^s``, i.e. by the stiffness ``||A|| t``: with an eigenvalue of -6e12
beside a slow one, a 10 ms step lost 1e-3 relative in the slow states and
energies. In deviation form the error grows like ``s * eps``. Zero rows
and columns of ``A`` give exact identity rows/columns (a state with zero
rate, and the constant of ``[[A, b], [0, 0]]``, stay exactly constant).

Examples
--------
>>> import numpy as np
>>> from solvers._linalg import expm
>>> E = expm(np.array([[0.0, 1.0], [0.0, 0.0]]))
>>> E.tolist()
[[1.0, 1.0], [0.0, 1.0]]
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import _jitcache

_jitcache.refresh()      # the package's numba modules all import this one first

__all__ = ["expm", "expm_nb", "expm2_nb", "expm2_inc_nb", "matmul_nb", "matvec_nb", "solve_nb",
           "copy1", "copy2"]

# Pade coefficients b_k of degrees 3, 5, 7, 9, 13, concatenated (offsets in _OFF),
# and the 1-norm bounds theta_m (Higham 2005, Table 2.3).
_COEF = (120.0, 60.0, 12.0, 1.0,
         30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0,
         17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0,
         17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0,
         2162160.0, 110880.0, 3960.0, 90.0, 1.0,
         64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
         1187353796428800.0, 129060195264000.0, 10559470521600.0,
         670442572800.0, 33522128640.0, 1323241920.0, 40840800.0, 960960.0,
         16380.0, 182.0, 1.0)
_OFF = (0, 4, 10, 18, 28)
_DEG = (3, 5, 7, 9, 13)
_THETA = (1.495585217958292e-2, 2.539398330063230e-1, 9.504178996162932e-1,
          2.097847961257068e0, 5.371920351148152e0)
N_PLAIN = 3     # last squarings done on exp itself rather than on exp - I


@njit(cache=True)
def matmul_nb(A, B, out):
    """out = A @ B for small C-contiguous float64 matrices (out must not alias)."""
    n, k = A.shape
    p = B.shape[1]
    for i in range(n):
        for j in range(p):
            out[i, j] = 0.0
        for q in range(k):
            a = A[i, q]
            if a != 0.0:
                for j in range(p):
                    out[i, j] += a * B[q, j]
    return out


@njit(cache=True)
def matvec_nb(A, x, out):
    """out = A @ x for a small matrix (out must not alias x)."""
    n, k = A.shape
    for i in range(n):
        s = 0.0
        for q in range(k):
            s += A[i, q] * x[q]
        out[i] = s
    return out


@njit(cache=True)
def copy1(dst, src, n, dst_off, src_off):
    """dst[dst_off:dst_off+n] = src[src_off:src_off+n] (a loop: cheap to compile)."""
    for i in range(n):
        dst[dst_off + i] = src[src_off + i]


@njit(cache=True)
def copy2(dst, src, r, c, r_off, c_off):
    """dst[:r, :c] = src[r_off:r_off+r, c_off:c_off+c]."""
    for i in range(r):
        for j in range(c):
            dst[i, j] = src[r_off + i, c_off + j]


@njit(cache=True)
def solve_nb(Q, P):
    """Solve ``Q X = P`` by Gaussian elimination with partial pivoting (on copies)."""
    n = Q.shape[0]
    p = P.shape[1]
    A = Q.copy()
    X = P.copy()
    for c in range(n):
        piv = c
        big = abs(A[c, c])
        for r in range(c + 1, n):
            if abs(A[r, c]) > big:
                big = abs(A[r, c])
                piv = r
        if piv != c:
            for j in range(n):
                tmp = A[c, j]
                A[c, j] = A[piv, j]
                A[piv, j] = tmp
            for j in range(p):
                tmp = X[c, j]
                X[c, j] = X[piv, j]
                X[piv, j] = tmp
        inv = 1.0 / A[c, c]
        for r in range(c + 1, n):
            f = A[r, c] * inv
            if f != 0.0:
                for j in range(c + 1, n):
                    A[r, j] -= f * A[c, j]
                for j in range(p):
                    X[r, j] -= f * X[c, j]
    for c in range(n - 1, -1, -1):
        inv = 1.0 / A[c, c]
        for j in range(p):
            s = X[c, j]
            for q in range(c + 1, n):
                s -= A[c, q] * X[q, j]
            X[c, j] = s * inv
    return X


@njit(cache=True)
def _square_dev(D, tmp, k):
    """``k`` squarings in deviation form, ``D <- 2 D + D^2`` (``D = R - I``)."""
    n = D.shape[0]
    for _ in range(k):
        matmul_nb(D, D, tmp)
        for i in range(n):
            for j in range(n):
                tmp[i, j] += 2.0 * D[i, j]
        D, tmp = tmp, D
    return D, tmp


@njit(cache=True)
def _finish(D, tmp, k, zc, alpha):
    """``R = I + D``, then ``k`` plain squarings, then undo the output-row scaling."""
    n = D.shape[0]
    R = D.copy()
    W = np.empty_like(tmp)
    for i in range(n):
        R[i, i] += 1.0
    for _ in range(k):
        matmul_nb(R, R, W)
        R, W = W, R
    if alpha != 1.0:
        for i in range(n):
            if zc[i]:
                for j in range(n):
                    if j != i:
                        R[i, j] /= alpha
    return R


@njit(cache=True)
def _pade_dev(A, scale):
    """``(D, s, zc, alpha)``: ``D = r(X) - I`` for the Pade approximant ``r`` of
    ``X = scale * S A S^-1 / 2^s``, with ``S`` scaling the output rows ``zc``
    (rows whose own column is zero) by ``alpha``."""
    n = A.shape[0]
    zr = np.zeros(n, dtype=np.bool_)
    zc = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        r = True
        c = True
        for j in range(n):
            r = r and A[i, j] == 0.0
            c = c and A[j, i] == 0.0
        zr[i] = r
        zc[i] = c
    # output rows: similarity scaling by alpha = 2^k (exact) to the norm of the rest
    n_rest = 0.0
    n_out = 0.0
    for j in range(n):
        cr = 0.0
        co = 0.0
        for i in range(n):
            if zc[i]:
                co += abs(A[i, j])
            else:
                cr += abs(A[i, j])
        n_rest = max(n_rest, cr)
        n_out = max(n_out, co)
    alpha = 1.0
    if n_out > n_rest > 0.0:
        alpha = 2.0 ** math.floor(math.log2(n_rest / n_out))
    As = np.empty((n, n))
    nrm = 0.0
    for j in range(n):
        col = 0.0
        for i in range(n):
            v = A[i, j] * alpha if zc[i] else A[i, j]
            As[i, j] = v
            col += abs(v)
        nrm = max(nrm, col)
    nrm *= abs(scale)
    if nrm == 0.0:
        return np.zeros((n, n)), 0, zc, 1.0
    # Pade degree from the norm; beyond theta_13 scale by 2^-s
    d = 4
    for k in range(4):
        if nrm <= _THETA[k]:
            d = k
            break
    s = 0
    if d == 4 and nrm > _THETA[4]:
        s = int(math.ceil(math.log2(nrm / _THETA[4])))
    f = scale * 0.5 ** s
    for i in range(n):
        for j in range(n):
            As[i, j] *= f
    A2 = np.empty((n, n))
    matmul_nb(As, As, A2)
    # V = sum b_2k A^2k, U = A sum b_2k+1 A^2k, powers built by repeated A2 products
    V = np.zeros((n, n))
    U0 = np.zeros((n, n))
    P = np.zeros((n, n))
    for i in range(n):
        P[i, i] = 1.0
    tmp = np.empty((n, n))
    off = _OFF[d]
    deg = _DEG[d]
    for k in range(0, deg + 1, 2):
        bv = _COEF[off + k]
        bu = _COEF[off + k + 1]
        for i in range(n):
            for j in range(n):
                V[i, j] += bv * P[i, j]
                U0[i, j] += bu * P[i, j]
        if k + 2 <= deg:
            matmul_nb(P, A2, tmp)
            P, tmp = tmp, P
    U = np.empty((n, n))
    matmul_nb(As, U0, U)
    for i in range(n):
        for j in range(n):
            tmp[i, j] = V[i, j] - U[i, j]     # denominator
            U[i, j] *= 2.0                    # r - 1 = (V - U)^-1 2U
    D = solve_nb(tmp, U)
    for i in range(n):
        for j in range(n):
            if zr[i] or zc[j]:
                D[i, j] = 0.0                 # structural: exact identity rows/columns
    return D, s, zc, alpha


@njit(cache=True)
def expm2_nb(A, scale, q):
    """``(exp(scale A), exp(2^q scale A))`` of a small square matrix (numba).

    One Pade approximant serves both. Squarings run in deviation form
    ``D = exp(.) - I`` (``D <- 2D + D^2``) except the last ``N_PLAIN``, so a
    slow mode's factor ``1 + mu tau`` is never rounded to ``1 + O(eps)``
    and then raised to the power ``2^s``; the last plain squarings keep
    decayed entries small in absolute terms. Rows of outputs (rows whose own
    column is zero: energy integrals) are scaled by a power of two so they
    do not inflate the norm, hence ``s``. Zero rows and columns of ``A``
    give exact identity rows and columns.

    Parameters
    ----------
    A : ndarray, shape (n, n), C-contiguous
    scale : float
    q : int
        Doublings between the two results (0: twice the same).

    Returns
    -------
    (ndarray, ndarray)
    """
    D, s, zc, alpha = _pade_dev(A, scale)
    tmp = np.empty_like(D)
    la = max(s - N_PLAIN, 0)
    lb = max(s + q - N_PLAIN, 0)
    D, tmp = _square_dev(D, tmp, la)
    Ra = _finish(D, tmp, s - la, zc, alpha)
    if q == 0:
        return Ra, Ra.copy()
    D, tmp = _square_dev(D, tmp, lb - la)
    return Ra, _finish(D, tmp, s + q - lb, zc, alpha)


@njit(cache=True)
def _mixed(D, R, zc, alpha):
    """Rows of ``D = exp - I`` where the diagonal of exp is >= 1/2 (flag 1), of
    ``R = exp`` elsewhere (flag 0): ``exp @ y = flag * y + S @ y`` per row."""
    n = D.shape[0]
    S = R.copy()
    f = np.zeros(n)
    for i in range(n):
        if D[i, i] >= -0.5:
            f[i] = 1.0
            for j in range(n):
                S[i, j] = D[i, j] / alpha if (zc[i] and j != i) else D[i, j]
    return S, f


@njit(cache=True)
def expm2_inc_nb(A, scale, q):
    """As :func:`expm2_nb`, in increment form: ``(Sa, fa, Sb, fb)`` with
    ``exp(.) @ y = f * y + S @ y``.

    Rows that do not decay much (exp diagonal >= 1/2: slow modes, constants)
    are the deviation ``exp - I``, squared in deviation form throughout, so
    propagating many equal steps adds accurate increments to a slow state
    instead of multiplying it by the same rounded ``1 - 1e-15`` each time (a
    drift of N eps that the energy integrals do not share); decaying rows
    are ``exp`` itself, accurate relative to the decayed result.
    """
    D, s, zc, alpha = _pade_dev(A, scale)
    tmp = np.empty_like(D)
    # deviation-form levels: la (then plain squarings: Ra), s (DA), lb (Rb), s + q (DB);
    # la <= min(s, lb) <= max(s, lb) <= s + q
    la, lb = max(s - N_PLAIN, 0), max(s + q - N_PLAIN, 0)
    D, tmp = _square_dev(D, tmp, la)
    Ra = _finish(D, tmp, s - la, zc, alpha)
    lo, hi = min(s, lb), max(s, lb)
    D, tmp = _square_dev(D, tmp, lo - la)
    Dlo = D.copy()
    D, tmp = _square_dev(D, tmp, hi - lo)
    if lo == s:
        DA = Dlo
        Rb = _finish(D, tmp, s + q - lb, zc, alpha)
    else:
        DA = D.copy()
        Rb = _finish(Dlo, tmp, s + q - lb, zc, alpha)
    D, tmp = _square_dev(D, tmp, s + q - hi)
    Sa, fa = _mixed(DA, Ra, zc, alpha)
    Sb, fb = _mixed(D, Rb, zc, alpha)
    return Sa, fa, Sb, fb


@njit(cache=True)
def expm_nb(A, scale):
    """``exp(scale * A)`` of a small square float64 matrix (numba); see :func:`expm2_nb`.

    Parameters
    ----------
    A : ndarray, shape (n, n), C-contiguous
    scale : float

    Returns
    -------
    ndarray, shape (n, n)
    """
    return expm2_nb(A, scale, 0)[0]


def expm(A):
    """Matrix exponential (numba implementation), callable from Python.

    Parameters
    ----------
    A : array_like, shape (n, n)

    Returns
    -------
    ndarray, shape (n, n)

    Examples
    --------
    >>> import numpy as np
    >>> from solvers._linalg import expm
    >>> float(expm(np.array([[np.log(2.0)]]))[0, 0])
    2.0
    """
    A = np.ascontiguousarray(A, dtype=np.float64)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError("expm needs a square matrix")
    return expm_nb(A, 1.0)
