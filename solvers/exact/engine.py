"""Exact piecewise-affine engine: Python side.

Owns the packed arrays the compiled kernel (:mod:`solvers.exact.kernel`) reads
(layout in :mod:`solvers.exact.layout`) and answers its requests: derive a
mode, resolve a reset map, grow a buffer. Everything else (stepping,
crossings, mode selection, bookkeeping) runs compiled.
"""
from __future__ import annotations

import functools

import numpy as np

from . import codes as K          # return codes: numba-free
from . import layout as LY
from .._affine_forms import augment, quadratic_generator
from .aot import kernel_run            # compiled run (AOT module, or numba's JIT)
from .._common import (EngineOutput, ModeCache, NotAffineError, SampleBudgetError, switches_state,
                       switches_text)
from ..selection import REL_GUARD_TOL, REL_STATE_TOL, time_resolution
from ..statistics import (balance_scales, generator, lift, monomial_scales, monomials, track_rows)

__all__ = ["run_exact"]

EVENTS_PER_CALL = 100_000   # with progress: events per kernel call (~20-50 ms)
NSUB_MIN = 4           # sub-steps per interval scanned for guard crossings
_EIG_COND = 1e6        # largest condition of a lifted eigenbasis the closed-form path uses


def _grow(a, size, axis=0):
    """Copy of ``a`` with axis ``axis`` grown to ``size``."""
    shape = list(a.shape)
    shape[axis] = size
    out = np.zeros(shape, dtype=a.dtype)
    out[tuple(slice(0, k) for k in a.shape)] = a
    return out


def _triangular(M):
    """True when a permutation makes ``M`` triangular (no two states feed each other, even
    through others): its eigenvalues are then its diagonal, exactly."""
    P = M != 0.0
    np.fill_diagonal(P, False)
    left = np.ones(M.shape[0], dtype=bool)
    while left.any():
        free = left & ~(P[:, left].any(axis=1))     # rows fed only by removed states
        if not free.any():
            return False
        left &= ~free
    return True


def _integrand_scale(G, nw):
    """Power of two ``alpha`` with ``alpha * ||H||_1 <= ||K||_1`` for ``G = [[K, 0], [H, 0]]``
    (1 if ``H`` is already the smaller)."""
    nk = np.abs(G[:nw, :nw]).sum(axis=0).max() if nw else 0.0
    nh = np.abs(G[nw:, :nw]).sum(axis=0).max() if G.shape[0] > nw else 0.0
    if nh <= nk or nk == 0.0:
        return 1.0
    return float(2.0 ** np.floor(np.log2(nk / nh)))


@functools.lru_cache(maxsize=None)
def _quadratic_part(n1):
    """Mask of the products ``y_i y_j`` with ``i, j < n`` in ``vech(y y^T)``."""
    return np.array([j < n1 - 1 for i in range(n1) for j in range(i, n1)])


def _is_quadratic(R, n1):
    return np.any(R[:, _quadratic_part(n1)] != 0.0, axis=1)


def _affine_rows(R, n1):
    """Rows over ``vech(y y^T)`` without products of states, as rows over ``y``."""
    cols = [k for k, (i, j) in enumerate((i, j) for i in range(n1) for j in range(i, n1))
            if j == n1 - 1]
    return np.ascontiguousarray(R[:, cols]).reshape(R.shape[0], n1)


def _ordered(tracked, n1):
    """The tracked rows of :func:`~solvers.statistics.track_rows`, affine ones first (the
    kernel's order), with the signals' row indices renumbered to match."""
    R, which, scale, offset = tracked
    quad = _is_quadratic(R, n1)
    order = np.concatenate([np.flatnonzero(~quad), np.flatnonzero(quad)]).astype(np.int64)
    if order.size == 0:                      # every signal constant in this mode
        return R, which, scale, offset
    new = np.empty_like(order)
    new[order] = np.arange(order.size)
    which = np.where(which >= 0, new[np.maximum(which, 0)], -1)
    return R[order], which, scale, offset


