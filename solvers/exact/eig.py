"""Stiff stretches in closed form: the eigen-decomposition of a mode (numba, packed ``F``/``I``).

When the balanced ``M = D^-1 [[A, b], [0, 0]] D`` of a mode is triangular after a
permutation (its eigenvalues are then its diagonal, exactly: a coupled mode's slow eigenvalue
would be known to ``eps ||M||`` only) and has a well-conditioned eigenbasis (``OEIG``,
written by :mod:`solvers.exact`),

    exp(M tau) = D V exp(lam tau) V^-1 D^-1,

and the products ``w`` of ``y = [x, 1]`` (of degree 2 or 4) evolve in the eigen coordinates as
``exp(mu tau)``, ``mu`` the sums of eigenvalues, so

    int_0^tau w dt = Dw lift(V) diag(phi(mu, tau)) lift(V^-1) Dw^-1 w0,
    phi(mu, tau) = (exp(mu tau) - 1) / mu      (expm1: exact for mu -> 0 and mu tau -> -inf).

The engine uses this for a stretch beyond the Taylor range (``||M|| tau > 8``): a stiff mode
(a 1e7 ohm leak beside a coil: eigenvalue -3e10/s) costs a few matrix-vector products instead
of a scaled and squared Pade exponential of the products' generator (30 x 30 for the degree-4
products).
"""
from __future__ import annotations

import math

from numba import njit

from .layout import (I_FEZ, I_FMF, I_LF, I_N1, I_OE2, I_OE2I, I_OE4, I_OE4I, I_OEIG, I_OEV, I_OEW,
                     I_OLV, I_OMU2, I_OMU4, I_ONM)
from .kmath import EXPMV_FALLBACK


@njit(cache=True, inline="always")
def stiff_eigen(F, I, mi, tau):
    """True when the stretch ``tau`` of mode ``mi`` is beyond the Taylor range and the mode
    has its eigen-decomposition."""
    mb = I[I_FMF] + mi * I[I_LF]
    return F[mb + I[I_ONM]] * abs(tau) > EXPMV_FALLBACK and F[mb + I[I_OEIG]] == 1.0


@njit(cache=True, inline="always")
def phi(mu, tau):
    """``(exp(mu tau) - 1) / mu``, ``tau`` at ``mu = 0``."""
    x = mu * tau
    if x == 0.0:
        return tau
    return math.expm1(x) / mu


@njit(cache=True)
def eig_apply(F, I, mi, y0, tau, out, increment):
    """``F[out:out+n1]`` = ``exp(M tau) y0`` of mode ``mi``, or its increment
    ``(exp(M tau) - I) y0`` (accurate for slow components) when ``increment``."""
    n1 = I[I_N1]
    mb = I[I_FMF] + mi * I[I_LF]
    lam, V, W, z = mb + I[I_OLV], mb + I[I_OEV], mb + I[I_OEW], I[I_FEZ]
    for a in range(n1):
        s = 0.0
        for k in range(n1):
            s += F[W + a * n1 + k] * F[y0 + k]
        x = F[lam + a] * tau
        F[z + a] = s * (math.expm1(x) if increment else math.exp(x))
    for i in range(n1):
        s = 0.0
        for a in range(n1):
            s += F[V + i * n1 + a] * F[z + a]
        F[out + i] = s


@njit(cache=True)
def eig_integral(F, I, mi, degree, v, tau, out):
    """``F[out:]`` = ``int_0^tau w dt`` in the balanced coordinates, ``F[v:]`` the balanced
    products at the start (degree 2 or 4)."""
    mb = I[I_FMF] + mi * I[I_LF]
    if degree == 2:
        T, Ti, mu = mb + I[I_OE2], mb + I[I_OE2I], mb + I[I_OMU2]
        n1 = I[I_N1]
        d = n1 * (n1 + 1) // 2
    else:
        T, Ti, mu = mb + I[I_OE4], mb + I[I_OE4I], mb + I[I_OMU4]
        n1 = I[I_N1]
        d = n1 * (n1 + 1) * (n1 + 2) * (n1 + 3) // 24
    z = I[I_FEZ]
    for a in range(d):
        s = 0.0
        for k in range(d):
            s += F[Ti + a * d + k] * F[v + k]
        F[z + a] = s * phi(F[mu + a], tau)
    for i in range(d):
        s = 0.0
        for a in range(d):
            s += F[T + i * d + a] * F[z + a]
        F[out + i] = s
