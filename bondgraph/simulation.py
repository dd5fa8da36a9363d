"""Simulate a model: one pipeline for every model.

A model without switches is a switched model with one mode. :func:`simulate`
compiles the structure once (:class:`~bondgraph.compiler.Compiler`), takes the
run's numbers from the spec and ``overrides``, validates them
(:func:`~bondgraph.validate.validate`), runs the solvers on the numeric runtime
and assembles a :class:`~bondgraph.results.SimResult`: samples on request,
exact window statistics of every signal, the energy ledger and the events.

Examples
--------
>>> from bondgraph.model import Model
>>> m = Model("rc"); m.parameters(E=1.0, R=1.0, C=1.0)
>>> _ = m.Se("E", "E"); _ = m.R("R", "R"); _ = m.C("C", "C"); _ = m.junction1("j")
>>> m.bonds("E -> j", "j -> R", "j -> C")
>>> res = simulate(m.spec(), t_end=1.0)
>>> round(float(res["C.e"][-1]), 12)                   # 1 - exp(-1)
0.632120558829
>>> round(res.mean("C.e"), 12)                         # exp(-1): the exact window mean
0.367879441171
>>> abs(res.ledger.residual) < 1e-12
True
"""
from __future__ import annotations

import dataclasses
import warnings
from typing import Mapping

import numpy as np

import solvers

from .compiler import default_compiler
from .energy import Ledger
from .errors import ModelError
from .limits import OPTION, BudgetError, Limits, check_run, predicted_intervals
from .model import ModelSpec, numeric_values
from .results import SimResult, WindowSummary
from .validate import validate

__all__ = ["simulate", "JumpWarning", "DEFAULT_SAMPLES"]

DEFAULT_SAMPLES = 2001


class SampleWarning(UserWarning):
    """The samples were thinned to stay within the run's output budget."""


class JumpWarning(UserWarning):
    """A mode change forced a storage's state to jump; its energy was booked as lost."""


def _pair(i, j, n1):
    """Index of ``y_i y_j`` (``i <= j``) in ``vech(y y^T)``, row by row."""
    return i * n1 - i * (i - 1) // 2 + (j - i)