class _Tables:
    """Packed ``F``/``I`` arrays; re-laid (every table copied) on growth.

    ``nw4``: degree-4 products integrated per mode (0: none); ``kt``: tracked signals
    (0: no window statistics).
    """

    def __init__(self, n, m, gmax=2, nw4=0, kt=0):
        self.max_stretch = np.inf        # the longest stretch of the run (run_exact sets it)
        self.n, self.m, self.N = n, m, n + m
        self.nw4, self.kt = nw4, kt
        self.rows, self.masks, self.resets, self.tracked = [], [], [], []
        self.lay = LY.Layout(n, m, gmax=max(gmax, 1), cap=8, rcap=8, nw4=nw4, kt=kt)
        self.F, self.I = self.lay.allocate()

    @property
    def n_modes(self):
        return len(self.masks)

    def _relayout(self, gmax, cap, rcap):
        old, F0, I0 = self.lay, self.F, self.I
        self.lay = LY.Layout(self.n, self.m, gmax, cap, rcap, self.nw4, self.kt)
        self.F, self.I = self.lay.allocate()
        # kernel state and parameters, then the state vectors
        self.F[:LY.N_FHEAD] = F0[:LY.N_FHEAD]
        self.I[:LY.I_N] = I0[:LY.I_N]
        for which in ("cur", "pend", "snap0", "snap1"):
            self.lay.x(self.F, which)[:] = old.x(F0, which)
        self.lay.xscale(self.F)[:] = old.xscale(F0)
        self.lay.xnoise(self.F)[:] = old.xnoise(F0)
        self.lay.xcomp(self.F)[:] = old.xcomp(F0)
        for i, r in enumerate(self.rows):
            self._write(i, *r)
        k = self.n_modes       # propagator caches and window statistics carry over
        self.lay.CF(self.F)[:k] = old.CF(F0)[:k]
        self.lay.CI(self.I)[:k] = old.CI(I0)[:k]
        self.lay.ST(self.F)[:k] = old.ST(F0)[:k]
        for i, r in enumerate(self.resets):
            self._write_reset(i, *r)

    def _write(self, i, mask, M, G, om, lam, guards, K4=None, R=None):
        L = self.lay
        n, n1, nb, nw = self.n, L.n1, L.nb, L.nw
        row = L.MF(self.F)[i]
        row[:] = 0.0
        row[L.om:L.om + n1 * n1] = M.ravel()
        # integrand rows scaled by a power of two to the norm of the products'
        # generator: they would otherwise set the Taylor/Pade scaling alone
        alpha = _integrand_scale(G, nw)
        Gs = G.copy()
        Gs[nw:] *= alpha
        row[L.og:L.og + nb * nb] = Gs.ravel()
        row[L.oom] = om
        row[L.onm] = np.abs(M).sum(axis=0).max()
        row[L.ong] = np.abs(Gs).sum(axis=0).max()
        row[L.oal] = alpha
        row[L.onk] = np.abs(G[:nw, :nw]).sum(axis=0).max() if nw else 0.0
        row[L.ork] = float(np.count_nonzero(np.any(M != 0.0, axis=1)))   # >= rank(M)
        row[L.olam] = lam
        # the products' generators, balanced (an exact power-of-two scaling of the state)
        d = balance_scales(M)
        Mb = M * d[None, :] / d[:, None]
        row[L.omb:L.omb + n1 * n1] = Mb.ravel()
        row[L.onmb] = np.abs(Mb).sum(axis=0).max()
        row[L.odb:L.odb + n1] = d
        d2 = monomial_scales(d, 2)
        K2 = G[:nw, :nw] * d2[None, :] / d2[:, None]
        row[L.ok2:L.ok2 + nw * nw] = K2.ravel()
        row[L.onk2] = np.abs(K2).sum(axis=0).max()
        row[L.od2:L.od2 + nw] = d2
        d4 = None
        if K4 is not None:
            d4 = monomial_scales(d, 4)
            K4b = K4 * d4[None, :] / d4[:, None]
            row[L.ok4:L.ok4 + K4.size] = K4b.ravel()
            row[L.onk4] = np.abs(K4b).sum(axis=0).max()
            row[L.od4:L.od4 + d4.size] = d4
        self._write_eigen(row, M, d, K4 is not None)
        ka = kq = 0
        if R is not None and R.shape[0]:
            # affine rows (no product of two states) are evaluated over y, the rest over w
            quad = _is_quadratic(R, n1)
            Ra, Rq = _affine_rows(R[~quad], n1), R[quad]
            ka, kq = Ra.shape[0], Rq.shape[0]
            row[L.ota:L.ota + ka * n1] = Ra.ravel()
            row[L.otad:L.otad + ka * n1] = (Ra @ M).ravel()
            row[L.otr:L.otr + kq * nw] = Rq.ravel()
            row[L.otd:L.otd + kq * nw] = (Rq @ G[:nw, :nw]).ravel()
        mi = L.MI(self.I)[i]
        mi[:] = 0
        mi[0], mi[1] = mask, len(guards)
        mi[2 + 2 * L.gmax], mi[3 + 2 * L.gmax] = ka, kq
        ng = len(guards)
        if ng:
            G0 = np.empty((ng, n1))
            for j, g in enumerate(guards):
                G0[j, :n] = np.asarray(g.c, dtype=float).reshape(n)
                G0[j, n] = float(g.d)
            blk = np.empty((ng, L.gs))
            blk[:, :n1] = G0
            blk[:, n1:2 * n1] = G1 = G0 @ M
            blk[:, 2 * n1:3 * n1] = G1 @ M
            blk[:, 3 * n1:4 * n1] = np.abs(G0)
            blk[:, 4 * n1:5 * n1] = np.abs(G0) @ np.abs(M)
            blk[:, 5 * n1] = np.any(G1 != 0.0, axis=1)         # moves in this mode
            blk[:, 5 * n1 + 1] = np.abs(G0[:, :n]).sum(axis=1)
            row[L.ogd:L.ogd + ng * L.gs] = blk.ravel()
            mi[2:2 + 2 * ng:2] = [g.direction for g in guards]
            mi[3:3 + 2 * ng:2] = [g.switch for g in guards]
        L.CI(self.I)[i] = 0

    def _write_eigen(self, row, M, d, degree4):
        """The eigen-decomposition of the balanced ``M`` when a permutation makes it
        triangular (eigenvalues exact: its diagonal), for a run whose stretches can leave the
        Taylor range, with well-conditioned bases: a stiff stretch is then in closed form,
        ``exp(M tau) = D V exp(lam tau) V^-1 D^-1``, and so are the integrals of its products
        (``lift``) and so of its energies, in O(n^2) instead of a Pade exponential."""
        L = self.lay
        n1, nw = L.n1, L.nw
        row[L.oeig] = 0.0
        norm = max(row[L.onm], row[L.onk], row[L.onk2], row[L.onk4] if degree4 else 0.0)
        if norm * self.max_stretch <= K.EXPMV_FALLBACK:
            return            # no stretch of this run leaves the Taylor range
        Mb = M * d[None, :] / d[:, None]
        if not _triangular(Mb):
            return            # coupled states: their slow eigenvalues only to eps ||M||
        lam, V = np.linalg.eig(Mb)
        if np.any(lam.imag != 0.0) or \
                not np.array_equal(np.sort(lam.real), np.sort(np.diag(Mb))):
            return
        lam, V = lam.real, np.real(V)
        if not np.all(np.isfinite(V)) or np.linalg.cond(V) > 1e8:
            return                              # defective or nearly: the Pade path
        W = np.linalg.inv(V)
        # the lifted bases carry cond(V)^degree: keep their rounding below ~1e-10 relative
        lifts = [(2, lift(V, 2), lift(W, 2))] + ([(4, lift(V, 4), lift(W, 4))] if degree4 else [])
        # (||T||_1 ||T^-1||_1: the 1-norm condition number, without an SVD)
        if any(np.abs(T).sum(axis=0).max() * np.abs(Ti).sum(axis=0).max() > _EIG_COND
               for _, T, Ti in lifts):
            return
        row[L.olv:L.olv + n1] = lam
        row[L.oev:L.oev + n1 * n1] = (d[:, None] * V).ravel()
        row[L.oew:L.oew + n1 * n1] = (W / d[None, :]).ravel()
        for degree, T, Ti in lifts:
            o, oi, om, k = ((L.oe2, L.oe2i, L.omu2, nw) if degree == 2 else
                            (L.oe4, L.oe4i, L.omu4, L.nw4))
            row[o:o + k * k] = T.ravel()
            row[oi:oi + k * k] = Ti.ravel()
            row[om:om + k] = [sum(lam[list(q)]) for q in monomials(n1, degree)]
        row[L.oeig] = 1.0

    def _write_reset(self, i, old, new, res):
        N = self.N
        ri = self.lay.RI(self.I)[i]
        ri[:] = 0
        ri[:3] = (old, new, 1 if res is None else 0)
        if res is not None:
            rf = self.lay.RF(self.F)[i]
            rf[:N * N] = res[0].ravel()
            rf[N * N:] = res[1]
            # the kernel computes only the rows that are not x_i -> x_i
            rows = np.flatnonzero(np.any(res[0] != np.eye(N), axis=1) | (res[1] != 0.0))
            ri[3] = rows.size
            ri[4:4 + rows.size] = rows
        self.I[LY.I_NRES] = i + 1

    def add_mode(self, mask, mode):
        A, b = (np.asarray(v, dtype=float) for v in mode.affine)
        M = augment(A, b)
        G = quadratic_generator(A, b, mode.quadratic)
        ev = np.linalg.eigvals(A) if self.n else np.zeros(0)
        om = float(np.max(np.abs(ev.imag))) if ev.size else 0.0
        lam = float(np.max(np.abs(ev))) if ev.size else 0.0
        guards = tuple(mode.guards)
        K4 = generator(M, 4) if self.nw4 else None
        tracked = _ordered(track_rows(mode.forms), self.n + 1) if self.kt else None
        L = self.lay
        if len(guards) > L.gmax or self.n_modes == L.cap:
            self._relayout(max(L.gmax, len(guards)), 2 * L.cap if self.n_modes == L.cap
                           else L.cap, L.rcap)
        self.rows.append((mask, M, G, om, lam, guards, K4,
                          None if tracked is None else tracked[0]))
        self.masks.append(mask)
        self.tracked.append(tracked)
        i = self.n_modes - 1
        self._write(i, *self.rows[-1])
        st = self.lay.ST(self.F)[i]
        st[:] = 0.0
        L = self.lay
        st[L.smin:L.smin + L.kt] = np.inf
        st[L.smax:L.smax + L.kt] = -np.inf
        st[L.stmin:L.stmin + 2 * L.kt] = np.nan
        st[L.stf] = np.nan
        self.I[LY.I_NMODES] = self.n_modes

    def window_parts(self, forms):
        """Per-mode accumulators of the window, for :func:`solvers.statistics.window_statistics`."""
        L = self.lay
        nw, nw4 = L.nw, L.nw4
        out = []
        for i in range(self.n_modes):
            st = L.ST(self.F)[i]
            S1 = st[L.sm1:L.sm1 + nw] - st[L.sm1 + nw:L.sm1 + 2 * nw]
            if S1[-1] <= 0.0 and not np.isfinite(st[L.stf]):
                continue                                 # not in the window
            R, which, scale, offset = self.tracked[i]
            kt = R.shape[0]
            out.append(dict(
                forms=forms[i], S1=S1, n1=L.n1, duration=S1[-1], t_first=st[L.stf],
                S4=(st[L.sm4:L.sm4 + nw4] - st[L.sm4 + nw4:L.sm4 + 2 * nw4]) if nw4 else None,
                which=which, scale=scale, offset=offset,
                rmin=st[L.smin:L.smin + kt], rmax=st[L.smax:L.smax + kt],
                tmin=st[L.stmin:L.stmin + kt], tmax=st[L.stmax:L.stmax + kt]))
        return out

    def add_reset(self, old, new, res):
        if len(self.resets) == self.lay.rcap:
            self._relayout(self.lay.gmax, self.lay.cap, 2 * self.lay.rcap)
        self.resets.append((old, new, res))
        self._write_reset(len(self.resets) - 1, old, new, res)


