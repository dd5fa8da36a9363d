"""Periodic steady states of PWM-driven models, by shooting on the period map.

The period ``T`` is the common period of the model's PWM switches. The period map
``P(x) = x(T)`` from ``x(0) = x`` is what one run of the engine computes. On the exact
engine it is affine while the mode sequence within the period stays the same,
``P(x) = Phi x + c``, so one Newton step on ``P(x) - x = 0`` with the Jacobian ``Phi``
(here by differences, exact up to round-off for an affine map) lands on the steady state;
in discontinuous conduction the sequence depends on ``x`` and the map is piecewise affine
and continuous, and the iteration goes on, a few steps, on the sequence it lands in.
The same shooting runs on the stiff engine for nonlinear modes (the method of
Aprille and Trick, 1972, that PLECS's steady-state analysis also uses).

States marked as held (``hold``: a 10 F ultracapacitor, a flywheel) are parameters of
the steady state: they start each period at their given value, and only the others must
return to theirs. What the held states gain over the period is reported
(``SteadyState.drift``): the power into them is real, and is in the ledger.

Examples
--------
>>> from bondgraph import load
>>> ss = periodic_steady_state(load("models/pwm_braking.yaml"), hold=["Cuc"],
...                            overrides={"f_pwm": 25600.0})
>>> ss.converged, ss.period
(True, 3.90625e-05)
>>> round(ss.result.mean("Lm.f"), 3) > 0
True
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Mapping, Sequence

import numpy as np

from .compiler import default_compiler
from .errors import BondGraphError, ModelError
from .model import ModelSpec, numeric_values
from .results import SimResult
from .simulation import DEFAULT_SAMPLES, _Run, simulate, state_index, with_initial
from .validate import validate

__all__ = ["periodic_steady_state", "SteadyState", "SteadyStateError", "common_period"]

MAX_DENOMINATOR = 64          # PWM frequencies whose ratios need more are not periodic
#: A period map's eigenvalue this close to 1 is a state that takes more than 1/SLOW periods
#: to settle (or never does): no steady state to shoot for; it must be held.
SLOW = 1e-7


class SteadyStateError(BondGraphError):
    """The shooting did not converge, or a period run failed."""


@dataclass
class SteadyState:
    """A periodic steady state.

    Attributes
    ----------
    period : float
        The common period of the PWM switches (s).
    initial : dict
        State name -> its value at the start of a steady period.
    held : tuple of str
        The states held as parameters.
    drift : dict
        Held state -> its change over one steady period.
    iterations, residual : int, float
        Newton steps taken, and ``max |P(x) - x| / scale`` over the free states at the end.
    converged : bool
    result : SimResult
        One steady period, ``[0, period]``, from ``initial``: its exact window statistics
        (``result.mean("Lm.f")``), ledger and efficiency are the steady state's.
    """

    period: float
    initial: dict
    held: tuple
    drift: dict
    iterations: int
    residual: float
    converged: bool
    result: SimResult = field(repr=False)

    def summary(self) -> dict:
        """The period's summary (as ``bg simulate --json``) with the steady state's own."""
        out = self.result.summary()
        out["steady_state"] = {"period": self.period, "initial": dict(self.initial),
                               "held": list(self.held), "drift": dict(self.drift),
                               "iterations": self.iterations, "residual": self.residual,
                               "converged": self.converged}
        return out


def common_period(settings) -> float:
    """The common period of the PWM switches in ``settings`` (``Runtime.switch_settings``).

    >>> common_period([{"name": "Q", "kind": "pwm", "frequency": 1e3, "duty": 0.5}])
    0.001
    >>> common_period([{"name": "A", "kind": "pwm", "frequency": 3e3, "duty": 0.5},
    ...                {"name": "B", "kind": "pwm", "frequency": 2e3, "duty": 0.5}])
    0.001
    """
    # a duty of 0 or 1 holds its switch: its nominal period still makes a period map,
    # whose fixed point is then the equilibrium
    pwm = [s for s in settings if s["kind"] == "pwm"]
    tables = [s["name"] for s in settings if s["kind"] == "table"]
    if tables:
        raise ModelError(f"a periodic steady state needs periodic switches: the table "
                         f"switch{'es' if len(tables) > 1 else ''} {', '.join(tables)} "
                         "are not")
    if not pwm:
        raise ModelError("a periodic steady state needs a PWM switch (a model without "
                         "one has an equilibrium: bondgraph.analysis.steady_state)")
    f1 = pwm[0]["frequency"]
    lcm = 1
    for s in pwm[1:]:
        r = Fraction(s["frequency"] / f1).limit_denominator(MAX_DENOMINATOR)
        if abs(float(r) - s["frequency"] / f1) > 1e-12 * s["frequency"] / f1:
            raise ModelError(f"the PWM frequencies of {pwm[0]['name']} and {s['name']} "
                             f"({f1:g} and {s['frequency']:g} Hz) have no common period")
        lcm = lcm * r.denominator // math.gcd(lcm, r.denominator)
    return lcm / f1


def _refuse_slow_states(J, names, period) -> None:
    """A state that settles over more than ``1/SLOW`` periods (an eigenvalue of the period
    map within ``SLOW`` of 1) has no steady state worth the name: shooting would land it
    anywhere its relative change per period is below the tolerance. Name it."""
    values, vectors = np.linalg.eig(J)
    slow = np.flatnonzero(np.abs(1.0 - values) < SLOW)
    if slow.size == 0:
        return
    weight = np.max(np.abs(vectors[:, slow]), axis=1)
    culprits = [names[i] for i in np.argsort(-weight)[:slow.size]]
    lam = values[slow[0]]
    tau = period / max(abs(1.0 - lam), 1e-300)
    storages = ", ".join(c.split("_", 1)[1] if c[:2] in ("p_", "q_") else c for c in culprits)
    raise SteadyStateError(f"{', '.join(culprits)} settle{'s' if len(culprits) == 1 else ''} "
                           f"over about {tau:.3g} s ({tau / period:.3g} periods) or never: "
                           f"no periodic steady state to find; hold "
                           f"{'it' if len(culprits) == 1 else 'them'} at a value "
                           f"(hold=[...], --hold {storages})")


def periodic_steady_state(spec: ModelSpec, *, overrides: Mapping[str, float] | None = None,
                          hold: Sequence[str] = (), initial: Mapping[str, float] | None = None,
                          tol: float = 1e-10, max_iterations: int = 30,
                          solver: str = "auto", method: str = "Radau", rtol: float = 1e-10,
                          atol: float = 1e-12, samples=DEFAULT_SAMPLES,
                          compiler=None) -> SteadyState:
    """The periodic steady state of a PWM-driven model (see the module docstring).

    Parameters
    ----------
    spec : ModelSpec
    overrides : parameter values, optional
    hold : storage or state names
        States held as parameters of the steady state (at their initial values).
    initial : mapping, optional
        The first guess (state or storage name -> value; default the model's initial
        state), and the values of the held states.
    tol : float
        Converged when ``|P(x) - x| <= tol * max(|x|, |P(x)|, s)`` for every free state,
        ``s`` the largest value the state took over the iterations.
    max_iterations : int
    solver, method, rtol, atol, samples, compiler
        As for :func:`bondgraph.simulate` (the stiff engine's tolerances default tighter:
        the Newton steps need the map more exactly than a run does).

    Returns
    -------
    SteadyState

    Raises
    ------
    ModelError
        No PWM switch, a table switch, incommensurate PWM frequencies, an unknown state.
    SteadyStateError
        A period run that fails, or no convergence in ``max_iterations`` steps.
    """
    compiled = (compiler or default_compiler()).compile(spec)
    rt = compiled.runtime
    values = {**numeric_values(spec), **dict(overrides or {})}
    if overrides:
        spec.with_parameters(overrides)
    p = rt.parameter_vector(values)
    x = with_initial(rt, rt.initial_state(p), initial)
    n = rt.n
    validate(spec, dict(zip(rt.parameter_names, p.tolist())), switches=rt.switch_settings(p),
             initial=x[:n], state_names=rt.state_names, t_end=1.0)
    period = common_period(rt.switch_settings(p))
    held = sorted({state_index(rt, str(h)) for h in hold})
    free = [i for i in range(n) if i not in held]
    run = _Run(spec, rt, p, [], None)
    opts = dict(engine=solver, method=method, rtol=rtol, atol=atol)

    grid = np.linspace(0.0, period, 33)
    excursion = np.zeros(n)

    def period_map(xs, record=False):
        """``P(xs)``; with ``record``, each state's largest ``|x(t)|`` over the period goes
        to ``excursion`` (the scale the residual is judged on)."""
        out = run.solve((0.0, period), xs, t_eval=grid if record else grid[-1:], **opts)
        if not out.success:
            raise SteadyStateError(f"a period run failed: {out.message}")
        if record:
            excursion[:] = np.max(np.abs(out.x[:n]), axis=1)
        return np.asarray(out.x[:n, -1], dtype=float)

    # the size of each state: its largest |x(t)| over the current iterate's period (a state
    # that starts the steady period at 0, a current in discontinuous conduction, is judged
    # on its peak, not on its round-off)
    residual, converged, it = math.inf, False, 0
    px = period_map(x, record=True)

    def bounds(x_, p_):
        size = np.maximum(np.maximum(np.abs(x_[free]), np.abs(p_[free])), excursion[free])
        return tol * np.maximum(size, 1e-300)

    for it in range(max_iterations + 1):
        r = px[free] - x[free]
        bound = bounds(x, px)
        residual = float(np.max(np.abs(r) / bound) * tol) if free else 0.0
        if not free or np.all(np.abs(r) <= bound):
            converged = True
            break
        if it == max_iterations:
            break
        scale = np.maximum(np.maximum(np.abs(x[:n]), np.abs(px)), excursion)
        J = np.empty((len(free), len(free)))
        for k, i in enumerate(free):          # differences: exact for an affine map
            h = 1e-6 * max(scale[i], 1e-12)
            xh = x.copy()
            xh[i] += h
            J[:, k] = (period_map(xh)[free] - px[free]) / h
        _refuse_slow_states(J, [rt.state_names[i] for i in free], period)
        try:
            step = np.linalg.solve(J - np.eye(len(free)), -r)
        except np.linalg.LinAlgError:
            raise SteadyStateError("the period map has an eigenvalue 1 (a state that "
                                   "neither decays nor is driven: hold it)") from None
        # backtracking: the piecewise-affine map of discontinuous conduction can overshoot
        norm0, lam = float(np.max(np.abs(r) / bound)), 1.0
        while True:
            xt = x.copy()
            xt[free] += lam * step
            pt = period_map(xt, record=True)
            if float(np.max(np.abs(pt[free] - xt[free]) / bounds(xt, pt))) < norm0:
                x, px = xt, pt
                break
            lam *= 0.5
            if lam < 1e-3:
                raise SteadyStateError(
                    f"the Newton step found no better point after {it} steps (residual "
                    f"{norm0 * tol:.3g} relative): the period map is not smooth enough here; "
                    "start nearer the steady state (initial=...) or hold slow states")
    if not converged:
        raise SteadyStateError(f"no periodic steady state found in {max_iterations} Newton "
                               f"steps (residual {residual:.3g} relative); the free states "
                               "may drift without settling: hold the slow ones (--hold)")
    names = rt.state_names
    start = {names[i]: float(x[i]) for i in range(n)}
    result = simulate(spec, period, overrides=overrides, initial=start, samples=samples,
                      solver=solver, method=method, rtol=rtol, atol=atol, compiler=compiler)
    if not result.success:
        raise SteadyStateError(f"the steady period's run failed: {result.message}")
    drift = {names[i]: float(px[i] - x[i]) for i in held}
    return SteadyState(period, start, tuple(names[i] for i in held), drift, it, residual,
                       converged, result)
