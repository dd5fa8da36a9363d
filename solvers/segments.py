"""The ``auto`` engine choice over time: exact where every mode is affine, stiff between.

A run starts on the exact engine. When it reaches a mode that is not affine (at time
``t_a``), the exact part is run again to just before ``t_a`` and the stiff engine goes on
from there until an event enters a mode the exact engine can take; then the exact engine
again, and so on. An averaged converter starting from rest is the case in point: a
fraction of a millisecond of discontinuous conduction (not affine), then continuous
conduction (affine) to the end. After :data:`MAX_EXACT_PARTS` exact attempts (a model that
alternates between affine and other modes all the time), the stiff engine finishes the run.

The parts are spliced into one :class:`~solvers._common.EngineOutput`: samples, events,
resets and counters concatenated, mode indices remapped, the window statistics of the
parts merged (sums of the integrals, extremes of the extremes), the window's end states
taken from the parts that hold them.
"""
from __future__ import annotations

import time

import numpy as np

from ._common import EngineOutput, ModeCache, NotAffineError, prepare_schedule
from .selection import time_resolution
from .statistics import WindowStats, window_statistics

MAX_EXACT_PARTS = 8


def _clip(window, a, b):
    if window is None:
        return None
    lo, hi = max(window[0], a), min(window[1], b)
    return (lo, hi) if hi > lo else None


def _te(t_eval, a, b, first):
    if t_eval is None:
        return None
    lo = (t_eval >= a) if first else (t_eval > a)
    return t_eval[lo & (t_eval <= b)]


def run_auto(system, cache, resets, t0, t1, x0, mask0, t_eval, *, method, rtol, atol, window,
             n_signals, max_steps, common, schedule=None):
    """Run ``[t0, t1]`` with the exact engine where it applies and the stiff one elsewhere.

    ``common`` holds the engines' shared options (``max_step``, ``max_events``, ...);
    ``schedule``, :func:`prepare_schedule` over ``[t0, t1]`` if the caller has it.
    Returns an :class:`EngineOutput`; raises nothing the engines would not.
    """
    from .exact import run_exact
    m = cache.N - cache.n
    imported = 0.0
    compiled = 0                  # segments the stiff parts ran on the EXPRB kernel

    def affine_ok(mask):
        mode = cache.get(mask)
        return ModeCache.exact_ok(mode, m) and not (window is not None and n_signals and
                                                    mode.forms is None)

    parts = []
    attempts = 0                  # exact runs started (a failed one may leave no part)
    t, x, mask, first, exact = float(t0), np.asarray(x0, dtype=float), mask0, True, True
    eps = time_resolution(t0, t1)
    while True:
        if schedule is not None:
            (sched_t, sched_b, mask), schedule = schedule, None
        else:
            sched_t, sched_b, mask = prepare_schedule(system, cache, t, t1, mask)
        if exact:
            attempts += 1
            try:
                out = run_exact(system, cache, resets, t, t1, x, mask, sched_t, sched_b,
                                _te(t_eval, t, t1, first), atol=atol,
                                window=_clip(window, t, t1), n_signals=n_signals, **common)
                parts.append((out, t, t1))
                break
            except NotAffineError as err:
                t_a = err.t
                t_b = None if t_a is None else t_a - max(4.0 * eps, 1e-12 * abs(t_a))
                if t_b is None or t_b <= t:
                    exact = False
                    continue
                sched_t, sched_b, mask = prepare_schedule(system, cache, t, t_b, mask)
                try:
                    out = run_exact(system, cache, resets, t, t_b, x, mask, sched_t, sched_b,
                                    _te(t_eval, t, t_b, first), atol=atol,
                                    window=_clip(window, t, t_b), n_signals=n_signals, **common)
                except NotAffineError:
                    exact = False
                    continue
                parts.append((out, t, t_b))
                if out.status != 0:
                    break
                t, x, first, exact = t_b, out.extra["x_final"], False, False
                mask = out.mode_masks[out.extra["mode_final"]]
                continue
        t_load = time.perf_counter()
        from .stiff import run_stiff               # scipy's integrators: loading, not solving
        imported += time.perf_counter() - t_load
        gave_up = attempts >= MAX_EXACT_PARTS
        out = run_stiff(system, cache, resets, t, t1, x, mask, sched_t, sched_b,
                        _te(t_eval, t, t1, first), method=method, rtol=rtol, atol=atol,
                        window=_clip(window, t, t1), n_signals=n_signals, max_steps=max_steps,
                        stop_when=None if gave_up else affine_ok, **common)
        imported += out.extra.pop("import_seconds", 0.0)    # the EXPRB kernel: loading
        compiled += out.extra.get("segments_compiled", 0)
        if not out.extra.get("stopped"):
            parts.append((out, t, t1))
            break
        t_s = float(out.extra["t_final"])
        parts.append((out, t, t_s))
        # the stiff engine samples t_eval points before its stop, not at it
        t, x, first, exact = t_s, out.extra["x_final"], True, True
        mask = out.mode_masks[out.extra["mode_final"]]
    out = parts[0][0] if len(parts) == 1 else splice(parts, window, n_signals, cache)
    out.extra["import_seconds"] = imported
    out.extra["segments_compiled"] = compiled
    return out