class _Run:
    """One run's numbers on a runtime: the solver-facing system, the signals, and what is
    needed to evaluate them (also for re-runs over other windows)."""

    def __init__(self, spec, runtime, p, signals, limits=None):
        self.spec, self.rt, self.p = spec, runtime, p
        self.limits = limits or Limits()
        rt = runtime
        self.n, self.m = rt.n, len(rt.ledger)
        self.u0 = rt.inputs(0.0, p)
        self.where = {e.name: e.source for e in spec.elements}
        self.energy_names = tuple(f"E[{el}]" for el, _ in rt.ledger)
        known = rt.state_names + rt.signal_names
        if signals is None:
            chosen = list(known)
        else:
            chosen = list(dict.fromkeys(signals))
            bad = [s for s in chosen if s not in known and s not in self.energy_names]
            if bad:
                raise ModelError(f"--signals: no signal {', '.join(map(repr, bad))} (signals "
                                 "are states, '<element>.e|f|p|E', '<bond>.e|f'; see "
                                 "'bg equations --format json')", source=spec.source_of(None))
        eff = spec.efficiency
        self.stat_names = [s for s in chosen if s in known]
        if eff is not None and eff.through and f"{eff.through}.p" not in self.stat_names:
            self.stat_names.append(f"{eff.through}.p")
        self.sample_names = chosen if signals is not None else \
            list(known) + list(self.energy_names)
        self._state_index = {s: i for i, s in enumerate(rt.state_names)}
        self._obs_index = {s: i for i, s in enumerate(rt.signal_names)}
        self._energy_index = {s: i for i, s in enumerate(self.energy_names)}
        self._plans: dict = {}
        self._tapes: dict = {}
        self.want_compiled = False           # tapes for the stiff engine's EXPRB method
        self.checked: set = set()
        self.system = self._system()

    def mode_view(self, key):
        """The mode functions of an engine key (``observed``, ``energy``, ``affine``...)."""
        return self.rt.mode(key)

    def describe(self, key) -> str:
        return self.rt.describe(key)

    # -- the solver-facing system --------------------------------------------------
    def _system(self) -> solvers.HybridSystem:
        rt, p, n, m = self.rt, self.p, self.n, self.m
        N = n + m
        u0 = self.u0
        u_at = (lambda t: rt.inputs(t, p)) if rt.time_varying else (lambda t: u0)

        def mode(key):
            if key not in self.checked and len(self.checked) >= self.limits.max_modes:
                raise BudgetError(f"the run reached more than {self.limits.max_modes} modes "
                                  f"(the next: {rt.describe(key)}): raise "
                                  f"{OPTION['max_modes']}")
            mf = rt.mode(key)
            if key not in self.checked:
                rt.check_mode(mf, u0, p, self.where)
                self.checked.add(key)
            guards = []
            for i, direction, fun, grad, d, name in mf.guards:
                c = None if grad is None else np.asarray(grad(u0, p), float).reshape(n)
                guards.append(solvers.Guard(
                    i, (lambda t, x, fun=fun: float(fun(t, x[:n], u_at(t), p))), direction,
                    c=c, d=0.0 if d is None else float(d(u0, p)), name=name))
            affine = None
            if mf.affine is not None:
                A, b = mf.affine(u0, p)
                affine = (np.asarray(A, float).reshape(n, n), np.asarray(b, float).reshape(n))
            return solvers.Mode(
                key,
                lambda t, x, f=mf.rhs: np.asarray(f(t, x[:n], u_at(t), p), float).ravel(),
                lambda t, x, f=mf.jac: np.asarray(f(t, x[:n], u_at(t), p), float).reshape(N, N),
                tuple(guards), affine=affine,
                quadratic=None if mf.quadratic is None else mf.quadratic(u0, p),
                forms=self._forms(mf) if affine is not None else None,
                observe=lambda t, X, mf=mf: self.evaluate(mf, t, X, self.stat_names),
                tapes=(lambda key=key, mf=mf: self._compiled(key, mf)) if self.want_compiled
                else None)

        def reset(old, new, t, x):
            mf = rt.mode(new)
            return x if mf.reset is None else mf.reset(x, u_at(t), p, t)

        def reset_affine(old, new):
            mf = rt.mode(new)
            if mf.reset is None:
                return None
            if mf.reset_affine is None:
                raise ModelError(f"the state reset entering mode {rt.describe(new)} is not "
                                 "affine")
            R, r = mf.reset_affine(u0, p)
            RR, rr = np.eye(N), np.zeros(N)
            RR[:n, :n], rr[:n] = R, r
            return RR, rr

        from .runtime import schedule_of
        return solvers.HybridSystem(n_states=N, n_dynamic=n, controlled=list(rt.controlled),
                                    mode=mode, schedule=schedule_of(rt.switch_settings(p)),
                                    reset=reset, reset_affine=reset_affine,
                                    switch_names=list(rt.switch_names),
                                    n_signals=len(self.stat_names))

    def _compiled(self, key, mf):
        """The mode's tapes (:func:`bondgraph.tape.compiled_mode`), or None when its
        equations are outside the tape grammar (Radau integrates it then), its inputs vary
        in time, or its source is not at hand."""
        if key in self._tapes:
            return self._tapes[key]
        from .tape import TapeError, compiled_mode
        cm = None
        source = None if self.rt.time_varying else self.rt.mode_source(key)
        if source is not None:
            signals = [("x", self._state_index[s]) if s in self._state_index
                       else ("obs", self._obs_index[s]) for s in self.stat_names]
            try:
                cm = compiled_mode(source, n=self.n, u=self.u0, p=self.p,
                                   guard_affine=[g[3] is not None for g in mf.guards],
                                   signals=signals,
                                   balance=[1.0 if kind == "supplied" else -1.0
                                            for _, kind in self.rt.ledger])
            except TapeError:
                cm = None
        self._tapes[key] = cm
        return cm

    def _forms(self, mf):
        """The statistics' signals in mode ``mf`` as rows over ``vech(y y^T)``, or None if
        one of them is not a quadratic form of the state there."""
        n1 = self.n + 1
        nw = n1 * (n1 + 1) // 2
        rows = np.zeros((len(self.stat_names), nw))
        have = {j: r for r, j in enumerate(mf.form_index)}
        F = mf.forms(self.u0, self.p) if mf.forms is not None else None
        for k, name in enumerate(self.stat_names):
            if name in self._state_index:
                rows[k, _pair(self._state_index[name], self.n, n1)] = 1.0
                continue
            r = have.get(self._obs_index[name])
            if r is None:
                return None
            rows[k] = F[r]
        return rows

    def _plan(self, names):
        """Where each of ``names`` comes from: rows of the full state, and (row, index)
        pairs of the observed signals (cached per list of names)."""
        key = tuple(names)
        plan = self._plans.get(key)
        if plan is None:
            from_x, from_obs = [], []
            for k, name in enumerate(key):
                if name in self._state_index:
                    from_x.append((k, self._state_index[name]))
                elif name in self._obs_index:
                    from_obs.append((k, self._obs_index[name]))
                else:
                    from_x.append((k, self.n + self._energy_index[name]))
            plan = self._plans[key] = (np.array([a for a, _ in from_x], dtype=np.intp),
                                       np.array([b for _, b in from_x], dtype=np.intp),
                                       from_obs)
        return plan

    def evaluate(self, mf, t, X, names) -> np.ndarray:
        """``names`` (states, observed signals, energy integrals) at times ``t`` and full
        states ``X`` (columns), all in mode ``mf``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        X = np.asarray(X, dtype=float).reshape(self.n + self.m, t.size)
        rows_x, idx_x, from_obs = self._plan(names)
        out = np.empty((len(names), t.size))
        out[rows_x] = X[idx_x]
        if from_obs:
            with np.errstate(all="ignore"):
                vals = mf.observed(t, X[:self.n], self.rt.input_samples(t, self.p), self.p)
            for k, j in from_obs:
                out[k] = vals[j]                            # a constant broadcasts
        return out

    def storage_energies(self, key, t, x) -> dict[str, float]:
        names = [f"{s}.E" for s in self.rt.storage_names]
        vals = self.evaluate(self.mode_view(key), [t], x, names)[:, 0]
        return dict(zip(self.rt.storage_names, vals.tolist()))

    def ledger(self, t0, x0, key0, t1, x1, key1, resets, include_end) -> Ledger:
        """The ledger between two states: integrals from the energy columns, storage from
        the energies in the modes the states were reached in, jumps from ``resets``
        (those at ``t0 <= t < t1``, and at ``t1`` too with ``include_end``)."""
        n = self.n
        sup, dis = {}, {}
        for k, (el, kind) in enumerate(self.rt.ledger):
            (sup if kind == "supplied" else dis)[el] = float(x1[n + k] - x0[n + k])
        e0 = self.storage_energies(key0, t0, x0)
        e1 = self.storage_energies(key1, t1, x1)
        stored = {k: e1[k] - e0[k] for k in e0}
        return Ledger(float(t0), float(t1), sup, dis, stored,
                      self.jumps(resets, t0, t1, include_end))

    def jumps(self, resets, t0, t1, include_end) -> dict[str, float]:
        """Stored energy removed by the resets in the window, per transition label."""
        acc: dict[str, float] = {}
        for rec in resets:
            if not (t0 <= rec.t < t1 or (include_end and rec.t == t1)):
                continue
            H = self.mode_view(rec.new_key).energy
            u = self.rt.inputs(rec.t, self.p)
            lost = float(H(rec.x_before[:self.n], u, self.p) - H(rec.x_after[:self.n], u, self.p))
            changed = [name for name, a, b in zip(self.rt.switch_names, rec.old_key,
                                                  rec.new_key) if a != b]
            label = "jump[" + ",".join(changed) + "]"
            acc[label] = acc.get(label, 0.0) + lost
        return acc

    # -- one engine run ------------------------------------------------------------------
    def solve(self, t_span, x0, key0=None, *, t_eval=None, window=None, engine="auto",
              method="auto", rtol=1e-9, atol=1e-11, max_step=np.inf, progress=None):
        lim = self.limits
        self.want_compiled = method in ("auto", "EXPRB")
        out = solvers.simulate_hybrid(self.system, t_span, x0, key0, engine=engine,
                                      method=method, rtol=rtol, atol=atol, max_step=max_step,
                                      t_eval=t_eval, window=window, max_events=lim.max_events,
                                      max_steps=lim.max_steps, max_samples=lim.max_samples,
                                      progress=progress)
        for name in ("max_events", "max_steps"):
            if not out.success and out.message.startswith(f"{name}="):
                out = dataclasses.replace(out, message=f"{out.message} (the run's budget: "
                                          f"raise {OPTION[name]})")
        return out

    def window_summary(self, out, window, t_end) -> WindowSummary | None:
        """Statistics and ledger of ``window`` from an engine result (None if it failed)."""
        if out.window_stats is None or out.window_states is None:
            return None
        ws = out.window_stats
        x0, m0, x1, m1 = out.window_states
        dt = window[1] - window[0]
        names = self.stat_names
        with np.errstate(all="ignore"):
            rms = np.sqrt(np.maximum(ws.integral_sq, 0.0) / dt)
        led = self.ledger(window[0], x0, out.modes[m0], window[1], x1, out.modes[m1],
                          out.resets, include_end=False)
        return WindowSummary(window=(float(window[0]), float(window[1])),
                             mean=dict(zip(names, (ws.integral / dt).tolist())),
                             rms=dict(zip(names, rms.tolist())),
                             min=dict(zip(names, ws.min.tolist())),
                             max=dict(zip(names, ws.max.tolist())),
                             t_min=dict(zip(names, ws.t_min.tolist())),
                             t_max=dict(zip(names, ws.t_max.tolist())),
                             error=dict(zip(names, (ws.error / dt).tolist())), ledger=led,
                             integral=dict(zip(names, ws.integral.tolist())))


def _sample_count(t0, t_end, samples, dt):
    """How many samples a grid will have (None for event sampling), before it exists."""
    if dt is not None:
        dt = float(dt)
        if not (np.isfinite(dt) and dt > 0):
            raise ModelError(f"--dt {dt:g}: the sample step must be finite and > 0")
        return float(np.floor((t_end - t0) / dt * (1 + 1e-12))) + 2
    if samples == "events":
        return None
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        raise ModelError(f"--samples {samples!r}: expected an integer >= 2 or 'events'")
    return int(samples)


def _sample_times(t0, t_end, samples, dt):
    if dt is not None:
        dt = float(dt)
        k = int(np.floor((t_end - t0) / dt * (1 + 1e-12)))
        t = t0 + dt * np.arange(k + 1)
        return t if t[-1] == t_end else np.append(t, t_end)
    if samples == "events":
        return None
    return np.linspace(t0, t_end, int(samples))


def simulate(spec: ModelSpec, t_end: float, *, overrides: Mapping[str, float] | None = None,
             window=None, samples=DEFAULT_SAMPLES, dt: float | None = None, signals=None,
             solver: str = "auto", method: str = "auto", rtol: float = 1e-9,
             atol: float = 1e-11, max_step: float = np.inf, compiler=None,
             limits: Limits | None = None, progress=None,
             initial: Mapping[str, float] | None = None, averaged: bool = False) -> SimResult:
    """Simulate ``spec`` from its initial values over ``[0, t_end]``.

    Parameters
    ----------
    spec : ModelSpec
    t_end : float
    overrides : parameter values replacing the model's, optional
    window : (t0, t1), optional
        Window of the statistics, the ledger and the efficiency in the summary (default
        the whole run). Any other window is available afterwards
        (:meth:`SimResult.mean` and friends), at the cost of a re-run over it.
    samples : int or "events"
        Output samples: an even grid of ``samples`` points, or ``"events"``: every
        interval end and mode change (pre- and post-event samples, tagged in
        ``SimResult.side``). Values are exact, in the mode in force.
    dt : float, optional
        A fixed sample step instead (``t_end`` is always a sample).
    signals : sequence of str, optional
        Limit what is evaluated and sampled (default every state, signal and energy
        integral).
    solver : ``"auto"``, ``"exact"`` or ``"stiff"``
        ``auto`` runs the exact piecewise-affine engine when every mode reached is affine.
    method, rtol, atol, max_step : the stiff engine's integrator and tolerances
        (``"auto"``, the default, and ``"EXPRB"``: compiled exponential Rosenbrock
        segments for the modes whose equations have tapes, :mod:`solvers.nonlinear`,
        Radau for the others; or ``"Radau"``, ``"BDF"``, ``"LSODA"`` throughout)
    limits : Limits, optional
        The run's budget (:class:`bondgraph.limits.Limits`): a schedule or sample grid
        beyond it is refused before anything is allocated (:class:`BudgetError`); too
        many events, stiff steps or modes stop the run (``success`` False, the message
        names the limit). Event sampling beyond ``max_samples`` is thinned to an even
        grid of ``max_samples`` points, with a warning; the statistics stay exact.
    progress : callable, optional
        ``progress(t)``, called now and then with the time reached.
    initial : mapping, optional
        Start from these state values instead of the model's: state name (``p_Lm``,
        ``theta_k``) or storage name (``Lm``) -> value; the other states keep theirs.
    averaged : bool
        Run the state-space averaged model instead (:mod:`bondgraph.averaged`): the
        PWM switches' phases weighted by their duty, no ripple; signals and statistics
        are period averages, and the ledger is the averaged model's own.

    Returns
    -------
    SimResult

    Raises
    ------
    ModelError
        For bad input (unknown parameter, non-finite value, bad schedule or window...),
        naming the parameter or element, before anything is integrated.
    """
    if solver not in ("auto", "exact", "stiff"):
        raise ModelError(f"solver must be 'auto', 'exact' or 'stiff', not {solver!r}")
    compiled = (compiler or default_compiler()).compile(spec)
    rt = compiled.runtime
    values = {**numeric_values(spec), **dict(overrides or {})}
    if overrides:
        spec.with_parameters(overrides)              # names and types, located errors
    p = rt.parameter_vector(values)
    x0 = with_initial(rt, rt.initial_state(p), initial)
    t_end = float(t_end)
    validate(spec, dict(zip(rt.parameter_names, p.tolist())), switches=rt.switch_settings(p),
             initial=x0[:rt.n], state_names=rt.state_names, t_end=t_end, window=window)
    win = (0.0, t_end) if window is None else (float(window[0]), float(window[1]))
    limits = limits or Limits()
    settings = rt.switch_settings(p)
    n_samples = _sample_count(0.0, t_end, samples, dt)
    check_run(limits, [] if averaged else settings, t_end=t_end, n_samples=n_samples)
    if averaged:
        from .averaged import AveragedRun
        run = AveragedRun(spec, rt, p, signals, limits)
    else:
        run = _Run(spec, rt, p, signals, limits)
    t_eval = _sample_times(0.0, t_end, samples, dt)
    derived0, loaded0 = rt.n_derived, rt.n_loaded
    thin = t_eval is None and not averaged and \
        2 * predicted_intervals(settings, t_end) > limits.max_samples
    if thin:
        t_eval = _thinned(t_end, limits)
    opts = dict(window=win, engine=solver, method=method, rtol=rtol, atol=atol,
                max_step=max_step, progress=progress)
    try:
        out = run.solve((0.0, t_end), x0, t_eval=t_eval, **opts)
    except solvers.SampleBudgetError:
        thin, t_eval = True, _thinned(t_end, limits)
        out = run.solve((0.0, t_end), x0, t_eval=t_eval, **opts)
    if solver == "exact" and not out.success and averaged and \
            out.message.startswith("exact engine not applicable"):
        raise ModelError("solver 'exact' (--solver exact) needs every mode to be affine: the "
                         "averaged model is not, where a diode conducts discontinuously "
                         f"({out.message.split(': ', 1)[1]}); use solver 'auto' or 'stiff'",
                         source=spec.source_of(None))
    if solver == "exact" and not out.success and \
            out.message.startswith("exact engine not applicable"):
        raise ModelError(f"solver 'exact' (--solver exact) needs every mode to be affine: "
                         f"{out.message.split(': ', 1)[1]}; the model has a nonlinear law "
                         "or modulus, so use solver 'auto' or 'stiff'",
                         source=spec.source_of(None))
    return _result(run, out, win, t_end, t_eval is None and not thin, compiled.compile_seconds,
                   rt.n_derived - derived0, rt.n_loaded - loaded0,
                   dict(solver=solver, method=method, rtol=rtol, atol=atol, max_step=max_step))


def state_index(rt, name: str) -> int:
    """Index of a state named by itself (``q_Cuc``, ``theta_k``) or by its storage
    (``Cuc``); a :class:`ModelError` naming the known ones otherwise."""
    names = list(rt.state_names)
    if name in names:
        return names.index(name)
    for prefix in ("p_", "q_"):
        if prefix + name in names:
            return names.index(prefix + name)
    raise ModelError(f"'{name}' is not a state of the model (its states: "
                     f"{', '.join(names)}; a storage in derivative causality has none)")


def with_initial(rt, x0, initial) -> np.ndarray:
    """``x0`` with the states ``initial`` names set (see :func:`simulate`)."""
    if not initial:
        return x0
    x0 = np.array(x0, dtype=float)
    for name, value in initial.items():
        v = float(value)
        if not np.isfinite(v):
            raise ModelError(f"initial value of '{name}' is not finite ({v!r})")
        x0[state_index(rt, str(name))] = v
    return x0


def _thinned(t_end, limits):
    warnings.warn(f"sampling every event would take more than {limits.max_samples} samples: "
                  f"sampled on an even grid of {limits.max_samples} points instead (the "
                  f"statistics are exact; raise {OPTION['max_samples']} for every event)",
                  SampleWarning, stacklevel=3)
    return np.linspace(0.0, t_end, limits.max_samples)


def _result(run, out, win, t_end, events_sampling, compile_seconds, n_derived, n_loaded,
            options) -> SimResult:
    rt = run.rt
    t = out.t
    side = np.zeros(t.size, dtype=np.int8)
    if events_sampling and t.size > 1:
        same = t[1:] == t[:-1]
        side[:-1][same], side[1:][same] = -1, 1
    signals = {}
    if t.size:
        for k, key in enumerate(out.modes):
            sel = np.nonzero(out.mode_index == k)[0]
            if sel.size == 0:
                continue
            vals = run.evaluate(run.mode_view(key), t[sel], out.x[:, sel], run.sample_names)
            for name, v in zip(run.sample_names, vals):
                signals.setdefault(name, np.full(t.shape, np.nan))[sel] = v
    success, status, message = bool(out.success), int(out.status), str(out.message)
    summary = run.window_summary(out, win, t_end) if success else None
    final = {}
    ledger = None
    if out.x_final is not None and out.mode_final is not None and out.mode_final >= 0:
        key_f = out.modes[out.mode_final]
        vals = run.evaluate(run.mode_view(key_f), [out.t_final], out.x_final, run.sample_names)
        final = dict(zip(run.sample_names, vals[:, 0].tolist()))
        if success and summary is not None and win == (0.0, t_end):
            ledger = summary.ledger
        elif success and t.size:
            x_start = out.x[:, 0] if t[0] == 0.0 else None
            if x_start is not None:
                ledger = run.ledger(0.0, x_start, out.modes[out.mode_index[0]], out.t_final,
                                    out.x_final, key_f, out.resets, include_end=True)
    if success:
        bad = _non_finite(final, summary, ledger)
        if bad:
            success, status = False, -1
            message = (f"non-finite result: {', '.join(bad[:5])}"
                       f"{' ...' if len(bad) > 5 else ''} (mode at the end: "
                       f"{run.describe(out.modes[out.mode_final])}, t={out.t_final:.17g})")
    if ledger is not None:
        total = sum(ledger.jumps.values())
        scale = max(1.0, float(np.max(np.abs(out.x_final[:rt.n]))) if rt.n else 1.0)
        if ledger.jumps and abs(total) > 1e-12 * scale:
            warnings.warn(f"{len(out.resets)} state jump(s) at mode changes removed "
                          f"{total:.6g} J of stored energy (booked under ledger 'jumps')",
                          JumpWarning, stacklevel=3)
    stats = {"engine": out.engine, "steps": int(out.nsteps), "nfev": int(out.nfev),
             "njev": int(out.njev), "n_mode_switches": int(out.n_mode_switches),
             "n_events_located": int(out.n_events_located), "n_modes": len(out.modes),
             "n_modes_derived": int(n_derived), "n_modes_loaded": int(n_loaded),
             "n_resets": len(out.resets),
             "segments_compiled": int(out.segments_compiled),
             "modes": [{"mode": run.describe(k), "affine": run.mode_view(k).affine is not None,
                        "from_cache": run.mode_view(k).from_cache} for k in out.modes],
             "compile_seconds": compile_seconds + out.derive_seconds,
             "load_seconds": float(out.load_seconds),
             "solve_seconds": float(out.solve_seconds)}
    return SimResult(t=t, signals=signals, side=side, mode_index=np.asarray(out.mode_index),
                     modes=list(out.modes), ledger=ledger, stats=stats, success=success,
                     status=status, message=message, window_summary=summary, final=final,
                     events=out.events, resets=out.resets, efficiency_spec=run.spec.efficiency,
                     run=run, options=options, t_end=t_end, states=out.x)


def _non_finite(final, summary, ledger) -> list[str]:
    bad = [f"final {k}" for k, v in final.items() if not np.isfinite(v)]
    if summary is not None:
        for what in ("mean", "min", "max"):
            bad += [f"{what} {k}" for k, v in getattr(summary, what).items()
                    if not np.isfinite(v)]
        bad += [f"rms {k}" for k, v in summary.rms.items() if np.isinf(v)]
    if ledger is not None:
        for part in (ledger.supplied, ledger.dissipated, ledger.stored, ledger.jumps):
            bad += [f"energy {k}" for k, v in part.items() if not np.isfinite(v)]
    return bad
