"""Steady-state analysis of derived equations: quasi-static torques, currents, powers and
efficiencies (Tucker & Fite 2010, eqs. 15-20), from the compiled equations, never typed in.

A steady state holds chosen signals at constant values (``given``) and others at zero rate
(``constant``, by default the co-energy variable of every storage that carries a state: the
flow of an I, the effort of a C). A state that carries a configuration (an angle integrated
from a flow) moves at its own rate and stays a free symbol. The unknowns are the storage
states and the inputs not given; the conditions are solved for them exactly, by elimination
where they are linear, and by :func:`sympy.solve` otherwise.

Examples
--------
Eqs. 15 and 17 from the reduced knee (Fig. 4) at constant knee speed and coil current:

>>> import sympy as sp
>>> from bondgraph import derive
>>> from bondgraph.examples import knee_reduced
>>> ss = steady_state(derive(knee_reduced()), given={"Jeq.f": "omega", "V.e": "V"})
>>> sp.factor(ss["Lm.f"])
(V - keq*omega)/Rm
>>> sp.collect(sp.expand(ss["tau_ext.e"]), [ss.given["Jeq.f"], ss.given["V.e"]])
omega*(beq + keq**2/Rm) - V*keq/Rm
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import sympy as sp

from .equations import ModeEquations, _expr, sym
from .errors import ModelError

__all__ = ["SteadyState", "steady_state", "signal_expression", "time_derivative",
           "AnalysisError", "coenergy_signals", "run_damping", "realised_gamma"]


class AnalysisError(ModelError):
    """A steady state that does not exist, is not unique, or names something unknown."""


def signal_expression(eqs: ModeEquations, name: str) -> sp.Expr:
    """The expression of signal ``name`` (an observed signal such as ``'Lm.f'``, a state,
    or an input by its source's name) in states, inputs and parameters."""
    if name in eqs.observed:
        return _expr(eqs.observed[name])
    for s in eqs.states:
        if s.name == name:
            return s.symbol
    for u in eqs.inputs:
        if u.name == name:
            return u.symbol
    raise AnalysisError(f"no signal '{name}' in model '{eqs.name}' (signals: e.g. "
                        f"{', '.join(list(eqs.observed)[:6])}, ...; states: "
                        f"{', '.join(s.name for s in eqs.states)})", element=name.split(".")[0])


def time_derivative(eqs: ModeEquations, expr) -> sp.Expr:
    """``d expr/dt`` along the mode's flow, with the inputs held constant (chain rule)."""
    expr = _expr(expr)
    return sp.Add(*[sp.diff(expr, x) * r for x, r in zip(eqs.x, eqs.rhs)
                    if expr.has(x)])


def coenergy_signals(eqs: ModeEquations) -> list[tuple[str, sp.Symbol]]:
    """``(signal, state)`` for every storage state: an I's flow, a C's effort."""
    return [(f"{s.element}.{'f' if s.quantity == 'p' else 'e'}", s.symbol)
            for s in eqs.states if s.quantity in ("p", "q")]


def _value(v):
    if isinstance(v, str):
        if not v.isidentifier():
            raise AnalysisError(f"given value {v!r}: expected a name or an expression")
        return sym(v)
    if isinstance(v, float):
        return sp.Float(v)
    if isinstance(v, (int, sp.Basic)) and not isinstance(v, bool):
        return _expr(v)
    raise AnalysisError(f"given value {v!r}: expected a number, a name or a sympy expression")


@dataclass(frozen=True)
class SteadyState:
    """A solved steady state: every signal, power and efficiency as an expression.

    Attributes
    ----------
    equations : ModeEquations
        The mode the steady state is of.
    given : dict
        Signal name -> the value it is held at.
    solution : dict
        Unknown symbol (storage state, input) -> its steady-state expression.
    free : tuple
        Unknowns the conditions left free (they stay symbols).
    """

    equations: ModeEquations
    given: Mapping[str, sp.Expr]
    solution: Mapping[sp.Symbol, sp.Expr]
    free: tuple = field(default=())

    def __getitem__(self, name: str) -> sp.Expr:
        """Signal ``name`` at the steady state."""
        if name in self.given:
            return self.given[name]
        return self.substitute(signal_expression(self.equations, name))

    def substitute(self, expr) -> sp.Expr:
        """``expr`` (in states and inputs) at the steady state."""
        return _expr(expr).xreplace(dict(self.solution))

    def power(self, element: str) -> sp.Expr:
        """Power of ``element``: delivered by a source, dissipated by an R, into a storage
        (zero at a true steady state of a linear storage), or the product ``e * f`` of a
        one-port otherwise."""
        eqs = self.equations
        if element in eqs.supplies:
            return self.substitute(eqs.supplies[element])
        if element in eqs.dissipators:
            return self.substitute(eqs.dissipators[element])
        if f"{element}.p" in eqs.observed:
            return self[f"{element}.p"]
        raise AnalysisError(f"no power of '{element}' in model '{eqs.name}' (a one-port "
                            "element or source)", element=element)

    def absorbed(self, element: str) -> sp.Expr:
        """Power into ``element``: a source's delivered power with its sign reversed, an R's
        or a storage's as :meth:`power` gives it."""
        p = self.power(element)
        return -p if element in self.equations.supplies else p

    def efficiency(self, into: str, source: str) -> sp.Expr:
        """Power absorbed by ``into`` over power delivered by ``source`` (eq. 18's
        ``P_elec / P_mech`` with ``into`` the electrical source, generated power positive)."""
        return self.absorbed(into) / self.power(source)


def steady_state(eqs: ModeEquations, given: Mapping[str, object],
                 constant: Sequence[str] | None = None) -> SteadyState:
    """Solve ``eqs`` for a steady state.

    Parameters
    ----------
    eqs : ModeEquations
        The equations of one mode (:func:`bondgraph.derive`).
    given : mapping
        Signal name -> value (a sympy expression, a number, or a name for a new symbol):
        the signals held at those values. A source's effort or flow (``'V.e'``) makes
        that input known; any other signal becomes a condition on the unknowns.
    constant : sequence of str, optional
        Signals held at zero rate. Default: the co-energy variable of every storage that
        carries a state (``'Lm.f'`` for an I, ``'C.e'`` for a C). Which storage carries
        the state of rigidly coupled ones (``state: true``) then matters where their ratio
        depends on the configuration: on ``knee_full.yaml``, a constant rotor speed is not a
        constant knee speed. Name the signals (``constant=["Lm.f", "tau_ext.f"]``) to say
        which one is meant.

    Returns
    -------
    SteadyState

    Raises
    ------
    AnalysisError
        A name that is not a signal of the model, or conditions with no solution or
        more than one.
    """
    given = {k: _value(v) for k, v in given.items()}
    constant = [c for c, _ in coenergy_signals(eqs)] if constant is None else list(constant)
    inputs = {u.symbol for u in eqs.inputs}
    known = {}
    conditions = []
    for name, value in given.items():
        e = signal_expression(eqs, name)
        if e in inputs:
            known[e] = value
        else:
            conditions.append(e - value)
    for name in constant:
        conditions.append(time_derivative(eqs, signal_expression(eqs, name)))
    conditions = [c.xreplace(known) for c in conditions]
    unknowns = [s.symbol for s in eqs.states if s.quantity in ("p", "q")] + \
        [u for u in eqs.u if u not in known]
    solution = _solve(conditions, unknowns, eqs.name)
    solution.update(known)
    free = tuple(u for u in unknowns if u not in solution)
    return SteadyState(eqs, given, solution, free)


def _solve(conditions, unknowns, model) -> dict:
    """Exact solution of ``conditions == 0``: eliminate an unknown that a condition is
    linear in while one is left, then :func:`sympy.solve` for what stays nonlinear."""
    sol = {}
    pending = [c for c in conditions if c != 0]
    while True:
        pivot = next(((c, u) for c in pending for u in unknowns
                      if u not in sol and c.has(u) and not sp.diff(c, u).has(u)), None)
        if pivot is None:
            break
        c, u = pivot
        value = -c.xreplace({u: 0}) / sp.diff(c, u)
        sol = {k: v.xreplace({u: value}) for k, v in sol.items()}
        sol[u] = value
        pending = [d.xreplace({u: value}) for d in pending if d is not c]
        pending = [d for d in pending if d != 0]
    rest = [u for u in unknowns if u not in sol and any(c.has(u) for c in pending)]
    closed = [c for c in pending if not any(c.has(u) for u in rest)]
    if any(sp.simplify(c) != 0 for c in closed):
        raise AnalysisError(f"model '{model}': the conditions are inconsistent")
    pending = [c for c in pending if c not in closed]
    if pending:
        found = sp.solve(pending, rest, dict=True)
        if not found:
            raise AnalysisError(f"model '{model}': no steady state satisfies the conditions")
        if len(found) > 1:
            raise AnalysisError(f"model '{model}': {len(found)} steady states satisfy the "
                                "conditions; give more signals")
        more = found[0]
        sol = {k: v.xreplace(more) for k, v in sol.items()}
        sol.update(more)
    return sol


def run_damping(result, drive: str, window=None, ratio: float = 1.0) -> float:
    """Damping a run realises at a drive source: ``ratio**2 * mean(e) / mean(f)`` over
    ``window``, from the exact window means (the paper's Fig. 7 measure: mean force over
    mean speed).

    ``ratio`` is the modulus of a transformer between the drive and where the damping is
    wanted: the ball nut's force is ``k_theta * tau`` and its speed ``omega / k_theta``, so
    the nut's damping is ``k_theta**2`` times the knee's.
    """
    ws = result.over(window)
    e, f = ws.mean.get(f"{drive}.e"), ws.mean.get(f"{drive}.f")
    if e is None or f is None:
        raise AnalysisError(f"no signals '{drive}.e', '{drive}.f' in the result",
                            element=drive)
    if f == 0.0:
        raise AnalysisError(f"the mean flow at '{drive}' is zero over the window: no damping",
                            element=drive)
    return ratio**2 * e / f


def realised_gamma(b: float, b_open: float, b_short: float) -> float:
    """The normalised damping ``gamma = (b - b_open) / (b_short - b_open)`` (Fig. 9's axis):
    0 at the leads-open bound, 1 at the shorted one."""
    return (b - b_open) / (b_short - b_open)
