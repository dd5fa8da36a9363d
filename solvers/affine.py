"""Exact propagation of affine dynamics with quadratic energy integrals.

Within one mode the dynamic states obey ``dx/dt = A x + b`` and each energy
integral ``dE_k/dt = x^T Q_k x + L_k . x + c_k``. With ``y = [x, 1]`` the
dynamics are linear, ``dy/dt = M y`` with ``M = [[A, b], [0, 0]]``, and the
products ``w = vech(y y^T)`` (upper triangle, which contains ``x`` and ``1``
themselves) evolve linearly too, ``dw/dt = K w``. Every ``dE_k/dt`` is a
linear form ``H_k . w``, so a single matrix exponential of
``[[K, 0], [H, 0]]`` gives the exact energy increments.

Examples
--------
RL circuit ``L di/dt = V - R i`` with ``E = int R i^2 dt``:

>>> import numpy as np
>>> from solvers.affine import propagate
>>> V, R, L = 1.0, 2.0, 0.5
>>> A, b = np.array([[-R / L]]), np.array([V / L])
>>> Q, Lk, c = np.array([[[R]]]), np.zeros((1, 1)), np.zeros(1)
>>> z = propagate(A, b, np.array([0.0, 0.0]), 10.0, (Q, Lk, c))
>>> round(float(z[0]), 12)   # i -> V/R
0.5
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ._affine_forms import augment, pair_index, quadratic_generator
from ._linalg import expm_nb

__all__ = ["augment", "pair_index", "quadratic_generator", "propagate", "propagate_nb"]


@njit(cache=True)
def products_nb(y, w):
    """Fill ``w`` with ``vech(y y^T)``."""
    n1 = y.shape[0]
    p = 0
    for i in range(n1):
        for j in range(i, n1):
            w[p] = y[i] * y[j]
            p += 1
    return w


@njit(cache=True)
def propagate_nb(M, G, n, m, z0, h):
    """Exact state ``[x, E]`` after time ``h`` from ``z0`` (numba)."""
    n1 = n + 1
    nw = n1 * (n1 + 1) // 2
    y0 = np.empty(n1)
    for i in range(n):
        y0[i] = z0[i]
    y0[n] = 1.0
    Phi = expm_nb(M, h)
    z = np.empty(n + m)
    for i in range(n):
        s = 0.0
        for k in range(n1):
            s += Phi[i, k] * y0[k]
        z[i] = s
    if m > 0:
        w0 = np.empty(nw)
        products_nb(y0, w0)
        Pg = expm_nb(G, h)
        for r in range(m):
            s = 0.0
            for p in range(nw):
                s += Pg[nw + r, p] * w0[p]
            z[n + r] = z0[n + r] + s
    return z


def propagate(A, b, z0, h, quadratic=None):
    """Exact solution at time ``h`` of the affine system with integrals.

    Parameters
    ----------
    A, b : array_like
        ``dx/dt = A x + b`` over the ``n`` dynamic states.
    z0 : array_like, shape (n + m,)
        Initial ``[x, E]``.
    h : float
        Elapsed time.
    quadratic : tuple (Q, L, c) or None
        Integrand of the ``m`` energy integrals.

    Returns
    -------
    ndarray, shape (n + m,)

    Examples
    --------
    >>> import numpy as np
    >>> z = propagate([[0.0]], [2.0], [1.0, 0.0], 3.0,
    ...               (np.zeros((1, 1, 1)), np.ones((1, 1)), np.zeros(1)))
    >>> np.round(z, 12).tolist()   # x = 1 + 2t, E = int x dt = 3 + 9
    [7.0, 12.0]
    """
    M = augment(A, b)
    n = M.shape[0] - 1
    G = quadratic_generator(A, b, quadratic)
    nw = (n + 1) * (n + 2) // 2
    m = G.shape[0] - nw
    z0 = np.asarray(z0, dtype=float).reshape(n + m)
    return propagate_nb(np.ascontiguousarray(M), np.ascontiguousarray(G), n, m, z0, float(h))
