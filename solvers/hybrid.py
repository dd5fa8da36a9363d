"""Switched (hybrid) systems: interface types and the ``simulate_hybrid`` driver.

A hybrid system has controlled switches, driven by a known schedule (PWM
edges, never searched for), and autonomous switches (diodes) toggled by
guards ``g(t, x)`` crossing zero. Each combination of switch states (a
*key*) is a mode with its own vector field. The system derives modes
lazily; the driver asks only for modes actually reached and caches them.

Examples
--------
A constant-current ramp with an ideal diode that stops conducting when the
current reaches zero (state ``x = [i]``, ``di/dt = -1`` while on):

>>> import numpy as np
>>> from solvers import Guard, HybridSystem, Mode, simulate_hybrid
>>> on = Mode((True,), lambda t, x: np.array([-1.0]), None,
...           (Guard(0, lambda t, x: x[0], -1, c=np.array([1.0])),),
...           affine=(np.zeros((1, 1)), np.array([-1.0])))
>>> off = Mode((False,), lambda t, x: np.zeros(1), None,
...            (Guard(0, lambda t, x: x[0], +1, c=np.array([1.0])),),
...            affine=(np.zeros((1, 1)), np.zeros(1)))
>>> sys = HybridSystem(n_states=1, n_dynamic=1, controlled=[False],
...                    mode={(True,): on, (False,): off})
>>> res = simulate_hybrid(sys, (0.0, 2.0), [0.5], key0=(True,))
>>> res.engine, res.t_events.tolist(), res.modes
('exact', [0.5], [(True,), (False,)])
"""
from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ._common import ModeCache, NotAffineError, ResetResolver, key_of, mask_of, prepare_schedule
from .results import EventLog, HybridResult, ResetLog

__all__ = ["Guard", "Mode", "HybridSystem", "simulate_hybrid", "EXACT_MAX_STATES"]

#: ``engine="auto"`` runs the exact engine up to this many dynamic states and the stiff one
#: above: the exact engine propagates the quadratic basis of the state, ``(n+1)(n+2)/2``
#: entries, and with every signal's statistics its cost per interval overtakes the stiff
#: engine's (EXPRB segments) there (``bench/bench_ladder.py --periods 120``, a PWM R-L-C
#: ladder at 10 kHz: the exact engine 1.2x faster at 10 states, the stiff one 1.35x
#: faster at 12 and 2.5x at 16).
EXACT_MAX_STATES = 10


@dataclass(frozen=True)
class Guard:
    """Switching condition of an autonomous switch.

    Parameters
    ----------
    switch : int
        Index of the autonomous switch this guard toggles.
    fun : callable
        ``g(t, x)`` over the full state vector.
    direction : int
        +1: fires when ``g`` crosses 0 upward; -1: downward.
    c, d : ndarray of length n_dynamic, float
        If ``c`` is given, ``g(t, x) = c @ x[:n] + d`` exactly (affine
        guard); required by the exact engine.
    name : str
    """

    switch: int
    fun: Callable[[float, np.ndarray], float]
    direction: int
    c: np.ndarray | None = None
    d: float = 0.0
    name: str = ""


@dataclass(frozen=True)
class Mode:
    """One switching mode.

    Parameters
    ----------
    key : tuple of bool
        State of every switch, controlled and autonomous.
    rhs : callable
        ``dx/dt = rhs(t, x)`` over the full state ``[x_dyn, E]``.
    jac : callable or None
        Jacobian of ``rhs`` (full state).
    guards : tuple of Guard
        Guards that can fire from this mode.
    affine : (A, b) or None
        ``dx_dyn/dt = A x_dyn + b``, constant in the mode.
    quadratic : (Q, L, c) or None
        ``dE_k/dt = x^T Q_k x + L_k . x + c_k`` with ``x = x_dyn``.
    forms : ndarray (k, nw) or None
        The system's ``k`` signals in this mode as linear forms over
        ``vech(y y^T)``, ``y = [x_dyn, 1]`` (pairs ``i <= j`` row by row): exact window
        statistics on the exact engine.
    observe : callable or None
        ``observe(t, X) -> (k, len(t))``: the signals at states ``X`` (columns of the
        full state): window statistics on the stiff engine.
    tapes : callable or None
        ``tapes() -> solvers.nonlinear.CompiledMode or None``: the mode's equations as
        tapes, built on first use (the exact engine never asks). The stiff engine's
        ``method="EXPRB"`` integrates a mode that has them in compiled code, the others
        by Radau. Read them through :attr:`compiled`.
    """

    key: tuple
    rhs: Callable[[float, np.ndarray], np.ndarray]
    jac: Callable[[float, np.ndarray], np.ndarray] | None
    guards: tuple = ()
    affine: tuple | None = None
    quadratic: tuple | None = None
    forms: np.ndarray | None = None
    observe: Callable | None = None
    tapes: Callable[[], object] | None = None

    @property
    def compiled(self):
        """The mode's tapes (a ``CompiledMode``), or None."""
        return None if self.tapes is None else self.tapes()


