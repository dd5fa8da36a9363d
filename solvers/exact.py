"""Exact piecewise-affine engine: Python side.

Owns the tables the compiled kernel (:mod:`solvers._kernel`) reads, and
answers its requests: derive a mode, resolve a reset map, grow a buffer.
Everything else (stepping, crossings, mode selection, bookkeeping) runs
compiled.
"""
from __future__ import annotations

import numpy as np

from . import _kernel as K
from ._common import EngineOutput, ModeCache, NotAffineError, switches_text
from .affine import augment, quadratic_generator

__all__ = ["run_exact"]

CACHE_SLOTS = 4        # cached interval lengths per mode
NSUB_MIN = 4           # sub-steps per interval scanned for guard crossings
REL_GUARD_TOL = 1e-10  # relative round-off tolerance of guard values


def _grow(a, size, axis0_fill=0):
    """Copy of ``a`` with first axis grown to ``size``."""
    out = np.full((size,) + a.shape[1:], axis0_fill, dtype=a.dtype)
    out[: a.shape[0]] = a
    return out


class _Tables:
    """Mode, propagator-cache and reset tables, grown on demand."""

    def __init__(self, n, m, cap=8, gmax=2, rcap=8):
        self.n, self.m = n, m
        n1 = n + 1
        self.nw = n1 * (n1 + 1) // 2
        nb = self.nw + m
        N = n + m
        self.n_modes = 0
        self.masks = []
        z = np.zeros
        self.mode = [z(cap, np.int64), z((cap, n1, n1)), z((cap, nb, nb)), z(cap),
                     z(cap, np.int64), z((cap, gmax, n1)), z((cap, gmax, n1)),
                     z((cap, gmax, n1)), z((cap, gmax, n1)), z((cap, gmax, n1)),
                     z((cap, gmax)), z((cap, gmax), np.int64), z((cap, gmax), np.int64)]
        S = CACHE_SLOTS
        self.cache = [z((cap, S)), z((cap, S), np.int64), z((cap, S, n1, n1)),
                      z((cap, S, n1, n1)), z((cap, S, m, self.nw)), z(cap, np.int64),
                      z(cap, np.int64)]
        self.n_res = 0
        self.reset = [z(rcap, np.int64), z(rcap, np.int64), z(rcap, np.int64),
                      z((rcap, N, N)), z((rcap, N))]

    def tuples(self):
        return tuple(self.mode), tuple(self.cache), tuple(self.reset)

    def add_mode(self, mask, mode):
        n = self.n
        cap = self.mode[0].shape[0]
        if self.n_modes == cap:
            self.mode = [_grow(a, 2 * cap) for a in self.mode]
            self.cache = [_grow(a, 2 * cap) for a in self.cache]
        ng = len(mode.guards)
        gmax = self.mode[5].shape[1]
        if ng > gmax:
            pad = ng - gmax
            for i in range(5, 13):
                a = self.mode[i]
                widths = [(0, 0), (0, pad)] + [(0, 0)] * (a.ndim - 2)
                self.mode[i] = np.pad(a, widths)
        A, b = (np.asarray(v, dtype=float) for v in mode.affine)
        M = augment(A, b)
        G = quadratic_generator(A, b, mode.quadratic)
        i = self.n_modes
        mk, mM, mG, mom, mng, G0, G1, G2, A0, A1, cs, dr, sw = self.mode
        mk[i] = mask
        mM[i] = M
        mG[i] = G
        ev = np.linalg.eigvals(A) if n else np.zeros(0)
        mom[i] = float(np.max(np.abs(ev.imag))) if ev.size else 0.0
        mng[i] = ng
        for j, g in enumerate(mode.guards):
            row = np.append(np.asarray(g.c, dtype=float).reshape(n), float(g.d))
            G0[i, j] = row
            G1[i, j] = row @ M
            G2[i, j] = row @ M @ M
            A0[i, j] = np.abs(row)
            A1[i, j] = np.abs(row) @ np.abs(M)
            cs[i, j] = np.abs(row[:n]).sum()
            dr[i, j] = g.direction
            sw[i, j] = g.switch
        self.cache[5][i] = 0
        self.cache[6][i] = 0
        self.masks.append(mask)
        self.n_modes += 1
        return i

    def add_reset(self, old, new, res):
        cap = self.reset[0].shape[0]
        if self.n_res == cap:
            self.reset = [_grow(a, 2 * cap) for a in self.reset]
        i = self.n_res
        self.reset[0][i] = old
        self.reset[1][i] = new
        if res is None:
            self.reset[2][i] = 1
        else:
            self.reset[2][i] = 0
            self.reset[3][i] = res[0]
            self.reset[4][i] = res[1]
        self.n_res += 1


def _outputs(N, cs, ce, cr, zeno_events):
    z = np.zeros
    return [z(cs), z((cs, N)), z(cs, np.int64),
            z(ce), z(ce, np.int64), z(ce, np.int64), z(ce, np.int64), z(ce, np.int64),
            z(cr), z(cr, np.int64), z(cr, np.int64), z((cr, N)), z((cr, N)),
            z(zeno_events + 1), z(zeno_events + 1, np.int64)]


