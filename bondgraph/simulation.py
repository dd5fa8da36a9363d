"""Compile a model once per structure and simulate it.

:func:`compile_model` caches derived equations and generated code by the
model's *structure* (everything but the numeric parameter values), so a
sweep over parameter values derives once. :func:`simulate` integrates with
the solvers in :mod:`solvers` and returns a :class:`~bondgraph.results.SimResult`
with the energy ledger.

Examples
--------
>>> from bondgraph.model import Model
>>> m = Model("rc"); m.parameters(E=1.0, R=1.0, C=1.0)
>>> _ = m.Se("E", "E"); _ = m.R("R", "R"); _ = m.C("C", "C"); _ = m.junction1("j")
>>> m.bonds("E -> j", "j -> R", "j -> C")
>>> res = simulate(m.spec(), t_end=1.0)
>>> round(float(res["C.e"][-1]), 6)  # 1 - exp(-1)
0.632121
>>> abs(res.ledger.residual) < 1e-8
True
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Mapping

import numpy as np

import solvers

from .codegen import ModeCode, generate
from .energy import ledger_from_samples
from .equations import ModeEquations, derive
from .graph import build_graph
from .model import ModelSpec, numeric_values, structure_key
from .results import SimResult

__all__ = ["CompiledModel", "compile_model", "simulate", "structure_key", "numeric_values"]

_CACHE: dict[str, "CompiledModel"] = {}


@dataclass(frozen=True)
class CompiledModel:
    """Equations and code of a model (one mode when it has no switches)."""

    spec: ModelSpec
    equations: ModeEquations
    code: ModeCode
    compile_seconds: float

    def parameter_vector(self, overrides=None):
        """This spec's own numbers (the cache may hold another spec's), then ``overrides``."""
        return self.code.parameter_vector({**numeric_values(self.spec), **(overrides or {})})


def compile_model(spec: ModelSpec) -> CompiledModel:
    """Derive and generate code for ``spec``, reusing the cache for the same structure."""
    key = structure_key(spec)
    hit = _CACHE.get(key)
    if hit is not None:
        return CompiledModel(spec, hit.equations, hit.code, 0.0)
    t0 = time.perf_counter()
    eq = derive(build_graph(spec))
    code = generate(eq)
    compiled = CompiledModel(spec, eq, code, time.perf_counter() - t0)
    _CACHE[key] = compiled
    return compiled


def simulate(spec: ModelSpec, t_end: float, *, overrides: Mapping[str, float] | None = None,
             window=None, method: str = "Radau", rtol: float = 1e-9, atol: float = 1e-11,
             n_samples: int | None = 2001, max_step: float = np.inf,
             solver: str = "auto") -> SimResult:
    """Integrate ``spec`` from its initial values over ``[0, t_end]``.

    Parameters
    ----------
    spec : ModelSpec
    t_end : float
    overrides : parameter values replacing the model's, optional
    window : (t0, t1), optional; its ends are added to the samples
    method : ``"Radau"``, ``"BDF"`` or ``"LSODA"``
    rtol, atol : solver tolerances
    n_samples : number of evenly spaced output samples (switched models: None samples
        every switching interval)
    solver : ``"auto"``, ``"exact"`` or ``"stiff"``; models with switches only

    Returns
    -------
    SimResult
    """
    if spec.switches:
        from .hybrid import simulate_switched
        return simulate_switched(spec, t_end, overrides=overrides, window=window,
                                 solver=solver, method=method, rtol=rtol, atol=atol,
                                 n_samples=n_samples, max_step=max_step)
    compiled = compile_model(spec)
    code = compiled.code
    p = compiled.parameter_vector(overrides)
    x0 = code.initial_state(p)
    t_eval = np.linspace(0.0, float(t_end), int(n_samples))
    if window is not None:
        t_eval = np.union1d(t_eval, np.clip(np.asarray(window, float), 0.0, t_end))
    fun = lambda t, x: code.rhs(t, x, code.inputs(t, p), p)  # noqa: E731
    jac = lambda t, x: code.jac(t, x, code.inputs(t, p), p)  # noqa: E731
    sol = solvers.integrate(fun, jac, (0.0, float(t_end)), x0, method=method, rtol=rtol, atol=atol,
                    t_eval=t_eval, max_step=max_step)
    return _result(compiled, p, sol.t, sol.y, {
        "steps": int(sol.nsteps), "nfev": int(sol.nfev), "njev": int(sol.njev),
        "nlu": int(sol.nlu), "compile_seconds": compiled.compile_seconds,
        "solve_seconds": float(sol.solve_seconds), "method": method,
    }, sol.success, sol.status, sol.message)


def _result(compiled, p, t, X, stats, success=True, status=0, message="", mode=None,
            jumps=None):
    code = compiled.code
    signals = {name: X[i] for i, name in enumerate(code.state_names)}
    signals.update(code.observe(t, X, p))
    integrals = {el: (kind, X[code.n_states + k]) for k, (el, kind) in enumerate(code.ledger)}
    stored = {name: signals[f"{name}.E"] for name in code.equations.storages}

    def ledger_fn(window=None):
        return ledger_from_samples(t, integrals, stored, window, jumps)

    return SimResult(t, signals, ledger_fn(), stats, success, status, message, mode,
                     ledger_fn, compiled.spec.efficiency)
