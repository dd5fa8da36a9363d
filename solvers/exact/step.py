"""Leaf steps of the exact engine's hot loop (numba, packed ``F``/``I``): the
exact state and energy integrals over a stretch of one mode, compensated state
sums, state noise for the guards, samples.

A step adds increments to the state and to the integrals, as Kahan-compensated
sums (``F[I_FCMP:]`` keeps the low-order parts from one step to the next;
rows that decay strongly take the propagated value itself). Rounding each
``x + dx`` instead drifted a large state (a capacitor at 30 V) by up to half
an ulp per step, the same way at every period of a steady PWM, while its
energy integrals did not: the balance opened by 2e-10 in 25,600 periods.
"""
from __future__ import annotations

from numba import njit

from .layout import (F_DT, F_RELX, I_CAE, I_CPE, I_CPH, I_FCF, I_FCMP, I_FMF, I_FPV, I_FS0, I_FS1,
                     I_FS2, I_FS3, I_FSG, I_FW1, I_FW2, I_FWV, I_FWV2, I_FXS, I_FY0, I_ICI, I_LC,
                     I_LCI, I_LF, I_M, I_N, I_N1, I_NB, I_NMODES, I_NS, I_NW, I_OAL, I_OD2, I_OEIG,
                     I_OG, I_OM, I_ONG, I_ONK, I_ONM, I_S)
from .eig import eig_apply, eig_integral, stiff_eigen
from .kmath import EXPMV_FALLBACK, copyv, expmv, expmv_int, expmv_mixed


FLUSH_EVERY = 1024.0      # intervals summed per slot before their energies are applied


@njit(cache=True, inline="always")
def products(F, y, n1, w):
    """``F[w:] = vech(y y^T)`` (upper triangle, row by row) of ``y = F[y:y+n1]``."""
    p = 0
    for i in range(n1):
        for j in range(i, n1):
            F[w + p] = F[y + i] * F[y + j]
            p += 1


@njit(cache=True, inline="always")
def push_sample(SF, ld, SI, I, t, F, z, N, mi):
    """Sample ``k = I[I_NS]``: ``SF[:, k] = [t, F[z:z+N]]`` (row-major, ``ld`` columns)."""
    k = I[I_NS]
    SF[k] = t
    for i in range(N):
        SF[(1 + i) * ld + k] = F[z + i]
    SI[k] = mi
    I[I_NS] = k + 1


@njit(cache=True, inline="always")
def acc(F, cm, i, base, inc, dst):
    """``F[dst] = base + inc``, compensated (Kahan): ``F[cm + i]`` carries the rounding
    from one step to the next, so equal increments do not drift a large state."""
    y = inc + F[cm + i]
    t = base + y
    F[cm + i] = y - (t - base)
    F[dst] = t