def run_exact(system, cache: ModeCache, resets, t0, t1, x0, key0, sched_t, sched_b,
              t_eval, *, atol, max_step, max_events, zeno_events, zeno_window):
    """Run the compiled exact engine; raises NotAffineError if a reached mode
    or reset is not affine (the caller may fall back to the stiff engine)."""
    n, N = cache.n, cache.N
    m = N - n
    tabs = _Tables(n, m)
    use_t_eval = t_eval is not None
    te = np.ascontiguousarray(t_eval if use_t_eval else np.zeros(0), dtype=float)
    n_guess = 2 * sched_t.size + 16
    OT = _outputs(N, (te.size + 8) if use_t_eval else 2 * n_guess, n_guess, 16, zeno_events)
    ist = np.zeros(K.N_IST, dtype=np.int64)
    fst = np.zeros(K.N_FST)
    x_cur = np.array(x0, dtype=float)
    x_pend = np.array(x0, dtype=float)
    fst[K.F_T] = fst[K.F_TPEND] = t0
    ist[K.I_PEND] = K.P_INIT
    ist[K.I_PEND_OLD] = -1
    ist[K.I_PEND_FORCED] = key0
    ist[K.I_FULL] = 1
    IN = (np.ascontiguousarray(sched_t, dtype=float), np.ascontiguousarray(sched_b, dtype=np.int64), te)
    fp = np.array([t1, max_step, REL_GUARD_TOL, atol, zeno_window])
    ip = np.array([n, m, cache.ctrl_mask, cache.auto_mask, NSUB_MIN, zeno_events, max_events,
                   int(use_t_eval), int(resets.active), cache.n_switches], dtype=np.int64)
    status, message = 0, "The solver successfully reached the end of the integration interval."
    while True:
        MT, CT, RT = tabs.tuples()
        ist[K.I_NMODES] = tabs.n_modes
        ist[K.I_NRES] = tabs.n_res
        code = K.run(ist, fst, x_cur, x_pend, IN, MT, CT, RT, tuple(OT), fp, ip)
        if code == K.DONE:
            break
        if code == K.NEED_MODE:
            mask = int(ist[K.I_NEED_A])
            mode = cache.get(mask)
            if not ModeCache.exact_ok(mode, m):
                raise NotAffineError(f"mode {mode.key} has no affine form (or a guard without c)")
            tabs.add_mode(mask, mode)
        elif code == K.NEED_RESET:
            old, new = int(ist[K.I_NEED_A]), int(ist[K.I_NEED_B])
            tabs.add_reset(old, new, resets.affine(old, new, fst[K.F_TPEND], x_pend))
        elif code == K.BUF_SAMPLES:
            c = OT[0].shape[0]
            size = max(2 * c, c + int(ist[K.I_NEED_C]) + 8)
            OT[0:3] = [_grow(a, size) for a in OT[0:3]]
        elif code == K.BUF_EVENTS:
            OT[3:8] = [_grow(a, 2 * OT[3].shape[0]) for a in OT[3:8]]
        elif code == K.BUF_RESETS:
            OT[8:13] = [_grow(a, 2 * OT[8].shape[0]) for a in OT[8:13]]
        else:
            status = -1
            t = fst[K.F_TPEND]
            if code == K.ZENO:
                mask = int(np.bitwise_or.reduce(OT[14]))
                message = (f"chattering (Zeno) stopped at t={t:.17g}: more than {zeno_events} "
                           f"events within {zeno_window:g} s of simulated time; switches "
                           f"involved: {switches_text(system, mask)}")
            elif code == K.INCONSISTENT:
                message = (f"no consistent mode at t={t:.17g}: switches involved "
                           f"{switches_text(system, int(ist[K.I_NEED_A]))}; every combination "
                           "of them violates a guard")
            elif code == K.MAX_EVENTS:
                message = f"max_events={max_events} reached at t={t:.17g}"
            else:
                message = f"exact engine failed with code {code}"
            break
    ns, ne, nr = int(ist[K.I_NS]), int(ist[K.I_NE]), int(ist[K.I_NR])
    return EngineOutput(
        engine="exact", t=OT[0][:ns].copy(), x=OT[1][:ns].copy(), mode_index=OT[2][:ns].copy(),
        mode_masks=list(tabs.masks),
        ev_t=OT[3][:ne].copy(), ev_switch=OT[4][:ne].copy(), ev_kind=OT[5][:ne].copy(),
        ev_old=OT[6][:ne].copy(), ev_new=OT[7][:ne].copy(),
        rs_t=OT[8][:nr].copy(), rs_old=OT[9][:nr].copy(), rs_new=OT[10][:nr].copy(),
        rs_xb=OT[11][:nr].copy(), rs_xa=OT[12][:nr].copy(),
        n_mode_switches=int(ist[K.I_NSW]), n_events_located=int(ist[K.I_NLOC]),
        nlu=int(ist[K.I_NEXPM]), nsteps=int(ist[K.I_NSTEPS]), n_expm=int(ist[K.I_NEXPM]),
        status=status, message=message,
        extra={"cache_hits": int(ist[K.I_HITS])})