def _outputs(N, cs, ce, cr, zeno_events):
    """Output tables (the kernel writes every entry it reports: no zeroing)."""
    e, z = np.empty, np.zeros
    return [e((1 + N, cs)), e(cs, np.int64), e(ce), e((4, ce), np.int64),
            z((cr, 1 + 2 * N)), z((cr, 2), np.int64),
            z(zeno_events + 1), z(zeno_events + 1, np.int64)]


def _sample_pending(tabs, OT, use_t_eval):
    """Record the state at a failed event (pre-event, old mode) as the last sample."""
    I, F = tabs.I, tabs.F
    if use_t_eval or I[LY.I_PEND_OLD] < 0:
        return
    k = int(I[LY.I_NS])
    if k == OT[1].shape[0]:
        OT[0], OT[1] = _grow(OT[0], k + 1, axis=1), _grow(OT[1], k + 1)
    OT[0][0, k] = F[LY.F_TPEND]
    OT[0][1:, k] = tabs.lay.x(F, "pend")
    OT[1][k] = I[LY.I_PEND_OLD]
    I[LY.I_NS] = k + 1


def _longest_gap(t0, t1, sorted_times, extra):
    """Longest gap between consecutive cuts: ``t0``, ``t1``, the sorted times inside
    ``(t0, t1)`` and the few ``extra`` ones (O(K), no sort of the K times)."""
    inner = sorted_times[(sorted_times > t0) & (sorted_times < t1)]
    extra = np.sort([t0, t1] + [w for w in extra if t0 < w < t1])
    cuts = np.insert(inner, np.searchsorted(inner, extra), extra)
    return float(np.max(np.diff(cuts)))