@njit(cache=True)
def energy(F, I, mi, z0, tau, out, comp):
    """``F[out+n:]`` = exact energies at ``tau`` into mode ``mi`` from state ``F[z0:]``
    (``y0`` must already hold ``[x0, 1]``); ``comp``: a step (compensated sums).

    ``E(tau) = H int_0^tau w`` with ``w = vech(y y^T)``, ``dw/dt = K w``: a Taylor
    series on ``K`` alone; beyond the Taylor range the exponential of all of ``G``.
    Uses the scratch ``wv``, ``wv2``, ``w1``, ``w2`` and ``s3``.
    """
    n, m, n1, nw, nb = I[I_N], I[I_M], I[I_N1], I[I_NW], I[I_NB]
    mb = I[I_FMF] + mi * I[I_LF]
    wv, wv2 = I[I_FWV], I[I_FWV2]
    alpha = F[mb + I[I_OAL]]
    og = mb + I[I_OG]
    products(F, I[I_FY0], n1, wv)
    if F[mb + I[I_ONK]] * abs(tau) <= EXPMV_FALLBACK:
        expmv_int(F, og, nb, nw, F[mb + I[I_ONK]], tau, wv, wv2, I[I_FW1], I[I_FW2], I[I_FS3])
        for r in range(m):
            s = 0.0
            for p in range(nw):
                s += F[og + (nw + r) * nb + p] * F[wv2 + p]
            F[I[I_FW1] + r] = s / alpha
    elif F[mb + I[I_OEIG]] == 1.0:
        # beyond the Taylor range, in closed form: the products' integral in the mode's
        # eigen coordinates (balanced), then the integrand rows
        sc = mb + I[I_OD2]
        for p in range(nw):
            F[wv + p] /= F[sc + p]
        eig_integral(F, I, mi, 2, wv, tau, wv2)
        for r in range(m):
            s = 0.0
            for p in range(nw):
                s += F[og + (nw + r) * nb + p] * F[wv2 + p] * F[sc + p]
            F[I[I_FW1] + r] = s / alpha
    else:
        for r in range(m):
            F[wv + nw + r] = 0.0
        expmv(F, og, nb, F[mb + I[I_ONG]], tau, wv, wv2, I[I_FW1], I[I_FW2])
        for r in range(m):
            F[I[I_FW1] + r] = F[wv2 + nw + r] / alpha
    w1 = I[I_FW1]
    for r in range(m):
        if comp:
            acc(F, I[I_FCMP], n + r, F[z0 + n + r], F[w1 + r], out + n + r)
        else:
            F[out + n + r] = F[z0 + n + r] + F[w1 + r]


@njit(cache=True)
def advance(F, I, mi, tau, x, z):
    """``F[z:z+n]`` = state ``tau`` into mode ``mi`` from ``F[x:]`` (``y0`` holds
    ``[x, 1]``), as a compensated increment (decaying rows: the value itself)."""
    n, n1, cm = I[I_N], I[I_N1], I[I_FCMP]
    s0, s1 = I[I_FS0], I[I_FS1]
    mb = I[I_FMF] + mi * I[I_LF]
    y0 = I[I_FY0]
    if stiff_eigen(F, I, mi, tau):
        # closed form: increments, and the value itself for a row that decays (as the
        # Pade fallback's increment form does)
        eig_apply(F, I, mi, y0, tau, s1, True)
        for i in range(n):
            keep = abs(F[y0 + i] + F[s1 + i]) >= 0.5 * abs(F[y0 + i])
            F[s0 + i] = 1.0 if keep else 0.0
            if not keep:
                F[s1 + i] += F[y0 + i]
    else:
        expmv_mixed(F, mb + I[I_OM], n1, F[mb + I[I_ONM]], tau, y0, s1, I[I_FW1], I[I_FW2],
                    s0)
    for i in range(n):
        if F[s0 + i] != 0.0:
            acc(F, cm, i, F[x + i], F[s1 + i], z + i)
        else:
            F[z + i] = F[s1 + i]
            F[cm + i] = 0.0


@njit(cache=True, inline="always")
def advance_poly(F, I, K, tau, x, z):
    """As :func:`advance`, from the Taylor vectors of the crossing's sub-step (it
    starts at the interval start): ``z = x + sum_{k>=1} F[pv + k n1:] tau^k``."""
    n, n1, cm, pv = I[I_N], I[I_N1], I[I_FCMP], I[I_FPV]
    for i in range(n):
        s = 0.0
        for k in range(K + 2, 0, -1):
            s = (s + F[pv + k * n1 + i]) * tau
        acc(F, cm, i, F[x + i], s, z + i)


