"""Allocation-free vector kernels on matrices stored flat in table rows (numba).

The exact engine keeps every per-mode matrix row-major inside one row of a
2-D table (``A[row, off + i*d + k]``), so the hot loop passes whole tables
and offsets, never array views: this keeps numba's reference counting out
of the inner loop.

``expmv`` computes ``exp(t A) v`` by a truncated Taylor series with
scaling (``s`` steps of norm <= 1, the number of terms fixed by the
remainder bound ``|tA/s|^(k+1)/(k+1)! < 2^-53``), in the spirit of
Al-Mohy & Higham (2011); beyond a norm of ``EXPMV_FALLBACK`` it uses the
Pade ``expm_nb`` instead.

Examples
--------
>>> import numpy as np
>>> from solvers._kern_math import expmv
>>> A = np.array([[0.0, -1.0, 1.0, 0.0]])          # 2x2 rotation generator, row 0
>>> out, w1, w2 = np.empty(2), np.empty(2), np.empty(2)
>>> expmv(A, 0, 0, 2, 1.0, np.pi, np.array([1.0, 0.0]), out, w1, w2)
>>> np.round(out, 12).tolist()
[-1.0, 0.0]
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._linalg import expm_nb

EXPMV_FALLBACK = 16.0
TAYLOR_TOL = 1.1e-16


@njit(cache=True)
def mv(A, row, off, d, x, y):
    """``y[:d] = A[row, off:off+d*d].reshape(d, d) @ x[:d]``."""
    for i in range(d):
        s = 0.0
        base = off + i * d
        for k in range(d):
            s += A[row, base + k] * x[k]
        y[i] = s


@njit(cache=True)
def rdot(A, row, off, y, d):
    """``A[row, off:off+d] @ y[:d]``."""
    s = 0.0
    for k in range(d):
        s += A[row, off + k] * y[k]
    return s


@njit(cache=True)
def expmv(A, row, off, d, nrm, t, v, out, w1, w2):
    """``out[:d] = exp(t * A_flat) @ v[:d]`` with ``nrm = ||A||_1`` (allocation-free
    except in the large-norm fallback). ``out`` must not alias ``v``."""
    for i in range(d):
        out[i] = v[i]
    a = nrm * abs(t)
    if a == 0.0:
        return
    if a > EXPMV_FALLBACK:
        M = np.empty((d, d))
        for i in range(d):
            for k in range(d):
                M[i, k] = A[row, off + i * d + k]
        P = expm_nb(M, t)
        for i in range(d):
            s = 0.0
            for k in range(d):
                s += P[i, k] * v[k]
            out[i] = s
        return
    s = int(math.ceil(a))
    h = t / s
    an = a / s
    kmax = 0
    c = 1.0
    while c * an / (kmax + 1) >= TAYLOR_TOL and kmax < 40:
        kmax += 1
        c *= an / kmax
    for _ in range(s):
        for i in range(d):
            w1[i] = out[i]
        for k in range(1, kmax + 1):
            mv(A, row, off, d, w1, w2)
            f = h / k
            for i in range(d):
                w1[i] = f * w2[i]
                out[i] += w1[i]