def run_exact(system, cache: ModeCache, resets, t0, t1, x0, key0, sched_t, sched_b,
              t_eval, *, atol, max_step, max_events, zeno_events, zeno_window, window=None,
              n_signals=0, max_samples=None, progress=None):
    """Run the compiled exact engine; raises NotAffineError if a reached mode
    or reset is not affine (the caller may fall back to the stiff engine).

    With ``window`` and ``n_signals > 0``, every mode must give ``forms``, and the
    output's ``extra["window"]`` holds the per-mode accumulators of the window
    statistics and ``extra["snapshots"]`` the states (and mode indices) at its ends.
    """
    n, N = cache.n, cache.N
    m = N - n
    stats = window is not None
    n1 = n + 1
    nw4 = 0
    if stats and n_signals:
        from ..statistics import MAX_NW4, monomials
        nw4 = len(monomials(n1, 4))
        nw4 = nw4 if nw4 <= MAX_NW4 else 0
    tabs = _Tables(n, m, gmax=bin(cache.auto_mask).count("1"),   # a guard per diode, usually
                   nw4=nw4, kt=n_signals if stats else 0)
    # every stretch ends at a schedule edge, a window edge or max_step at the latest
    tabs.max_stretch = min(_longest_gap(t0, t1, sched_t, window or ()), float(max_step))
    use_t_eval = t_eval is not None
    te = np.ascontiguousarray(t_eval if use_t_eval else np.zeros(0), dtype=float)
    # events: the edges plus some located crossings (more: the buffers grow). Sized
    # close to the need: a sample record is a column of SF, so unused room in every
    # row would be touched (huge pages, zeroed by the OS) between the used parts
    n_guess = sched_t.size + sched_t.size // 16 + 16
    OT = _outputs(N, (te.size + 8) if use_t_eval else 2 * n_guess + 8, n_guess, 16, zeno_events)
    F, I = tabs.F, tabs.I
    F[LY.F_T] = F[LY.F_TPEND] = t0
    F[LY.F_TEND], F[LY.F_MAXSTEP], F[LY.F_REL], F[LY.F_ATOL], F[LY.F_ZWIN] = (
        t1, max_step, REL_GUARD_TOL, atol, zeno_window)
    F[LY.F_RELX], F[LY.F_DT] = REL_STATE_TOL, time_resolution(t0, t1)
    tabs.lay.x(F, "cur")[:] = x0
    tabs.lay.x(F, "pend")[:] = x0
    tabs.lay.xscale(F)[:] = np.abs(x0[:n])
    tabs.lay.xnoise(F)[:] = REL_STATE_TOL * np.abs(x0[:n])
    I[LY.I_PEND], I[LY.I_PEND_OLD], I[LY.I_PEND_FORCED], I[LY.I_FULL] = K.P_INIT, -1, key0, 1
    I[LY.I_CTRL], I[LY.I_AUTO], I[LY.I_NSUBMIN] = cache.ctrl_mask, cache.auto_mask, NSUB_MIN
    # the kernel returns every `chunk` events (MAX_EVENTS below the real limit), so a
    # long run reports progress and a signal handler runs between calls
    chunk = EVENTS_PER_CALL if progress is not None else max_events
    I[LY.I_MAXEV], I[LY.I_USETEV] = min(max_events, chunk), int(use_t_eval)
    I[LY.I_RESETMODE] = int(resets.active)
    I[LY.I_TRK] = -1
    if stats:
        I[LY.I_STATS] = 1
        F[LY.F_WA], F[LY.F_WB] = float(window[0]), float(window[1])
    sched = (np.ascontiguousarray(sched_t, dtype=float),
             np.ascontiguousarray(sched_b, dtype=np.int64), te)
    status, message = 0, "The solver successfully reached the end of the integration interval."
    while True:
        # every array is C-contiguous and alive through the call (the kernel takes
        # owner-less views of them)
        try:
            code = kernel_run()(tabs.F, tabs.I, *sched, *OT)
        except (OverflowError, ZeroDivisionError):   # numba's checked integer powers
            code = K.NONFINITE
            I[LY.I_NEED_A] = I[LY.I_MODE]
        F, I = tabs.F, tabs.I
        if code == K.DONE:
            break
        if code == K.NEED_MODE:
            mask = int(I[LY.I_NEED_A])
            mode = cache.get(mask)
            if not ModeCache.exact_ok(mode, m):
                raise NotAffineError(f"mode {mode.key} has no affine form (or a guard without c)",
                                     t=float(F[LY.F_TPEND]))
            if tabs.kt and mode.forms is None:
                raise NotAffineError(f"mode {mode.key}: a signal is not a quadratic form of "
                                     "the state (no exact window statistics)",
                                     t=float(F[LY.F_TPEND]))
            tabs.add_mode(mask, mode)
        elif code == K.NEED_RESET:
            old, new = int(I[LY.I_NEED_A]), int(I[LY.I_NEED_B])
            tabs.add_reset(old, new, resets.affine(old, new, F[LY.F_TPEND],
                                                   tabs.lay.x(F, "pend").copy()))
        elif code == K.MAX_EVENTS and int(I[LY.I_NE]) < max_events:
            progress(float(F[LY.F_T]))
            I[LY.I_MAXEV] = min(max_events, int(I[LY.I_NE]) + chunk)
        elif code == K.BUF_SAMPLES:
            c = OT[1].shape[0]
            size = max(2 * c, c + int(I[LY.I_NEED_C]) + 8)
            if max_samples is not None and not use_t_eval and \
                    int(I[LY.I_NS]) + int(I[LY.I_NEED_C]) > max_samples:
                raise SampleBudgetError(f"more than {max_samples} samples at the events")
            OT[0], OT[1] = _grow(OT[0], size, axis=1), _grow(OT[1], size)
        elif code == K.BUF_EVENTS:
            size = 2 * OT[2].shape[0]
            OT[2], OT[3] = _grow(OT[2], size), _grow(OT[3], size, axis=1)
        elif code == K.BUF_RESETS:
            OT[4:6] = [_grow(a, 2 * OT[4].shape[0]) for a in OT[4:6]]
        else:
            status = -1
            t = F[LY.F_TPEND]
            if code == K.ZENO:
                mask = int(np.bitwise_or.reduce(OT[7]))
                message = (f"chattering (Zeno) stopped at t={t:.17g}: more than {zeno_events} "
                           f"events within {zeno_window:g} s of simulated time; switches "
                           f"involved: {switches_text(system, mask)}")
            elif code == K.INCONSISTENT:
                _sample_pending(tabs, OT, use_t_eval)
                message = (f"no consistent mode at t={t:.17g}: switches involved "
                           f"{switches_text(system, int(I[LY.I_NEED_A]))}; every combination "
                           "of them violates a guard")
            elif code == K.MAX_EVENTS:
                message = f"max_events={max_events} reached at t={t:.17g}"
            elif code == K.NONFINITE:
                mask = tabs.masks[int(I[LY.I_NEED_A])]
                message = (f"the state became non-finite (NaN or infinite) in the interval "
                           f"from t={t:.17g}, in mode {switches_state(system, mask)}")
            else:
                message = f"exact engine failed with code {code}"
            break
    ns, ne, nr = int(I[LY.I_NS]), int(I[LY.I_NE]), int(I[LY.I_NR])
    SF, SI, EF, EI, RSF, RSI = OT[:6]
    extra = {"cache_hits": int(I[LY.I_HITS]), "t_final": float(F[LY.F_T]),
             "x_final": tabs.lay.x(F, "cur").copy(), "mode_final": int(I[LY.I_MODE])}
    if stats and status == 0:
        forms = [np.asarray(cache.get(mk).forms, float) for mk in tabs.masks] \
            if tabs.kt else None
        extra["window"] = tabs.window_parts(forms) if tabs.kt else []
        extra["snapshots"] = (tabs.lay.x(F, "snap0").copy(), int(I[LY.I_SNAPM0]),
                              tabs.lay.x(F, "snap1").copy(), int(I[LY.I_SNAPM1]))
    return EngineOutput(
        engine="exact", t=SF[0, :ns], x=SF[1:, :ns], mode_index=SI[:ns],
        mode_masks=list(tabs.masks),
        ev_t=EF[:ne], ev_switch=EI[0, :ne], ev_kind=EI[1, :ne],
        ev_old=EI[2, :ne], ev_new=EI[3, :ne],
        rs_t=RSF[:nr, 0].copy(), rs_old=RSI[:nr, 0].copy(), rs_new=RSI[:nr, 1].copy(),
        rs_xb=RSF[:nr, 1:1 + N].copy(), rs_xa=RSF[:nr, 1 + N:].copy(),
        n_mode_switches=int(I[LY.I_NSW]), n_events_located=int(I[LY.I_NLOC]),
        nlu=int(I[LY.I_NEXPM]), nsteps=int(I[LY.I_NSTEPS]), n_expm=int(I[LY.I_NEXPM]),
        status=status, message=message, extra=extra)
