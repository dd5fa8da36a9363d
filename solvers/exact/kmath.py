"""Allocation-free vector kernels on matrices stored inside one flat array (numba).

All operands live in the float array ``F`` of :mod:`solvers.exact.layout`
and are addressed by offsets (matrices row-major), so these leaves never
create array views: numba then needs no reference counting inside the loop.

``expmv`` computes ``exp(t A) v`` by a truncated Taylor series with
scaling (``s`` steps of 1-norm <= 2; terms until the remainder bound
``|tA/s|^(k+1)/(k+1)! < 2^-53`` or two consecutive terms are negligible in
every component),
in the spirit of Al-Mohy & Higham (2011); beyond a norm of ``EXPMV_FALLBACK`` it switches
to the Pade exponential (``expm2_inc_nb``, increment form).

Examples
--------
>>> import numpy as np
>>> from solvers.exact.kmath import expmv
>>> F = np.zeros(16)
>>> F[0:4] = [0.0, -1.0, 1.0, 0.0]        # 2x2 rotation generator at offset 0
>>> F[4:6] = [1.0, 0.0]                   # v at offset 4
>>> expmv(F, 0, 2, 1.0, np.pi, 4, 6, 8, 10)
>>> np.round(F[6:8], 12).tolist() == [-1.0, 0.0]    # out at offset 6
True
"""
from __future__ import annotations

import math

import numpy as np
from numba import carray, njit, types
from numba.extending import intrinsic

from .._linalg import expm2_inc_nb

from .codes import EXPMV_FALLBACK  # noqa: F401  (beyond: Pade; Taylor steps add rounding)
TAYLOR_TOL = 1.1e-16
THETA_STEP = 2.0
_INV = tuple(1.0 / k if k else 0.0 for k in range(64))   # 1/k without divisions


@njit(cache=True, inline="always")
def mv(F, a, d, x, y):
    """``F[y:y+d] = A @ F[x:x+d]`` with ``A`` (d x d) at ``F[a:]``."""
    for i in range(d):
        s = 0.0
        base = a + i * d
        for k in range(d):
            s += F[base + k] * F[x + k]
        F[y + i] = s


@njit(cache=True, inline="always")
def mvinc(F, a, d, x, y):
    """``F[y:y+d] = f * x + S @ x`` (``x = F[x:]``): a propagator in increment form,
    ``S`` (d x d) at ``F[a:]`` followed by the row flags ``f`` (0 or 1)."""
    fl = a + d * d
    for i in range(d):
        s = 0.0
        base = a + i * d
        for k in range(d):
            s += F[base + k] * F[x + k]
        if F[fl + i] != 0.0:
            s += F[x + i]
        F[y + i] = s


@njit(cache=True, inline="always")
def rdot(F, r, y, d):
    """``F[r:r+d] @ F[y:y+d]``."""
    s = 0.0
    for k in range(d):
        s += F[r + k] * F[y + k]
    return s


@njit(cache=True, inline="always")
def copyv(F, src, dst, d):
    """``F[dst:dst+d] = F[src:src+d]``."""
    for i in range(d):
        F[dst + i] = F[src + i]


@njit(cache=True)
def _expmv_pade(F, a, d, t, v, out):
    """Large-norm fallback of ``expmv``: Pade exponential (allocates), applied in
    increment form (slow rows add an accurate increment to ``v``)."""
    M = np.empty((d, d))
    for i in range(d):
        for k in range(d):
            M[i, k] = F[a + i * d + k]
    S, f, _, _ = expm2_inc_nb(M, t, 0)
    for i in range(d):
        s = 0.0
        for k in range(d):
            s += S[i, k] * F[v + k]
        F[out + i] = s + f[i] * F[v + i]


@njit(cache=True, inline="always")
def taylor_degree(an):
    """Terms of a Taylor step of 1-norm ``an`` for an a-priori remainder below TAYLOR_TOL."""
    kmax = 0
    c = 1.0
    while c * an * _INV[kmax + 1] >= TAYLOR_TOL and kmax < 60:
        kmax += 1
        c *= an * _INV[kmax]
    return kmax


