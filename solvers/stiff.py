"""Stiff engine: compiled exponential Rosenbrock segments, or scipy's implicit solvers,
within each mode.

With ``method="EXPRB"`` (or ``"auto"``), a mode that brings tapes (``Mode.compiled``) is
integrated from each event to the next schedule edge by one call of the compiled kernel
(:mod:`solvers.nonlinear`): steps, guard crossings, the energy integrals and the window
statistics, with no Python call. Otherwise, and for the modes without tapes, a fresh
``scipy.integrate`` solver (Radau, BDF or LSODA, with the mode's
analytic Jacobian) runs from each event to the next schedule edge. After
every accepted step the guards are checked on the step's dense output at
``N_CHECK`` interior points, so two crossings inside one step are found
too; the first crossing is refined with ``brentq`` on the dense output to
a few ulps of ``t``. Mode selection is :func:`solvers.selection.select_mode`.

Two rules keep a diode at its threshold (the normal case in a bridge) from stopping a
run:

- A guard that starts a segment within its noise band, a tie the selection judged not
  violated, crosses where it rises out of the band, not where it passes 0. A stiff
  transient too small for the solver to resolve can hold it within round-off of 0
  while its derivative says it falls; an event there would select the same mode, again.
- A reset that moves no state by more than its noise (ulps, the state noise, or the
  solver's own ``rtol |x| + atol``) is not a jump: the new mode recomputed a slaved
  storage on a state carrying the integration's error. The state is taken, nothing is
  recorded.

The energy integrals are states of the solver, under its error control. Radau closes the
ledger to about ``rtol``; BDF, restarted at order 1 after every event, to about 1e-6
relative on ``pwm_swing.yaml`` at ``rtol = 1e-9``.
"""
from __future__ import annotations

import gc
import time
from collections import deque

import numpy as np
from scipy.integrate import BDF, LSODA, Radau
from scipy.optimize import brentq

from ._common import EngineOutput, SampleBudgetError, switches_state, switches_text
from .selection import (REL_GUARD_TOL, InconsistentModeError, guard_noise, jump_free,
                        select_mode, state_noise, time_resolution)

__all__ = ["run_stiff", "METHODS"]

METHODS = {"Radau": Radau, "BDF": BDF, "LSODA": LSODA, "EXPRB": Radau, "auto": Radau}
# "EXPRB" (and "auto", the same): compiled exponential Rosenbrock segments
# (solvers.nonlinear) for the modes that bring tapes (Mode.compiled), Radau for the others
COMPILED_METHODS = ("EXPRB", "auto")
N_CHECK = 8
EPS = np.finfo(float).eps
# Gauss-Legendre nodes and weights on [0, 1]: 5 points (degree 9) for the window
# integrals, 3 points (degree 5) for their error estimate
_X5, _W5 = np.polynomial.legendre.leggauss(5)
_X3, _W3 = np.polynomial.legendre.leggauss(3)
_NODES = np.concatenate([(_X5 + 1) / 2, (_X3 + 1) / 2])
_W5, _W3 = _W5 / 2, _W3 / 2


class _Quadrature:
    """Window statistics of the signals over the stiff engine's dense output.

    Each accepted step inside the window adds Gauss-Legendre sums (5 points) of every
    signal and its square; a 3-point rule on the same step estimates their error.
    Extremes are taken over the step ends and the quadrature nodes.
    """

    def __init__(self, k):
        self.k = k
        self.integral, self.integral_sq = np.zeros(k), np.zeros(k)
        self.error = np.zeros(k)
        self.vmin, self.vmax = np.full(k, np.inf), np.full(k, -np.inf)
        self.tmin, self.tmax = np.full(k, np.nan), np.full(k, np.nan)

    def add(self, mode, a, b, sol):
        if b <= a or mode.observe is None:
            return
        h = b - a
        ts = np.concatenate([a + h * _NODES, [a, b]])
        G = np.asarray(mode.observe(ts, sol(ts)), dtype=float).reshape(self.k, ts.size)
        if not np.all(np.isfinite(G)):
            return                      # the step's state is reported as non-finite
        g5, g3 = G[:, :5], G[:, 5:8]
        i5, i3 = h * (g5 @ _W5), h * (g3 @ _W3)
        self.integral += i5
        with np.errstate(over="ignore"):   # an overflow is a non-finite result, reported
            self.integral_sq += h * ((g5 * g5) @ _W5)
        self.error += np.abs(i5 - i3)
        lo, hi = np.argmin(G, axis=1), np.argmax(G, axis=1)
        rows = np.arange(self.k)
        better = G[rows, lo] < self.vmin
        self.vmin[better], self.tmin[better] = G[rows, lo][better], ts[lo][better]
        better = G[rows, hi] > self.vmax
        self.vmax[better], self.tmax[better] = G[rows, hi][better], ts[hi][better]

    def result(self, t0, t1):
        from .statistics import WindowStats
        return WindowStats(float(t0), float(t1), self.integral, self.integral_sq, self.vmin,
                           self.vmax, self.tmin, self.tmax, self.error)


