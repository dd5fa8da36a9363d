"""Numeric code from mode equations: generated numpy code (:mod:`bondgraph.numcode`) with CSE and an analytic Jacobian.

The generated right-hand side works on the *augmented* state: the model's
states followed by one energy integral per source and per resistor
(``dE/dt = P``), so the energy ledger is integrated by the solver at its own
tolerance. Parameters stay symbolic in the equations and arrive as a numeric
vector at run time, so a new parameter value never triggers a new derivation.

Examples
--------
>>> from bondgraph.model import Model
>>> from bondgraph.equations import derive
>>> m = Model("rc"); m.parameters(E=1.0, R=2.0, C=0.5)
>>> _ = m.Se("E", "E"); _ = m.R("R", "R"); _ = m.C("C", "C"); _ = m.junction1("j")
>>> m.bonds("E -> j", "j -> R", "j -> C")
>>> code = generate(derive(m.spec()))
>>> p = code.parameter_vector({})
>>> code.rhs(0.0, code.initial_state(p), code.inputs(0.0, p), p)
array([0.5, 0.5, 0.5])
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import networkx as nx
import numpy as np
import sympy as sp

from .equations import T, ModeEquations
from .errors import ModelError
from .numcode import lambdify

__all__ = ["ModeCode", "ParameterTable", "generate"]


@dataclass(frozen=True)
class ParameterTable:
    """Numeric parameter vector of a model: defaults, overrides, derived values."""

    names: tuple[str, ...]
    symbols: tuple
    defaults: Mapping[str, float]
    derived: tuple

    @classmethod
    def of(cls, parameters) -> "ParameterTable":
        syms = [p.symbol for p in parameters]
        derived = tuple((p.name, lambdify((syms,), p.definition))
                        for p in _order_derived(parameters))
        return cls(tuple(p.name for p in parameters), tuple(syms),
                   {p.name: p.value for p in parameters if p.value is not None}, derived)

    def vector(self, overrides: Mapping[str, float] | None = None) -> np.ndarray:
        """Defaults, then overrides, then derived parameters in dependency order."""
        overrides = dict(overrides or {})
        unknown = set(overrides) - set(self.names)
        if unknown:
            raise ModelError(f"no parameter named {', '.join(sorted(unknown))}")
        vals = {**self.defaults, **{k: float(v) for k, v in overrides.items()}}
        for name, fn in self.derived:
            if name not in overrides:
                vals[name] = float(fn([vals.get(n, np.nan) for n in self.names]))
        return np.array([vals[n] for n in self.names], dtype=float)


@dataclass(frozen=True)
class ModeCode:
    """Numeric callables of one mode.

    Attributes
    ----------
    rhs, jac : callables ``(t, x, u, p)`` over the augmented state
    inputs : callable ``(t, p) -> u``
    observed_fn : callable ``(t, x, u, p) -> list`` of the observed signals, vectorised
    state_names : model states, then ``"E[<element>]"`` energy integrals
    ledger : ``(element, "supplied" | "dissipated")`` for each energy integral
    """

    equations: ModeEquations
    n_states: int
    state_names: tuple[str, ...]
    ledger: tuple[tuple[str, str], ...]
    parameter_names: tuple[str, ...]
    observed_names: tuple[str, ...]
    rhs: Callable
    jac: Callable
    inputs: Callable
    observed_fn: Callable
    _initial: Callable
    parameters: ParameterTable

    def parameter_vector(self, overrides: Mapping[str, float] | None = None) -> np.ndarray:
        """Numeric parameter vector; see :meth:`ParameterTable.vector`."""
        return self.parameters.vector(overrides)

    def initial_state(self, p: np.ndarray) -> np.ndarray:
        x0 = np.asarray(self._initial(p), dtype=float).ravel()
        return np.concatenate([x0, np.zeros(len(self.ledger))])

    def observe(self, t, X, p) -> dict[str, np.ndarray]:
        """Evaluate every observed signal at sample times ``t`` (states ``X``: n x m)."""
        t = np.asarray(t, dtype=float)
        U = self.inputs(t, p)
        vals = self.observed_fn(t, X[: self.n_states], U, p)
        return {k: np.broadcast_to(np.asarray(v, dtype=float), t.shape).copy()
                for k, v in zip(self.observed_names, vals)}


def _order_derived(params):
    g = nx.DiGraph()
    defs = {p.symbol: p for p in params if p.definition is not None}
    for s, p in defs.items():
        g.add_node(s)
        for d in p.definition.free_symbols:
            if d in defs:
                g.add_edge(d, s)
    try:
        return [defs[s] for s in nx.topological_sort(g)]
    except nx.NetworkXUnfeasible:
        cyc = [str(s) for s, _ in nx.find_cycle(g)]
        raise ModelError(f"parameters defined in a cycle: {' -> '.join(cyc)}",
                         element=cyc[0]) from None


def generate(eq: ModeEquations) -> ModeCode:
    """Generate the numeric callables of ``eq``."""
    x = eq.x
    u = eq.u
    u_set = set(u)
    params = list(eq.parameters)
    psyms = [p.symbol for p in params]
    # A parameter that is also an input ('V' on source 'V') reaches rhs through u only.
    rhs_psyms = [sp.Dummy(s.name) if s in u_set else s for s in psyms]
    pnames = tuple(p.name for p in params)
    ledger = tuple([(k, "supplied") for k in eq.supplies] +
                   [(k, "dissipated") for k in eq.dissipators])
    powers = list(eq.supplies.values()) + list(eq.dissipators.values())
    n, m = len(x), len(powers)
    rhs_aug = sp.Matrix(list(eq.rhs) + powers)
    Jx = rhs_aug.jacobian(x) if n else sp.zeros(n + m, 0)
    jac_aug = Jx.row_join(sp.zeros(n + m, m))
    args = (T, x, u, rhs_psyms)
    rhs_f = lambdify(args, rhs_aug, cse=True)
    jac_f = lambdify(args, jac_aug, cse=True)
    in_f = lambdify((T, psyms), [i.value for i in eq.inputs] or [0])
    names = tuple(eq.observed)
    obs_f = lambdify(args, [eq.observed[k] for k in names], cse=True)
    x0_f = lambdify((psyms,), [s.initial for s in eq.states] or [0])
    nu = len(u)

    def rhs(t, xa, uu, p):
        return np.asarray(rhs_f(t, xa[:n], uu, p), dtype=float).ravel()

    def jac(t, xa, uu, p):
        return np.asarray(jac_f(t, xa[:n], uu, p), dtype=float).reshape(n + m, n + m)

    def inputs(t, p):
        vals = in_f(t, p)
        if np.ndim(t) == 0:
            return np.asarray(vals[:nu], dtype=float)
        return [np.broadcast_to(np.asarray(v, float), np.shape(t)) for v in vals[:nu]]

    def initial(p):
        return np.asarray(x0_f(p), dtype=float)[:n]

    return ModeCode(eq, n, tuple(s.name for s in eq.states) +
                    tuple(f"E[{k}]" for k, _ in ledger), ledger, pnames, names, rhs, jac,
                    inputs, obs_f, initial, ParameterTable.of(params))
