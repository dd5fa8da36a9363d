"""Closed-form solutions of small affine systems with quadratic integrals, written
to stay accurate when the system is stiff (a reference for the engines' tests).

For ``dz/dt = B z + beta`` with one or two states and real distinct
eigenvalues (``det B != 0``): ``z = z_eq + sum_k V_k u_k e^{lambda_k t}``,
so ``int z`` and ``int z z^T`` are sums of ``phi(mu) = (e^{mu t} - 1)/mu``
over ``mu = lambda_k`` and ``lambda_k + lambda_l`` (``expm1``, no
cancellation). The eigenvalues come from the stable quadratic formula with
the small one as ``det / lambda_fast`` (a backward-stable eigensolver would
give the slow eigenvalue of a 1e12-stiff matrix to ``eps ||B||`` only).
"""
from __future__ import annotations

import numpy as np


def _phi(mu, t):
    return t if mu == 0.0 else np.expm1(mu * t) / mu


def _eig2(B):
    """Eigenvalues and eigenvectors (columns) of a 2x2 matrix with real spectrum."""
    tr, det = B[0, 0] + B[1, 1], B[0, 0] * B[1, 1] - B[0, 1] * B[1, 0]
    disc = (B[0, 0] - B[1, 1]) ** 2 + 4 * B[0, 1] * B[1, 0]
    assert disc > 0, "complex or repeated eigenvalues"
    lf = 0.5 * (tr + np.copysign(np.sqrt(disc), tr))
    lam = np.array([lf, det / lf])
    V = np.empty((2, 2))
    for k, mu in enumerate(lam):
        # (B - mu I) v = 0: take the better conditioned of the two row forms
        v1 = np.array([B[0, 1], mu - B[0, 0]])
        v2 = np.array([mu - B[1, 1], B[1, 0]])
        v = v1 if np.abs(v1).max() >= np.abs(v2).max() else v2
        V[:, k] = v / np.abs(v).max()
    return lam, V


def affine_integrals(B, beta, z0, t):
    """``z(t)``, ``int_0^t z`` and ``int_0^t z z^T`` of ``dz/dt = B z + beta``."""
    B = np.atleast_2d(np.asarray(B, dtype=float))
    beta, z0 = np.asarray(beta, dtype=float), np.asarray(z0, dtype=float)
    if B.shape == (1, 1):
        lam, V, Vi = np.array([B[0, 0]]), np.ones((1, 1)), np.ones((1, 1))
        zeq = np.array([-beta[0] / B[0, 0]])
    else:
        lam, V = _eig2(B)
        det = B[0, 0] * B[1, 1] - B[0, 1] * B[1, 0]
        zeq = -np.array([B[1, 1] * beta[0] - B[0, 1] * beta[1],
                         B[0, 0] * beta[1] - B[1, 0] * beta[0]]) / det
        dv = V[0, 0] * V[1, 1] - V[0, 1] * V[1, 0]
        Vi = np.array([[V[1, 1], -V[0, 1]], [-V[1, 0], V[0, 0]]]) / dv
    u = Vi @ (z0 - zeq)
    z = zeq + V @ (u * np.exp(lam * t))
    p1 = np.array([_phi(mu, t) for mu in lam])
    iz = zeq * t + V @ (u * p1)
    vu = V * u
    izz = np.outer(zeq, zeq) * t + np.outer(zeq, vu @ p1) + np.outer(vu @ p1, zeq)
    for k in range(lam.size):
        for m in range(lam.size):
            izz += np.outer(vu[:, k], vu[:, m]) * _phi(lam[k] + lam[m], t)
    return z, iz, izz


def energies(quad, x_int, xx_int, t):
    """``int (x^T Q_k x + L_k x + c_k) dt`` from ``int x`` and ``int x x^T``."""
    Q, L, c = quad
    return np.einsum("kij,ij->k", Q, xx_int) + L @ x_int + c * t


def with_constant_first(w, z, iz, izz, t):
    """Prepend a state held at ``w`` to ``(z, int z, int z z^T)``."""
    x = np.concatenate([[w], z])
    ix = np.concatenate([[w * t], iz])
    ixx = np.empty((z.size + 1, z.size + 1))
    ixx[0, 0] = w * w * t
    ixx[0, 1:] = ixx[1:, 0] = w * iz
    ixx[1:, 1:] = izz
    return x, ix, ixx