class _Guards:
    """Guard values ``s = direction * g`` of a mode, vectorized over samples.

    ``xnoise`` (state noise at the segment start) and ``dt`` (time
    resolution) set the scale-aware noise of affine guards.
    """

    def __init__(self, mode, n, atol, xnoise, dt):
        self.mode, self.n, self.atol, self.xnoise, self.dt = mode, n, atol, xnoise, dt
        self.gs = mode.guards

    def s(self, j, t, x):
        g = self.gs[j]
        if g.c is not None:
            return g.direction * (np.asarray(g.c) @ x[:self.n] + g.d)
        return g.direction * float(g.fun(t, x))

    def s_many(self, j, ts, xs):
        g = self.gs[j]
        if g.c is not None:
            return g.direction * (np.asarray(g.c) @ xs[:self.n] + g.d)
        return np.array([g.direction * float(g.fun(t, xs[:, k])) for k, t in enumerate(ts)])

    def tol(self, j, x, t=None):
        """Noise of guard ``j`` at ``x``; with ``t``, also what it moves within ``dt``."""
        g = self.gs[j]
        if g.c is not None:
            sd = 0.0
            if t is not None:
                f = np.asarray(self.mode.rhs(t, x), dtype=float)[:self.n]
                sd = float(np.asarray(g.c, dtype=float) @ f)
            return guard_noise(np.asarray(g.c, dtype=float), g.d, x[:self.n], self.xnoise, sd,
                               REL_GUARD_TOL, self.dt)
        return self.atol

    def tol_many(self, j, xs):
        """:meth:`tol` (without ``t``) at the columns of ``xs``."""
        g = self.gs[j]
        if g.c is None:
            return np.full(xs.shape[1], self.atol)
        ac = np.abs(np.asarray(g.c, dtype=float))
        return (REL_GUARD_TOL * (ac @ np.abs(xs[:self.n]) + abs(g.d))
                + ac @ np.abs(self.xnoise))


def _first_crossing(G, theta, tie, t_old, t_new, sol):
    """Earliest ``(t*, j)`` in ``(t_old, t_new]`` where a guard rises above its
    threshold, refined on the dense output; ``(None, -1)`` if none.

    A guard that started the segment in its noise band (``tie[j]``: a tie the selection
    judged not violated) crosses where it leaves the band, never where it passes 0: in a
    stiff mode an unresolved transient can hold it within round-off of 0 while its
    derivative says it falls, and an event there would select the same mode again,
    forever (a diode held at its threshold by a leakage divider)."""
    ts = np.linspace(t_old, t_new, N_CHECK + 2)
    xs = sol(ts)
    best, jbest = None, -1
    for j in range(len(G.gs)):
        s = G.s_many(j, ts, xs)
        tols = G.tol_many(j, xs)
        if not np.any(s[1:] > theta[j] + np.maximum(tols[:-1], tols[1:])):
            continue
        for k in range(1, ts.size):
            thr = theta[j] + max(tols[k - 1], tols[k])
            if s[k] > thr:
                lo = ts[k - 1]
                if s[k - 1] > thr:
                    tc = lo
                elif tie[j] or s[k - 1] >= theta[j]:
                    f = lambda tt, j=j, thr=thr: G.s(j, tt, sol(tt)) - thr  # noqa: E731
                    tc = brentq(f, lo, ts[k], xtol=4 * EPS * max(abs(lo), abs(ts[k])),
                                rtol=4 * EPS)
                else:
                    f = lambda tt, j=j: G.s(j, tt, sol(tt)) - theta[j]  # noqa: E731
                    tc = brentq(f, lo, ts[k], xtol=4 * EPS * max(abs(lo), abs(ts[k])),
                                rtol=4 * EPS)
                if best is None or tc < best:
                    best, jbest = tc, j
                break
    return best, jbest