@njit(cache=True)
def _expmv_taylor(F, a, d, an_total, t, v, out, w1, w2, increment):
    """Taylor part of ``expmv`` (a call-free leaf).

    ``s`` steps of 1-norm <= ``THETA_STEP``; each sums terms until the
    a-priori remainder bound is below ``TAYLOR_TOL`` or two consecutive terms
    are below ``TAYLOR_TOL`` times the sum, component by component (early
    termination). A normwise test (against ``|out|_inf``) truncated the small
    components of badly scaled states (a coil flux of 3e-3 beside a charge of
    200): energy integrals came out 1e-10 off.

    With ``increment``, ``F[out:]`` receives ``exp(t A) v - v``, summed on its own (no
    rounding against ``|v|``; the termination test is then against the increment).
    """
    for i in range(d):
        F[out + i] = 0.0 if increment else F[v + i]
    s = int(math.ceil(an_total / THETA_STEP))
    h = t / s
    an = an_total / s
    kmax = taylor_degree(an)
    for _ in range(s):
        for i in range(d):
            F[w1 + i] = F[out + i] + (F[v + i] if increment else 0.0)
        small = 0
        for k in range(1, kmax + 1):
            f = h * _INV[k]
            for i in range(d):
                acc = 0.0
                base = a + i * d
                for q in range(d):
                    acc += F[base + q] * F[w1 + q]
                F[w2 + i] = f * acc
            done = True
            for i in range(d):
                u = F[w2 + i]
                F[w1 + i] = u
                F[out + i] += u
                done = done and abs(u) <= TAYLOR_TOL * abs(F[out + i])
            if done:
                small += 1
                if small == 2:
                    break
            else:
                small = 0


@njit(cache=True, inline="always")
def expmv(F, a, d, nrm, t, v, out, w1, w2):
    """``F[out:out+d] = exp(t A) F[v:v+d]``, ``A`` at ``F[a:]`` with ``nrm = ||A||_1``.

    ``out``, ``w1``, ``w2`` are distinct scratch offsets (``out != v``).
    """
    x = nrm * abs(t)
    if x == 0.0:
        for i in range(d):
            F[out + i] = F[v + i]
    elif x > EXPMV_FALLBACK:
        _expmv_pade(F, a, d, t, v, out)
    else:
        _expmv_taylor(F, a, d, x, t, v, out, w1, w2, False)


@njit(cache=True)
def expmv_mixed(F, a, d, nrm, t, v, out, w1, w2, fl):
    """``exp(t A) v`` in increment form: ``F[out + i]`` is the increment to ``v_i``
    where ``F[fl + i] == 1``, the value itself where 0 (a strongly decaying row of
    the Pade fallback, see :func:`solvers._linalg.expm2_inc_nb`). Lets the caller
    add increments to a state with compensated sums."""
    x = nrm * abs(t)
    if x > EXPMV_FALLBACK:
        M = np.empty((d, d))
        for i in range(d):
            for k in range(d):
                M[i, k] = F[a + i * d + k]
        S, f, _, _ = expm2_inc_nb(M, t, 0)
        for i in range(d):
            s = 0.0
            for k in range(d):
                s += S[i, k] * F[v + k]
            F[out + i] = s
            F[fl + i] = f[i]
        return
    for i in range(d):
        F[fl + i] = 1.0
    if x == 0.0:
        for i in range(d):
            F[out + i] = 0.0
    else:
        _expmv_taylor(F, a, d, x, t, v, out, w1, w2, True)