@dataclass
class HybridSystem:
    """Concrete hybrid system built from callables (or a dict of modes).

    Parameters
    ----------
    n_states, n_dynamic : int
        ``n + m`` and ``n``.
    controlled : sequence of bool
        Marks the schedule-driven switches.
    mode : callable or mapping
        ``mode(key) -> Mode``, or a mapping from keys to modes.
    schedule : callable, optional
        ``schedule(t0, t1) -> (times, states)``; ``states[k]`` (bools over
        the controlled switches, in index order) is in force from
        ``times[k]`` on. An entry at or before ``t0`` sets the initial
        controlled state. None: the controlled switches never change.
    reset : callable, optional
        ``reset(old_key, new_key, t, x) -> x``, the jump at a mode change.
    reset_affine : callable, optional
        ``reset_affine(old_key, new_key) -> (R, r) or None`` (identity): the
        same jump as ``x -> R x + r``; lets the exact engine skip probing.
    switch_names : sequence of str, optional
        Used in messages.
    n_signals : int
        Signals the modes give ``forms`` / ``observe`` for (window statistics).
    """

    n_states: int
    n_dynamic: int
    controlled: Sequence[bool]
    mode: Callable | Mapping
    schedule: Callable | None = None
    reset: Callable | None = None
    reset_affine: Callable | None = None
    switch_names: Sequence[str] | None = field(default=None)
    n_signals: int = 0

    def __post_init__(self):
        self.controlled = np.asarray(self.controlled, dtype=bool).reshape(-1)
        if isinstance(self.mode, Mapping):
            table = dict(self.mode)
            self.mode = lambda key: table[tuple(bool(v) for v in key)]

    @property
    def n_switches(self):
        return int(self.controlled.size)


def _assemble(out, cache, t_wall, n_switches, window, n_signals):
    modes = [key_of(mk, n_switches) for mk in out.mode_masks]
    events = EventLog(out.ev_t, out.ev_switch, out.ev_kind, out.ev_old, out.ev_new, modes)
    resets = ResetLog(out.rs_t, out.rs_old, out.rs_new, out.rs_xb, out.rs_xa, modes)
    stats, snaps = None, None
    if window is not None and "snapshots" in out.extra:
        snaps = out.extra["snapshots"]
        if out.engine == "exact":
            from .statistics import window_statistics
            stats = window_statistics(window[0], window[1], out.extra["window"], n_signals)
        else:
            stats = out.extra["window"]
    return HybridResult(
        t=out.t, x=out.x, mode_index=out.mode_index, modes=modes,
        t_events=out.ev_t, events=events, resets=resets,
        n_mode_switches=out.n_mode_switches, n_events_located=out.n_events_located,
        n_modes_derived=len(cache), nfev=out.nfev, njev=out.njev, nlu=out.nlu,
        nsteps=out.nsteps, status=out.status, message=out.message, success=out.status == 0,
        solve_seconds=max(t_wall - cache.derive_seconds, 0.0), engine=out.engine,
        n_expm=out.n_expm, derive_seconds=cache.derive_seconds,
        t_final=out.extra.get("t_final"), x_final=out.extra.get("x_final"),
        mode_final=out.extra.get("mode_final"), window_stats=stats, window_states=snaps,
        segments_compiled=int(out.extra.get("segments_compiled", 0)))