@njit(cache=True, inline="always")
def step_cached(F, I, crow, x):
    """``F[x:x+n]`` after the cached interval ``crow`` (``y0`` holds ``[x, 1]``): slow rows
    as compensated increments. The energies are not advanced here: the interval's start
    products are added to the slot's sums (``CAE``), and :func:`flush_energies` applies
    the slot's energy rows to them whenever the energies are read.
    """
    n, m, n1 = I[I_N], I[I_M], I[I_N1]
    y0, cm = I[I_FY0], I[I_FCMP]
    a = crow + I[I_CPH]
    fl = a + n1 * n1
    for i in range(n):
        s = 0.0
        for k in range(n1):
            s += F[a + i * n1 + k] * F[y0 + k]
        if F[fl + i] != 0.0:
            acc(F, cm, i, F[x + i], s, x + i)
        else:
            F[x + i] = s
            F[cm + i] = 0.0
    if m == 0:
        return
    e = crow + I[I_CAE]
    p = 0
    for i in range(n1):
        yi = F[y0 + i]
        for j in range(i, n1):
            F[e + p] += yi * F[y0 + j]      # the product p = (i, j) of vech(y y^T)
            p += 1
    if F[e + p - 1] >= FLUSH_EVERY:          # keep the plain sums short (rounding ~ k eps)
        flush_energy_slot(F, I, crow, x)


@njit(cache=True)
def flush_energy_slot(F, I, crow, x):
    """``E += (energy rows of expm(G h)) @ (the slot's sum of start products)`` into
    ``F[x+n:]`` (compensated), and clear the sum."""
    n, m, nw = I[I_N], I[I_M], I[I_NW]
    a = crow + I[I_CAE]
    if F[a + nw - 1] == 0.0:
        return
    w1, cm = I[I_FW1], I[I_FCMP]
    for r in range(m):
        F[w1 + r] = 0.0
    e = crow + I[I_CPE]
    for p in range(nw):
        wp = F[a + p]
        F[a + p] = 0.0
        for r in range(m):
            F[w1 + r] += F[e + r] * wp
        e += m
    for r in range(m):
        acc(F, cm, n + r, F[x + n + r], F[w1 + r], x + n + r)


@njit(cache=True)
def flush_energies(F, I, x):
    """Bring the energies ``F[x+n:]`` up to date with every cache slot's pending sums."""
    if I[I_M] == 0:
        return
    S, nw = I[I_S], I[I_NW]
    for mi in range(I[I_NMODES]):
        ci = I[I_ICI] + mi * I[I_LCI]
        for s in range(I[ci]):
            crow = I[I_FCF] + (mi * S + s) * I[I_LC]
            if F[crow + I[I_CAE] + nw - 1] != 0.0:
                flush_energy_slot(F, I, crow, x)


@njit(cache=True, inline="always")
def noise(F, I, mi, x):
    """State noise at ``F[x:]``, reached in mode ``mi`` (-1: none): round-off near 0
    relative to the running max ``|x_i|`` (updated), plus the motion within the
    time resolution, ``dt |dx_i/dt|`` (a located crossing's residual)."""
    n, n1 = I[I_N], I[I_N1]
    xs, sg = I[I_FXS], I[I_FSG]
    relx, dt = F[F_RELX], F[F_DT]
    ma = I[I_FMF] + mi * I[I_LF] + I[I_OM]
    for i in range(n):
        v = abs(F[x + i])
        if v > F[xs + i]:
            F[xs + i] = v
        r = 0.0
        if mi >= 0:
            r = F[ma + i * n1 + n]
            for k in range(n):
                r += F[ma + i * n1 + k] * F[x + k]
        F[sg + i] = relx * F[xs + i] + dt * abs(r)


@njit(cache=True)
def state_at(F, I, mi, z0, tau, out):
    """``F[out:]`` = exact ``[x, E]`` at ``tau`` into mode ``mi`` from ``F[z0:]`` (dense
    output)."""
    n, n1 = I[I_N], I[I_N1]
    mb = I[I_FMF] + mi * I[I_LF]
    y0, s1 = I[I_FY0], I[I_FS1]
    copyv(F, z0, y0, n)
    F[y0 + n] = 1.0
    if stiff_eigen(F, I, mi, tau):
        eig_apply(F, I, mi, y0, tau, s1, False)
    else:
        expmv(F, mb + I[I_OM], n1, F[mb + I[I_ONM]], tau, y0, s1, I[I_FS2], I[I_FS3])
    copyv(F, s1, out, n)
    if I[I_M] > 0:
        energy(F, I, mi, z0, tau, out, False)