@njit(cache=True)
def expmv_int(F, a, ld, d, nrm, t, v, out, w1, w2, w3):
    """``F[out:out+d] = int_0^t exp(s A) v ds`` by Taylor series (a call-free leaf).

    ``A`` (d x d) is a block of a row-major matrix with leading dimension ``ld``
    at ``F[a:]`` (the products' generator ``K`` inside ``G``), ``nrm = ||A||_1``,
    ``nrm t <= EXPMV_FALLBACK``. Steps as :func:`_expmv_taylor`; each adds the
    terms ``u_k t_s / (k+1)`` of the integral of the exponential's terms ``u_k``,
    so the integrand rows of ``G`` never enter the series (fewer flops, and
    their norm does not set the step count). ``w3`` carries ``exp(s A) v``.
    """
    for i in range(d):
        F[out + i] = 0.0
        F[w3 + i] = F[v + i]
    x = nrm * abs(t)
    s = max(int(math.ceil(x / THETA_STEP)), 1)
    h = t / s
    an = x / s
    kmax = taylor_degree(an)
    for _ in range(s):
        for i in range(d):
            F[w1 + i] = F[w3 + i]
            F[out + i] += h * F[w3 + i]
        small = 0
        for k in range(1, kmax + 1):
            f = h * _INV[k]
            g = h * _INV[k + 1]
            for i in range(d):
                acc = 0.0
                base = a + i * ld
                for q in range(d):
                    acc += F[base + q] * F[w1 + q]
                F[w2 + i] = f * acc
            done = True
            for i in range(d):
                u = F[w2 + i]
                F[w1 + i] = u
                F[w3 + i] += u
                F[out + i] += g * u
                done = done and abs(u) <= TAYLOR_TOL * abs(F[w3 + i])
            if done:
                small += 1
                if small == 2:
                    break
            else:
                small = 0


@intrinsic
def _voidptr(typingctx, addr):
    """``void *`` from an integer address."""
    def codegen(context, builder, sig, args):
        return builder.inttoptr(args[0], context.get_value_type(types.voidptr))
    return types.voidptr(addr), codegen


@intrinsic
def _data_ptr(typingctx, arr):
    """``CPointer`` to the first element of an array (no owner, no index fix-up)."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, sig, args):
        return context.make_array(sig.args[0])(context, builder, args[0]).data
    return types.CPointer(arr.dtype)(arr), codegen


@njit(cache=True, inline="always")
def raw(a):
    """Raw pointer to the data of the C-contiguous array ``a``, indexed like ``a``.

    Indexing a pointer is a plain load/store: no reference counting (as with
    :func:`unmanaged`) and no wraparound of negative indices, which numba adds
    to every array access with a signed index (4 instructions per load, most of
    the hot loop's integer work). The kernel's offsets are never negative.
    Slicing and ``shape`` are not available; the caller keeps ``a`` alive.
    """
    return _data_ptr(a)


@njit(cache=True, inline="always")
def unmanaged(a):
    """View of the C-contiguous 1-D array ``a`` without a reference-counted owner.

    numba increments and decrements (atomically) the owner's count of every
    array each time it is bound inside compiled code, inlined calls included:
    with the tiny per-interval work that was 40% of the hot loop. A view
    whose owner is NULL makes those no-ops. The caller must keep ``a`` alive
    and unmoved while the view is used (the kernel's arguments are, for the
    duration of one ``run`` call).
    """
    return carray(_voidptr(a.ctypes.data), a.shape[0], a.dtype)


@njit(cache=True, inline="always")
def unmanaged2(a):
    """2-D (C-contiguous) version of :func:`unmanaged`."""
    return carray(_voidptr(a.ctypes.data), (a.shape[0], a.shape[1]), a.dtype)


@njit(cache=True, inline="always")
def newton_or_bisect(tau, f, fp, lo, hi, noise, tol_t):
    """One safeguarded Newton/bisection step on a bracket with ``f(lo) <= 0 < f(hi)``.

    Returns ``(next tau, lo, hi, done)``.
    """
    if f > 0.0:
        hi = tau
    else:
        lo = tau
    if abs(f) <= noise or hi - lo <= tol_t:
        return tau, lo, hi, True
    tn = tau - f / fp if fp != 0.0 else 0.5 * (lo + hi)
    if lo <= tn <= hi:
        if abs(tn - tau) <= 0.25 * tol_t:
            return tau, lo, hi, True         # Newton step below the time resolution
        if tn == lo or tn == hi:
            tn = 0.5 * (lo + hi)
    else:
        tn = 0.5 * (lo + hi)                 # Newton left the bracket: bisect
    return tn, lo, hi, False