def simulate_hybrid(system, t_span, x0, key0=None, *, engine="auto", method="Radau",
                    rtol=1e-8, atol=1e-10, max_step=np.inf, max_events=10_000_000,
                    zeno_events=1000, zeno_window=1e-9, t_eval=None, window=None,
                    max_steps=None, max_samples=None, progress=None):
    """Simulate a switched system over ``t_span``.

    Parameters
    ----------
    system : hybrid system
        See :class:`HybridSystem` for the protocol.
    t_span : (float, float)
    x0 : array_like, shape (n_states,)
    key0 : sequence of bool, optional
        Initial guess of the switch states (autonomous ones are then made
        consistent; controlled ones come from the schedule). Default all off.
    engine : {"auto", "exact", "stiff"}
        "exact": closed-form piecewise-affine engine (every reached mode
        needs ``affine``, ``quadratic`` when there are integrals, and guards
        with ``c``; resets must be affine). "stiff": scipy solver per mode.
        "auto": exact while every mode reached is affine, stiff from one that is
        not, exact again from the first event into an affine mode
        (:mod:`solvers.segments`); stiff for more than :data:`EXACT_MAX_STATES`
        dynamic states.
    method : {"Radau", "BDF", "LSODA", "EXPRB", "auto"}
        Solver of the stiff engine. "EXPRB" (and "auto", the same): compiled exponential
        Rosenbrock segments (:mod:`solvers.nonlinear`) in the modes that bring tapes
        (``Mode.compiled``), Radau in the others.
    rtol, atol : float
        Stiff engine tolerances; ``atol`` is also the absolute tolerance of
        guards without ``c``. Affine guards are judged on a scale-aware noise
        level (:func:`solvers.selection.guard_noise`), whatever their scaling.
    max_step : float
        Longest step (stiff) or propagation interval (exact).
    max_events : int
        Stop (status -1) after this many events.
    zeno_events, zeno_window : int, float
        Stop (status -1) when more than ``zeno_events`` events fall within
        ``zeno_window`` seconds of simulated time.
    t_eval : array_like, optional
        Sorted times in ``t_span`` to sample (dense output); by default
        every interval end and event (pre- and post-event samples).
    max_steps : int, optional
        Stop (status -1) after this many stiff steps (default: no limit).
    max_samples : int, optional
        With the default ``t_eval``: raise :class:`SampleBudgetError` rather than record
        more samples than this.
    progress : callable, optional
        ``progress(t)`` is called now and then (at least every ~50 ms of solving) with the
        time reached; an exception it raises (e.g. KeyboardInterrupt) ends the run.
    window : (float, float), optional
        Window of the statistics of the ``system.n_signals`` signals
        (``HybridResult.window_stats``) and of the states at its ends (left
        limits, ``window_states``). Exact on the exact engine; quadrature over
        each step's dense output, with an error estimate, on the stiff engine.

    Returns
    -------
    HybridResult
    """
    # loading the compiled kernel or scipy's integrators (once per process) is not solving
    t_load = time.perf_counter()
    if engine in ("auto", "exact"):
        from .exact import run_exact  # noqa: F401
        from .exact.aot import kernel_run
        kernel_run()
    if engine == "stiff":
        from . import stiff  # noqa: F401
    load_seconds = time.perf_counter() - t_load
    t_wall = time.perf_counter()
    t0, t1 = float(t_span[0]), float(t_span[1])
    if not t1 > t0:
        raise ValueError("t_span must be increasing")
    if engine not in ("auto", "exact", "stiff"):
        raise ValueError("engine must be 'auto', 'exact' or 'stiff'")
    cache = ModeCache(system)
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    if x0.size != cache.N:
        raise ValueError(f"x0 must have n_states={cache.N} entries")
    if t_eval is not None:
        t_eval = np.asarray(t_eval, dtype=float).reshape(-1)
        if np.any(np.diff(t_eval) < 0) or (t_eval.size and (t_eval[0] < t0 or t_eval[-1] > t1)):
            raise ValueError("t_eval must be sorted and within t_span")
    if window is not None:
        window = (float(window[0]), float(window[1]))
        if not t0 <= window[0] < window[1] <= t1:
            raise ValueError("window must satisfy t_span[0] <= t0 < t1 <= t_span[1]")
    n_signals = int(getattr(system, "n_signals", 0) or 0)
    mask0 = 0 if key0 is None else mask_of(key0)
    sched_t, sched_b, mask0 = prepare_schedule(system, cache, t0, t1, mask0)
    resets = ResetResolver(system, cache.N)
    common = dict(max_step=float(max_step), max_events=int(max_events),
                  zeno_events=int(zeno_events), zeno_window=float(zeno_window),
                  max_samples=None if max_samples is None else int(max_samples),
                  progress=progress)
    out = None
    if engine == "auto" and cache.n <= EXACT_MAX_STATES:
        from .segments import run_auto
        out = run_auto(system, cache, resets, t0, t1, x0, mask0, t_eval, method=method,
                       rtol=rtol, atol=atol, window=window, n_signals=n_signals,
                       max_steps=max_steps, common=common, schedule=(sched_t, sched_b, mask0))
        t_imp = out.extra.pop("import_seconds", 0.0)   # scipy's integrators: loading
        load_seconds += t_imp
        t_wall += t_imp
    elif engine == "exact":
        from .exact import run_exact
        try:
            out = run_exact(system, cache, resets, t0, t1, x0, mask0, sched_t, sched_b, t_eval,
                            atol=atol, window=window, n_signals=n_signals, **common)
        except NotAffineError as err:
            if engine == "exact":
                from ._common import EngineOutput
                z0, zi = np.zeros(0), np.zeros(0, dtype=np.int64)
                out = EngineOutput("exact", z0, np.zeros((cache.N, 0)), zi, [], z0, zi, zi, zi, zi,
                                   z0, zi, zi, np.zeros((0, cache.N)), np.zeros((0, cache.N)),
                                   status=-1, message=f"exact engine not applicable: {err}")
    if out is None:
        t_load = time.perf_counter()
        from .stiff import run_stiff           # scipy's integrators: loading, not solving
        t_imp = time.perf_counter() - t_load
        load_seconds += t_imp
        t_wall += t_imp
        out = run_stiff(system, cache, resets, t0, t1, x0, mask0, sched_t, sched_b, t_eval,
                        method=method, rtol=rtol, atol=atol, window=window,
                        n_signals=n_signals, max_steps=max_steps, **common)
        t_imp = out.extra.pop("import_seconds", 0.0)   # the EXPRB kernel: loading
        load_seconds += t_imp
        t_wall += t_imp
    res = _assemble(out, cache, time.perf_counter() - t_wall, cache.n_switches, window,
                    n_signals)
    return dataclasses.replace(res, load_seconds=load_seconds)
