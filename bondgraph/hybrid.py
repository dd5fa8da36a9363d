"""Simulate a switched model: :class:`~bondgraph.switching.SwitchedModel` -> solvers.

The solver sees only arrays and callables (a ``solvers.HybridSystem``); modes
are derived when the solver first reaches them. Energy lost in state jumps is
booked per transition in the ledger's ``jumps``.

Examples
--------
A current source into an inductor, freewheeling through a diode (exact engine):

>>> from bondgraph.model import Model
>>> m = Model("rd"); m.parameters(E=1.0, R=1.0, L=1e-3, Vf=0.0, Rd=0.01, f=1e3, D=0.5)
>>> _ = m.Se("E", "E"); _ = m.junction1("loop", switch="S"); _ = m.R("R", "R")
>>> _ = m.I("L", "L"); _ = m.switch("S", "pwm", frequency="f", duty="D")
>>> m.bonds("E -> loop", "loop -> R", "loop -> L")
>>> res = simulate_switched(m.spec(), 0.01)
>>> res.stats["engine"], res.ledger.relative_residual() < 1e-9
('exact', True)
"""
from __future__ import annotations

import time
import warnings
from typing import Mapping

import numpy as np

import solvers

from .energy import ledger_from_samples
from .errors import ModelError
from .model import numeric_values, structure_key
from .results import SimResult
from .runtime import SwitchedRuntime

__all__ = ["simulate_switched", "hybrid_system", "switched_model", "switched_runtime",
           "JumpWarning"]

_MODELS: dict = {}                         # structure key -> SwitchedModel (symbolic)
_RUNTIMES: dict[str, SwitchedRuntime] = {}  # structure key -> numeric runtime


class JumpWarning(UserWarning):
    """A mode change forced a storage's state to jump; its energy was booked as lost."""


def switched_model(spec):
    """The symbolic switched model of ``spec``, cached by structure (modes stay derived)."""
    from .switching import SwitchedModel      # sympy: only when something is derived
    key = structure_key(spec)
    sm = _MODELS.get(key)
    if sm is None:
        sm = _MODELS[key] = SwitchedModel(spec)
        _RUNTIMES.setdefault(key, sm.runtime)
        sm.runtime.save()
    return sm


def switched_runtime(spec) -> SwitchedRuntime:
    """The numeric runtime of ``spec``: from memory, else from the disk cache (no sympy
    imported), else from the symbolic model. Modes not cached are derived on demand."""
    key = structure_key(spec)
    rt = _RUNTIMES.get(key)
    if rt is None:
        rt = SwitchedRuntime.load(key, derive=lambda k: switched_model(spec)._symbolic(k))
        if rt is None:
            rt = switched_model(spec).runtime
        _RUNTIMES[key] = rt
    return rt


def hybrid_system(sm, p: np.ndarray, where=None) -> solvers.HybridSystem:
    """The solver-facing system of ``sm`` (a runtime or a ``SwitchedModel``) at ``p``.

    ``where`` maps switch names to the :class:`~bondgraph.errors.Source` named in errors.
    """
    sm = getattr(sm, "runtime", sm)
    n, m = sm.n, len(sm.ledger)
    N = n + m
    u0 = sm.inputs(0.0, p)
    u_at = (lambda t: sm.inputs(t, p)) if sm.time_varying else (lambda t: u0)

    def mode(key):
        mf = sm.mode(key)
        guards = []
        for i, direction, fun, grad, d, name in mf.guards:
            c = None if grad is None else np.asarray(grad(u0, p), float).reshape(n)
            guards.append(solvers.Guard(
                i, (lambda t, x, fun=fun: float(fun(t, x[:n], u_at(t), p))), direction,
                c=c, d=0.0 if d is None else float(d(u0, p)), name=name))
        return solvers.Mode(
            key,
            lambda t, x, f=mf.rhs: np.asarray(f(t, x[:n], u_at(t), p), float).ravel(),
            lambda t, x, f=mf.jac: np.asarray(f(t, x[:n], u_at(t), p), float).reshape(N, N),
            tuple(guards),
            affine=None if mf.affine is None else _affine(mf, u0, p, n),
            quadratic=None if mf.quadratic is None else mf.quadratic(u0, p))

    def reset(old, new, t, x):
        mf = sm.mode(new)
        return x if mf.reset is None else mf.reset(x, u_at(t), p, t)

    def reset_affine(old, new):
        mf = sm.mode(new)
        if mf.reset is None:
            return None
        if mf.reset_affine is None:
            raise ModelError(f"the state reset entering mode {sm.describe(new)} is not affine")
        R, r = mf.reset_affine(u0, p)
        RR, rr = np.eye(N), np.zeros(N)
        RR[:n, :n], rr[:n] = R, r
        return RR, rr

    return solvers.HybridSystem(n_states=N, n_dynamic=n, controlled=list(sm.controlled),
                                mode=mode, schedule=sm.schedule(p, where), reset=reset,
                                reset_affine=reset_affine,
                                switch_names=list(sm.switch_names))


def _affine(mf, u, p, n):
    A, b = mf.affine(u, p)
    return np.asarray(A, float).reshape(n, n), np.asarray(b, float).reshape(n)