def _stats(out, win, n_signals):
    """The part's window statistics as :class:`WindowStats` (None outside the window)."""
    if win is None or "window" not in out.extra:
        return None
    if out.engine == "exact":
        return window_statistics(win[0], win[1], out.extra["window"], n_signals)
    return out.extra["window"]


def _merge(a, b):
    if a is None:
        return b
    if b is None:
        return a
    lo, hi = b.min < a.min, b.max > a.max
    return WindowStats(min(a.t0, b.t0), max(a.t1, b.t1), a.integral + b.integral,
                       a.integral_sq + b.integral_sq, np.where(lo, b.min, a.min),
                       np.where(hi, b.max, a.max), np.where(lo, b.t_min, a.t_min),
                       np.where(hi, b.t_max, a.t_max), a.error + b.error)


def splice(parts, window, n_signals, cache):
    """One :class:`EngineOutput` from consecutive ``(output, t_start, t_end)`` parts."""
    masks, index = [], {}

    def remap(out):
        table = []
        for mk in out.mode_masks:
            if mk not in index:
                index[mk] = len(masks)
                masks.append(mk)
            table.append(index[mk])
        return np.asarray(table, dtype=np.int64)

    cols = {k: [] for k in ("t", "x", "mi", "ev_t", "ev_switch", "ev_kind", "ev_old", "ev_new",
                            "rs_t", "rs_old", "rs_new", "rs_xb", "rs_xa")}
    stats, snaps = None, [None, -1, None, -1]
    for k, (out, a, b) in enumerate(parts):
        tab = remap(out)
        t, x, mi = out.t, out.x, out.mode_index
        if k > 0 and t.size and cols["t"] and cols["t"][-1].size and \
                t[0] == cols["t"][-1][-1]:
            t, x, mi = t[1:], x[:, 1:], mi[1:]            # the joint, sampled once
        cols["t"].append(t)
        cols["x"].append(x)
        cols["mi"].append(tab[mi] if mi.size else mi)
        for name in ("ev_t", "ev_switch", "ev_kind", "rs_t", "rs_xb", "rs_xa"):
            cols[name].append(getattr(out, name))
        for name in ("ev_old", "ev_new", "rs_old", "rs_new"):
            v = getattr(out, name)
            cols[name].append(tab[v] if v.size else v)
        win = _clip(window, a, b)
        stats = _merge(stats, _stats(out, win, n_signals))
        sn = out.extra.get("snapshots")
        if win is not None and sn is not None:
            if win[0] == window[0] and sn[0] is not None:
                snaps[0], snaps[1] = sn[0], int(tab[sn[1]])
            if win[1] == window[1] and sn[2] is not None:
                snaps[2], snaps[3] = sn[2], int(tab[sn[3]])
    last = parts[-1][0]
    extra = {"t_final": last.extra.get("t_final"), "x_final": last.extra.get("x_final"),
             "mode_final": int(remap(last)[last.extra["mode_final"]])
             if last.extra.get("mode_final", -1) >= 0 else -1}
    if window is not None and last.status == 0 and stats is not None:
        extra["window"] = stats
        extra["snapshots"] = tuple(snaps)
    N = cache.N
    cat = np.concatenate
    engines = "+".join(dict.fromkeys(out.engine for out, _, _ in parts))
    return EngineOutput(
        engine=engines, t=cat(cols["t"]), x=np.concatenate(cols["x"], axis=1).reshape(N, -1),
        mode_index=cat(cols["mi"]).astype(np.int64), mode_masks=masks,
        ev_t=cat(cols["ev_t"]), ev_switch=cat(cols["ev_switch"]).astype(np.int64),
        ev_kind=cat(cols["ev_kind"]).astype(np.int64),
        ev_old=cat(cols["ev_old"]).astype(np.int64), ev_new=cat(cols["ev_new"]).astype(np.int64),
        rs_t=cat(cols["rs_t"]), rs_old=cat(cols["rs_old"]).astype(np.int64),
        rs_new=cat(cols["rs_new"]).astype(np.int64),
        rs_xb=np.concatenate(cols["rs_xb"]).reshape(-1, N),
        rs_xa=np.concatenate(cols["rs_xa"]).reshape(-1, N),
        n_mode_switches=sum(o.n_mode_switches for o, _, _ in parts),
        n_events_located=sum(o.n_events_located for o, _, _ in parts),
        nfev=sum(o.nfev for o, _, _ in parts), njev=sum(o.njev for o, _, _ in parts),
        nlu=sum(o.nlu for o, _, _ in parts), nsteps=sum(o.nsteps for o, _, _ in parts),
        n_expm=sum(o.n_expm for o, _, _ in parts), status=last.status, message=last.message,
        extra=extra)


__all__ = ["run_auto", "splice"]
