"""Small dense linear algebra compiled with numba: matrix exponential and helpers.

The matrices met in the exact engine are tiny (a few to a few tens of rows),
so plain loops beat BLAS/LAPACK calls, and everything can be called from
other ``@njit`` code without a Python round-trip.

The exponential is Higham's scaling and squaring with diagonal Pade
approximants of degree 3, 5, 7, 9 or 13 chosen from the 1-norm
(N. J. Higham, SIAM J. Matrix Anal. Appl. 26 (2005) 1179-1193). Zero rows
and columns of ``A`` give exact identity rows/columns (the constant row of
the augmented affine blocks ``[[A, b], [0, 0]]`` stays exactly 1 through
the squarings).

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

__all__ = ["expm", "expm_nb", "matmul_nb", "matvec_nb", "solve_nb", "copy1", "copy2"]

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
def expm_nb(A, scale):
    """``exp(scale * A)`` of a small square float64 matrix (numba).

    Parameters
    ----------
    A : ndarray, shape (n, n), C-contiguous
    scale : float

    Returns
    -------
    ndarray, shape (n, n)
    """
    n = A.shape[0]
    nrm = 0.0
    for j in range(n):
        col = 0.0
        for i in range(n):
            col += abs(A[i, j])
        nrm = max(nrm, col)
    nrm *= abs(scale)
    R = np.zeros((n, n))
    for i in range(n):
        R[i, i] = 1.0
    if nrm == 0.0:
        return R
    # Pade degree from the norm; beyond theta_13 scale by 2^-s
    d = 4
    for q in range(4):
        if nrm <= _THETA[q]:
            d = q
            break
    s = 0
    if d == 4 and nrm > _THETA[4]:
        s = int(math.ceil(math.log2(nrm / _THETA[4])))
    f = scale * 0.5 ** s
    As = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            As[i, j] = f * A[i, j]
    A2 = np.empty((n, n))
    matmul_nb(As, As, A2)
    # V = sum b_2k A^2k, U = A sum b_2k+1 A^2k, powers built by repeated A2 products
    V = np.zeros((n, n))
    U0 = np.zeros((n, n))
    P = R.copy()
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
            P[i, j] = V[i, j] + U[i, j]       # numerator
            tmp[i, j] = V[i, j] - U[i, j]     # denominator
    R = solve_nb(tmp, P)
    # a zero row (column) of A gives an identity row (column) of exp(A) exactly;
    # enforcing it keeps the constant row of [[A, b], [0, 0]] at 1, which the
    # squarings below would otherwise amplify (1 + ulp)^(2^s)
    for i in range(n):
        zr = True
        zc = True
        for j in range(n):
            zr = zr and A[i, j] == 0.0
            zc = zc and A[j, i] == 0.0
        for j in range(n):
            if zr:
                R[i, j] = 1.0 if i == j else 0.0
            if zc:
                R[j, i] = 1.0 if i == j else 0.0
    for _ in range(s):
        matmul_nb(R, R, tmp)
        R, tmp = tmp, R
    return R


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