def _jump_noise(xnoise, x, n, rtol, atol):
    """How far a reset may move each state and still be no jump: its state noise
    (:func:`~solvers.selection.state_noise`), or the solver's tolerance ``rtol |x| + atol``
    (a slaved storage recomputed on a state carrying the integration's own error is the
    same physics). The selection and the recording judge with this one vector."""
    return np.maximum(np.abs(xnoise), rtol * np.abs(x[:n]) + atol)


STOP_DELAY = 1e-6       # of the span: how long after entering an accepted mode ``stop_when`` stops


def run_stiff(system, cache, resets, t0, t1, x0, key0, sched_t, sched_b, t_eval, **kw):
    """Run the stiff engine (see module docstring); returns an EngineOutput.

    ``stop_when(mask)``, if given, ends the run (status 0, ``extra["stopped"]``) right after
    an event that enters a mode it accepts: the caller goes on with another engine.

    Python's cyclic garbage collector is paused for the run: the loop makes no cycles, and
    its collections (triggered by the loop's many small objects, each traversing every
    object alive, a compiled model's sympy graphs too) took 10 % of a run."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        return _run_stiff(system, cache, resets, t0, t1, x0, key0, sched_t, sched_b, t_eval,
                          **kw)
    finally:
        if enabled:
            gc.enable()


def _run_stiff(system, cache, resets, t0, t1, x0, key0, sched_t, sched_b, t_eval, *,
               method, rtol, atol, max_step, max_events, zeno_events, zeno_window,
               window=None, n_signals=0, max_steps=None, max_samples=None, progress=None,
               stop_when=None):
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}")
    Solver = METHODS[method]
    n = cache.n
    index, masks = {}, []

    def idx(mask):
        if mask not in index:
            index[mask] = len(masks)
            masks.append(mask)
        return index[mask]

    ts, xs, ms = [], [], []
    ev = ([], [], [], [], [])
    rs = ([], [], [], [], [])
    counters = {"nfev": 0, "njev": 0, "nlu": 0, "nsteps": 0, "nsw": 0, "nloc": 0,
                "compiled": 0, "import": 0.0}
    ring = deque(maxlen=zeno_events + 1)
    te = None if t_eval is None else np.asarray(t_eval, dtype=float)
    te_pos = 0
    status, message = 0, "The solver successfully reached the end of the integration interval."
    reset_fn = (lambda o, k, t, x: resets.apply(o, k, t, x)) if resets.active else None
    xscale = np.abs(np.asarray(x0, dtype=float)[:n])     # running max |x| (guard noise)
    dt_res = time_resolution(t0, t1)
    quad = _Quadrature(n_signals) if window is not None else None
    memo: dict = {}                   # (old, forced) -> selected key: see select_mode
    snaps = [None, -1, None, -1]
    inside = [False]                  # the segment being integrated is inside the window

    def sample(t, x, mask):
        if max_samples is not None and te is None and len(ts) >= max_samples:
            raise SampleBudgetError(f"more than {max_samples} samples at the steps and events")
        ts.append(t)
        xs.append(np.array(x, dtype=float))
        ms.append(idx(mask))

    def emit_requested_samples(t_lo, t_hi, include_hi, sol, mask):
        nonlocal te_pos
        while te_pos < te.size and (te[te_pos] < t_hi or (include_hi and te[te_pos] == t_hi)):
            if te[te_pos] >= t_lo:
                sample(te[te_pos], sol(te[te_pos]), mask)
            te_pos += 1

    def segment(t, x, t_next, key, xnoise):
        """Integrate in mode ``key`` from t toward t_next; stop at a crossing.
        ``xnoise``: state noise at t (guard tolerances).

        Returns ``(t_stop, x_stop, fired_switch or -1, error message or None)``.
        """
        mode = cache.get(key)
        nonfinite = (f"the state became non-finite (NaN or infinite) after t={t:.17g}, in "
                     f"mode {switches_state(system, key)}")
        if method in COMPILED_METHODS and mode.compiled is not None:
            return compiled_segment(mode, key, t, x, t_next, xnoise, nonfinite)
        last_rate[0] = None
        G = _Guards(mode, n, atol, xnoise, dt_res)
        theta = np.empty(len(G.gs))
        tie = np.zeros(len(G.gs), dtype=bool)
        for j in range(len(G.gs)):
            s0, tol0 = G.s(j, t, x), G.tol(j, x, t)
            if s0 > tol0:
                return t, x, mode.guards[j].switch, None   # violated at start (a reset)
            theta[j] = max(s0, 0.0)
            tie[j] = s0 >= -tol0
        kw = {} if mode.jac is None else {"jac": mode.jac}
        try:
            solver = Solver(mode.rhs, t, x, t_next, rtol=rtol, atol=atol, max_step=max_step,
                            **kw)
        except ValueError:          # scipy refuses non-finite values
            return t, x, -1, nonfinite
        out = (t_next, None, -1, None)
        while solver.status == "running":
            try:
                with np.errstate(all="ignore"):     # an overflow is reported, not warned
                    msg = solver.step()
            except ValueError:
                out = (solver.t, solver.y, -1, nonfinite)
                break
            counters["nsteps"] += 1
            if progress is not None and counters["nsteps"] % 200 == 0:
                progress(float(solver.t))
            if max_steps is not None and counters["nsteps"] >= max_steps:
                out = (solver.t, solver.y, -1, f"max_steps={max_steps} reached at "
                       f"t={solver.t:.17g}, in mode {switches_state(system, key)}")
                break
            if solver.status == "failed":
                out = (solver.t, solver.y, -1, f"{method} failed at t={solver.t:.17g}: {msg}")
                break
            if not np.all(np.isfinite(solver.y)):
                out = (solver.t, solver.y, -1, "the state became non-finite (NaN or infinite) "
                       f"in the step from t={solver.t_old:.17g}, in mode "
                       f"{switches_state(system, key)}")
                break
            np.maximum(xscale, np.abs(solver.y[:n]), out=xscale)
            sol = solver.dense_output()
            t_fire, j = _first_crossing(G, theta, tie, solver.t_old, solver.t, sol)
            if inside[0] and n_signals:
                quad.add(mode, solver.t_old, t_fire if j >= 0 else solver.t, sol)
            if j >= 0:
                if te is not None:
                    emit_requested_samples(solver.t_old, t_fire, False, sol, key)
                out = (float(t_fire), sol(t_fire), mode.guards[j].switch, None)
                break
            if te is not None:
                emit_requested_samples(solver.t_old, solver.t, solver.t >= t1, sol, key)
            else:
                sample(solver.t, solver.y, key)
        for name in ("nfev", "njev", "nlu"):
            counters[name] += getattr(solver, name)
        if out[1] is None:
            out = (t_next, solver.y.copy(), -1, None)
        return out

    h_last: dict = {}                 # EXPRB: the first step accepted in each mode
    last_rate = [None]                # EXPRB: the rate where the last segment ended

    def compiled_segment(mode, key, t, x, t_next, xnoise, nonfinite):
        """:func:`segment` on the compiled kernel, stopping at the requested samples."""
        nonlocal te_pos
        from .nonlinear import (SEG_CROSS, SEG_END, SEG_NONFINITE, SEG_VIOLATED, kernel_ready,
                                run_segment)
        if not counters["compiled"]:            # loading the kernel is not solving
            t_load = time.perf_counter()
            kernel_ready(load=True)
            counters["import"] += time.perf_counter() - t_load
        ng = len(mode.guards)
        theta, tie = np.zeros(ng), np.zeros(ng, dtype=np.bool_)
        init = init_call = True
        h_go = None
        rate = last_rate[0] = np.empty(cache.N)
        while True:
            if te is not None:
                while te_pos < te.size and te[te_pos] <= t and te[te_pos] < t_next:
                    sample(te[te_pos], x, key)
                    te_pos += 1
            t_stop = t_next
            if te is not None and te_pos < te.size and te[te_pos] < t_next:
                t_stop = float(te[te_pos])
            if max_steps is not None and counters["nsteps"] >= max_steps:
                return t, x, -1, (f"max_steps={max_steps} reached at t={t:.17g}, in mode "
                                  f"{switches_state(system, key)}")
            h0 = h_go if h_go is not None else h_last.get(key, t_stop - t)
            code, t, x, j, (h_go, h_first) = run_segment(
                mode.compiled, mode, t, x, t_stop, h0, n,
                theta=theta, tie=tie, xnoise=xnoise, rtol=rtol, atol=atol,
                max_step=max_step, rel=REL_GUARD_TOL, dt_res=dt_res, quad=quad,
                inside=inside[0], counters=counters, init=init, rate=rate)
            init = False
            if code == SEG_VIOLATED:
                last_rate[0] = None
                return t, x, mode.guards[j].switch, None   # violated at start (a reset)
            if h_first > 0.0 and init_call:
                h_last[key] = 2.0 * h_first     # how this mode is entered, next time
            init_call = False
            counters["compiled"] += 1
            np.maximum(xscale, np.abs(x[:n]), out=xscale)
            if code == SEG_NONFINITE:
                return t, x, -1, nonfinite
            if code == SEG_CROSS:
                return t, x, mode.guards[j].switch, None
            if code != SEG_END:
                return t, x, -1, (f"EXPRB: the step size underflowed at t={t:.17g}, in mode "
                                  f"{switches_state(system, key)}")
            if progress is not None:
                progress(float(t))
            if t_stop >= t_next:
                t = t_next
                if te is None:
                    sample(t, x, key)
                elif t >= t1:
                    while te_pos < te.size and te[te_pos] <= t:
                        sample(te[te_pos], x, key)
                        te_pos += 1
                return t, x, -1, None

    t, x = float(t0), np.array(x0, dtype=float)
    stopped = False
    xnoise = state_noise(xscale)                          # state noise at the last event
    try:
        key = select_mode(cache.get, key0, key0, cache.auto_mask, t, x, n, rel=REL_GUARD_TOL,
                          atol=atol, xnoise=xnoise, dt=dt_res)
    except InconsistentModeError as err:
        key = None
        status, message = -1, (f"no consistent initial mode at t={t:.17g}: switches involved "
                               f"{switches_text(system, err.involved)}")
    if key is not None and te is None:
        sample(t, x, key)
    k_edge = 0
    bounds = [] if window is None else [b for b in window if b > t]
    if window is not None and window[0] <= t:
        snaps[0], snaps[1] = np.array(x, dtype=float), idx(key) if key is not None else -1
    stop_at = None
    while key is not None:
        t_next = sched_t[k_edge] if k_edge < sched_t.size else t1
        if bounds and bounds[0] < t_next:
            t_next = bounds[0]
        if stop_at is not None and stop_at < t_next:
            t_next = stop_at
        sw = -1
        if t_next > t:
            inside[0] = window is not None and window[0] <= t and t_next <= window[1]
            t, x, sw, err = segment(t, x, t_next, key, xnoise)
            if err is not None:
                status, message = -1, err
                break
            x = np.array(x, dtype=float)
        if stop_at is not None and sw < 0 and t >= stop_at and t < t1 and \
                not (bounds and t >= bounds[0]) and \
                not (k_edge < sched_t.size and t >= sched_t[k_edge]):
            stopped = True
            break
        if bounds and sw < 0 and t >= bounds[0]:
            which = 0 if bounds[0] == window[0] else 2
            snaps[which], snaps[which + 1] = np.array(x, dtype=float), idx(key)
            bounds.pop(0)
            if not (k_edge < sched_t.size and t >= sched_t[k_edge]) and t < t1:
                continue                            # a window end only: no event here
        if sw >= 0:
            forced, kind = key ^ (1 << sw), 1
        elif k_edge < sched_t.size and t >= sched_t[k_edge]:
            forced, kind = (key & ~cache.ctrl_mask) | int(sched_b[k_edge]), 0
            k_edge += 1
            if forced == key:
                continue
            sw = next(b for b in range(63) if ((forced ^ key) >> b) & 1)
        else:
            break                                   # reached t1
        # --- event at t: select, reset, record ---
        np.maximum(xscale, np.abs(x[:n]), out=xscale)
        rate = last_rate[0] if last_rate[0] is not None else cache.get(key).rhs(t, x)
        last_rate[0] = None
        xnoise = state_noise(xscale, np.asarray(rate)[:n], dt_res)
        try:
            jn = _jump_noise(xnoise, x, n, rtol, atol)
            new_key = select_mode(cache.get, key, forced, cache.auto_mask, t, x, n,
                                  reset=reset_fn, rel=REL_GUARD_TOL, atol=atol,
                                  xnoise=xnoise, dt=dt_res, memo=memo, jump_noise=jn)
        except InconsistentModeError as err:
            if te is None:
                sample(t, x, key)
            status, message = -1, (f"no consistent mode at t={t:.17g}: switches involved "
                                   f"{switches_text(system, err.involved)}; every "
                                   "combination of them violates a guard")
            break
        x_post = x
        if reset_fn is not None and new_key != key:
            x_post = np.asarray(reset_fn(key, new_key, t, x), dtype=float)
            if not jump_free(x_post, x, jn):
                for lst, v in zip(rs, (t, idx(key), idx(new_key), x.copy(), x_post.copy())):
                    lst.append(v)
        if te is None:
            sample(t, x, key)
            sample(t, x_post, new_key)
        for lst, v in zip(ev, (t, sw, kind, idx(key), idx(new_key))):
            lst.append(v)
        counters["nloc"] += kind == 1
        counters["nsw"] += new_key != key
        ring.append((t, (key ^ new_key) | (1 << sw)))
        key, x = new_key, np.array(x_post, dtype=float)
        # a mode the caller's engine takes: go on a little (out of the guards' noise bands,
        # where that engine's own selection agrees), then stop
        stop_at = min(t1, t + STOP_DELAY * (t1 - t0)) if stop_when is not None and \
            t < t1 and stop_when(key) else None
        if len(ring) == ring.maxlen and t - ring[0][0] <= zeno_window:
            mask = 0
            for _, mk in ring:
                mask |= mk
            status, message = -1, (f"chattering (Zeno) stopped at t={t:.17g}: more than "
                                   f"{zeno_events} events within {zeno_window:g} s of "
                                   f"simulated time; switches involved: "
                                   f"{switches_text(system, mask)}")
            break
        if len(ev[0]) >= max_events:
            status, message = -1, f"max_events={max_events} reached at t={t:.17g}"
            break
    if status == 0 and key is not None and not stopped:
        if te is not None:
            while te_pos < te.size:
                sample(te[te_pos], x, key)
                te_pos += 1
        elif not ts or ts[-1] != t:
            sample(t, x, key)
    N = cache.N
    extra = {"t_final": float(t), "x_final": np.array(x, dtype=float),
             "mode_final": idx(key) if key is not None else -1,
             "segments_compiled": counters["compiled"], "import_seconds": counters["import"]}
    if stopped:
        extra["stopped"] = True
    if window is not None and status == 0:
        if snaps[2] is None and not stopped:
            snaps[2], snaps[3] = np.array(x, dtype=float), idx(key)
        extra["window"] = quad.result(*window) if n_signals else None
        extra["snapshots"] = tuple(snaps)
    return EngineOutput(
        engine="stiff", t=np.array(ts, dtype=float),
        x=np.array(xs, dtype=float).reshape(-1, N).T, mode_index=np.array(ms, dtype=np.int64),
        mode_masks=masks,
        ev_t=np.array(ev[0], dtype=float), ev_switch=np.array(ev[1], dtype=np.int64),
        ev_kind=np.array(ev[2], dtype=np.int64), ev_old=np.array(ev[3], dtype=np.int64),
        ev_new=np.array(ev[4], dtype=np.int64),
        rs_t=np.array(rs[0], dtype=float), rs_old=np.array(rs[1], dtype=np.int64),
        rs_new=np.array(rs[2], dtype=np.int64), rs_xb=np.array(rs[3]).reshape(-1, N),
        rs_xa=np.array(rs[4]).reshape(-1, N),
        n_mode_switches=int(counters["nsw"]), n_events_located=int(counters["nloc"]),
        nfev=counters["nfev"], njev=counters["njev"], nlu=counters["nlu"],
        nsteps=counters["nsteps"], status=status, message=message, extra=extra)
