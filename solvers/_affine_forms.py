"""Augmented matrix and quadratic-product generator of affine dynamics (numpy only).

The math is in :mod:`solvers.affine`, which re-exports these; this module
exists so that the exact engine can build its tables without importing numba.

Examples
--------
>>> import numpy as np
>>> from solvers._affine_forms import augment
>>> augment([[0.0]], [1.0]).tolist()
[[0.0, 1.0], [0.0, 0.0]]
"""
from __future__ import annotations

import functools

import numpy as np

__all__ = ["augment", "pair_index", "quadratic_generator"]


def augment(A, b):
    """Return ``M = [[A, b], [0, 0]]`` (the constant appended as a state).

    Examples
    --------
    >>> import numpy as np
    >>> augment(np.array([[-1.0]]), np.array([2.0])).tolist()
    [[-1.0, 2.0], [0.0, 0.0]]
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n] = np.asarray(b, dtype=float).reshape(n)
    return M


def pair_index(n1):
    """Index table ``P[i, j]`` of the pair ``(min(i,j), max(i,j))`` in ``vech`` order.

    Examples
    --------
    >>> pair_index(2).tolist()
    [[0, 1], [1, 2]]
    """
    P = np.empty((n1, n1), dtype=np.int64)
    p = 0
    for i in range(n1):
        for j in range(i, n1):
            P[i, j] = P[j, i] = p
            p += 1
    return P


def quadratic_generator(A, b, quadratic=None):
    """Generator ``G`` of ``[w, E]``: ``d/dt [w; E] = G [w; E]``.

    Parameters
    ----------
    A, b : array_like
        Affine dynamics of the ``n`` dynamic states.
    quadratic : tuple (Q, L, c) or None
        ``Q[m, n, n]``, ``L[m, n]``, ``c[m]``; None means no integrals.

    Returns
    -------
    ndarray, shape (nw + m, nw + m)
        With ``nw = (n+1)(n+2)/2``; rows ``nw:`` are the integrand forms.

    Examples
    --------
    >>> import numpy as np
    >>> G = quadratic_generator([[0.0]], [1.0], (np.ones((1, 1, 1)), np.zeros((1, 1)), np.zeros(1)))
    >>> G.shape
    (4, 4)
    """
    M = augment(A, b)
    n1 = M.shape[0]
    n = n1 - 1
    nw = n1 * (n1 + 1) // 2
    if quadratic is None:
        Q, Lk, c = np.zeros((0, n, n)), np.zeros((0, n)), np.zeros(0)
    else:
        Q, Lk, c = (np.asarray(q, dtype=float) for q in quadratic)
        Q = Q.reshape(-1, n, n)
        Lk = Lk.reshape(-1, n)
        c = c.reshape(-1)
    m = Q.shape[0]
    G = np.zeros((nw + m, nw + m))
    # d(y_i y_j) = sum_k M_ik y_k y_j + y_i M_jk y_k (the product rule, vectorized)
    rows, cols, ii, kk = _product_rule(n1)
    np.add.at(G, (rows, cols), M[ii, kk])
    if m:
        P = pair_index(n1)
        H = np.zeros((m, nw))
        iu, ju = np.triu_indices(n)
        sym = Q + np.transpose(Q, (0, 2, 1)) - Q * np.eye(n)[None]   # y_i y_j, i <= j
        H[:, P[iu, ju]] = sym[:, iu, ju]
        H[:, P[np.arange(n), n]] += Lk
        H[:, P[n, n]] += c
        G[nw:, :nw] = H
    return G


@functools.lru_cache(maxsize=None)
def _product_rule(n1):
    """Index arrays of ``G[p, P[k, j]] += M[i, k]`` and ``G[p, P[i, k]] += M[j, k]``."""
    P = pair_index(n1)
    rows, cols, ii, kk = [], [], [], []
    for i in range(n1):
        for j in range(i, n1):
            for k in range(n1):
                rows += [P[i, j], P[i, j]]
                cols += [P[k, j], P[i, k]]
                ii += [i, j]
                kk += [k, k]
    return (np.array(rows), np.array(cols), np.array(ii), np.array(kk))