def simulate_switched(spec, t_end: float, *, overrides: Mapping[str, float] | None = None,
                      window=None, solver: str = "auto", method: str = "Radau",
                      rtol: float = 1e-9, atol: float = 1e-11, n_samples: int | None = None,
                      max_step: float = np.inf) -> SimResult:
    """Simulate a model with switches from its initial values over ``[0, t_end]``.

    Parameters
    ----------
    solver : ``"auto"``, ``"exact"`` (piecewise-affine, matrix exponential) or ``"stiff"``
    n_samples : evenly spaced output samples; default every interval end and event

    Returns
    -------
    SimResult
        Signals are evaluated in the mode in force at each sample; ``stats`` adds
        ``n_mode_switches``, ``n_events_located`` and ``n_modes_derived``.
    """
    t_compile = time.perf_counter()
    sm = switched_runtime(spec)
    p = sm.parameter_vector({**numeric_values(spec), **(overrides or {})})
    system = hybrid_system(sm, p, {w.name: w.source for w in spec.switches})
    x0 = sm.initial_state(p)
    compile_seconds = time.perf_counter() - t_compile
    derived_before = sum(mf.derive_seconds for mf in sm._modes.values())
    t_eval = None
    if n_samples is not None:
        t_eval = np.linspace(0.0, float(t_end), int(n_samples))
        if window is not None:
            t_eval = np.union1d(t_eval, np.clip(np.asarray(window, float), 0.0, t_end))
    out = solvers.simulate_hybrid(system, (0.0, float(t_end)), x0, engine=solver,
                                  method=method, rtol=rtol, atol=atol, max_step=max_step,
                                  t_eval=t_eval)
    derive_seconds = sum(mf.derive_seconds for mf in sm._modes.values()) - derived_before
    t, X = out.t, out.x
    if window is not None and t_eval is None:
        t, X, mode_index = _add_window_samples(sm, system, out, window)
    else:
        mode_index = out.mode_index
    signals = {name: X[i] for i, name in enumerate(sm.state_names)}
    signals.update({f"E[{el}]": X[sm.n + k] for k, (el, _) in enumerate(sm.ledger)})
    signals.update(_observe(sm, out.modes, mode_index, t, X, p))
    jumps = _jump_energy(sm, out.resets, t, p)
    total = sum(float(v[-1]) for v in jumps.values())
    if jumps and abs(total) > 1e-12 * max(1.0, float(np.max(np.abs(X[:sm.n])))):
        warnings.warn(f"{len(out.resets)} state jump(s) at mode changes removed "
                      f"{total:.6g} J of stored energy (booked under ledger 'jumps')",
                      JumpWarning, stacklevel=2)
    integrals = {el: (kind, signals[f"E[{el}]"]) for el, kind in sm.ledger}
    nan = np.full(t.shape, np.nan)     # a failed run may stop before any sample is observed
    stored = {name: signals.get(f"{name}.E", nan) for name in sm.storage_names}

    def ledger_fn(w=None):
        return ledger_from_samples(t, integrals, stored, w, jumps)

    stats = {"engine": out.engine, "steps": int(out.nsteps), "nfev": int(out.nfev),
             "njev": int(out.njev), "n_mode_switches": int(out.n_mode_switches),
             "n_events_located": int(out.n_events_located),
             "n_modes_derived": int(sm.modes_derived), "n_resets": len(out.resets),
             "modes": [{"mode": sm.describe(k), "affine": sm.mode(k).affine is not None,
                        "from_cache": sm.mode(k).from_cache} for k in out.modes],
             "compile_seconds": compile_seconds + derive_seconds,
             "solve_seconds": float(out.solve_seconds)}
    return SimResult(t, signals, ledger_fn(), stats, bool(out.success), int(out.status),
                     str(out.message), np.asarray(mode_index), ledger_fn, spec.efficiency)


def _add_window_samples(sm, system, out, window):
    """Insert samples at the window ends (interpolated within the mode in force)."""
    t, X, mi = out.t, out.x, out.mode_index
    for tw in window:
        k = int(np.searchsorted(t, tw, side="right"))
        if 0 < k <= t.size and t[k - 1] == tw:
            continue
        k = min(max(k, 1), t.size - 1)
        # exact: both neighbours are in one mode inside an interval; integrate from the left
        key = out.modes[mi[k - 1]]
        mode = system.mode(key)
        from scipy.integrate import solve_ivp
        sol = solve_ivp(mode.rhs, (t[k - 1], tw), X[:, k - 1], method="Radau",
                        jac=mode.jac, rtol=1e-12, atol=1e-14)
        t = np.insert(t, k, tw)
        X = np.insert(X, k, sol.y[:, -1], axis=1)
        mi = np.insert(mi, k, mi[k - 1])
    return t, X, mi


def _observe(sm, modes, mode_index, t, X, p):
    n = sm.n
    out = {}
    for k, key in enumerate(modes):
        sel = np.nonzero(mode_index == k)[0]
        if sel.size == 0:
            continue
        mf = sm.mode(key)
        U = sm.input_samples(t[sel], p)
        vals = mf.observed(t[sel], X[:n, sel], U, p)
        whole = sel.size == t.size
        for name, v in zip(mf.observed_names, vals):
            v = np.broadcast_to(np.asarray(v, float), sel.shape)
            if whole:
                out[name] = np.array(v)
                continue
            if name not in out:
                out[name] = np.full(t.shape, np.nan)
            out[name][sel] = v
    return out


def _jump_energy(sm, resets, t, p) -> dict:
    """Cumulative stored energy removed by resets, per transition label."""
    if len(resets) == 0:
        return {}
    H = sm.mode(resets[0].new_key).energy
    n = sm.n
    acc = {}
    for rec in resets:
        lost = float(H(rec.x_before[:n], p) - H(rec.x_after[:n], p))
        changed = [name for name, a, b in zip(sm.switch_names, rec.old_key, rec.new_key)
                   if a != b]
        label = "jump[" + ",".join(changed) + "]"
        acc.setdefault(label, np.zeros(t.shape))
        acc[label][t >= rec.t] += lost
    return acc
