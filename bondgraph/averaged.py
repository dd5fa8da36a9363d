"""State-space averaged runs of PWM-switched models (``bg simulate --averaged``).

The averaged model is derived from the same modes as the switching one
(:mod:`solvers.averaging`): over a PWM period the controlled switches pass
through phases of weights ``w_j`` (``duty`` and ``1 - duty`` for one switch), and

    dx/dt = sum_j w_j f_j(x),

each ``f_j`` the mode of phase ``j`` with its diodes as consistent-mode
selection finds them at the averaged state. Signals, energy integrands and
statistics are averaged with the same weights, so the run reports period
averages and its ledger balances exactly.

Assumed: the ripple is small (``f_pwm`` well above the circuit's corner
frequencies, ``f_pwm * tau_e >> 1``) and every diode keeps its state through each
phase (continuous conduction). In discontinuous conduction, where a diode's
current reaches zero inside a phase, the model here does not hold; see
docs/averaged.md.
"""
from __future__ import annotations

import dataclasses

import numpy as np

import solvers
from solvers.averaging import AveragedLayout, averaged_system, pwm_period, pwm_phases

from .errors import ModelError
from .simulation import _Run

HELD = "E[averaging]"     # the energy integral of what the averaged states do not hold


class AveragedModeView:
    """The mode functions of one averaging pattern: the phases' modes at the pattern's
    points (the averaged state; in discontinuous conduction the corrected currents),
    weighted."""

    def __init__(self, rt, pattern):
        self.rt, self.pattern = rt, pattern
        modes = [rt.mode(k) for k in pattern.phase_keys]
        self.energy = modes[0].energy          # one storage function in every mode
        self.affine = None if pattern.dcm is not None or \
            any(m.affine is None for m in modes) else True
        self.from_cache = all(m.from_cache for m in modes)

    def observed(self, t, x, u, p):
        shape = np.shape(t)
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = None
        for key, (w, Y) in self.pattern.point_columns(t, x).items():
            vals = self.rt.mode(key).observed(t, Y, u, p)
            v = [w * np.broadcast_to(np.asarray(s, dtype=float), t.shape) for s in vals]
            out = v if out is None else [a + b for a, b in zip(out, v)]
        return [o.reshape(shape) if shape else o for o in out]


class AveragedRun(_Run):
    """A :class:`~bondgraph.simulation._Run` of the averaged model: its engine keys are
    patterns over the averaged switches (``D@1``, ``D@2``: a diode in phase 1, 2)."""

    def __init__(self, spec, runtime, p, signals, limits=None):
        settings = runtime.switch_settings(p)
        if not settings:
            raise ModelError("--averaged: the model has no PWM switch to average over",
                             source=spec.source_of(None))
        try:
            self.phases = pwm_phases(settings)
            self.period = pwm_period(settings)
        except ValueError as exc:
            raise ModelError(f"--averaged: {exc}", source=spec.source_of(None)) from None
        self.layout = AveragedLayout(runtime.controlled, self.phases, self.period)
        self._views: dict = {}
        super().__init__(spec, runtime, p, signals, limits)
        # one more energy integral: the ripple energy the averaged states do not hold
        self.m += 1
        self.energy_names += (HELD,)
        self._energy_index[HELD] = self.m - 1
        if signals is None:
            self.sample_names.append(HELD)

    def storage_energies(self, key, t, x) -> dict[str, float]:
        """The storages' energy at the averaged state itself (not at the pattern's points:
        what the averaged states do not hold is booked apart, as ``ripple``)."""
        names = [f"{s}.E" for s in self.rt.storage_names]
        mode = self.rt.mode(self.layout.phase_keys(key)[0])
        vals = self.evaluate(mode, [t], x, names)[:, 0]
        return dict(zip(self.rt.storage_names, vals.tolist()))

    def ledger(self, t0, x0, key0, t1, x1, key1, resets, include_end):
        led = super().ledger(t0, x0, key0, t1, x1, key1, resets, include_end)
        k = self.n + self.m - 1
        return dataclasses.replace(led, averaging={"ripple": float(x1[k] - x0[k])})

    def solve(self, t_span, x0, key0=None, **kw):
        x0 = np.asarray(x0, dtype=float)
        if x0.size == self.n + self.m - 1:
            x0 = np.append(x0, 0.0)
        return super().solve(t_span, x0, key0, **kw)

    def _system(self) -> solvers.HybridSystem:
        return averaged_system(super()._system(), self.phases, self.period,
                               coenergy=self._coenergy())

    def _coenergy(self):
        """``coenergy(t, X, k)``: the flow of an I storage's state ``p_X`` (``X.f``), the
        effort of a C storage's ``q_X`` (``X.e``), at the columns of ``X``: ``dH/dx_k``,
        whatever the mode."""
        rt, p = self.rt, self.p
        where = {s: i for i, s in enumerate(rt.signal_names)}
        index = []
        for name in rt.state_names:
            sig = f"{name[2:]}.f" if name.startswith("p_") else f"{name[2:]}.e"
            index.append(where.get(sig, -1))
        key0 = self.layout.phase_keys([False] * self.layout.n_switches)[0]

        def coenergy(t, X, k):
            if index[k] < 0:
                raise ModelError(f"--averaged: no co-energy signal for state "
                                 f"{rt.state_names[k]} (discontinuous conduction)")
            X = np.asarray(X, dtype=float)
            tt = np.full(X.shape[1], float(t))
            vals = rt.mode(key0).observed(tt, X[:self.n], rt.input_samples(tt, p), p)
            return np.broadcast_to(np.asarray(vals[index[k]], dtype=float), tt.shape)
        return coenergy

    def phase_keys(self, key):
        return self.layout.phase_keys(key)

    def mode_view(self, key):
        key = tuple(bool(v) for v in key)
        hit = self._views.get(key)
        if hit is None:
            hit = self._views[key] = AveragedModeView(self.rt, self.system.pattern(key))
        return hit

    def describe(self, key) -> str:
        parts = []
        names = self.rt.switch_names
        for (states, w), full in zip(self.layout.phases, self.layout.phase_keys(key)):
            ctrl = ", ".join(f"{names[i]}={'on' if v else 'off'}"
                             for i, v in zip(self.layout.ctrl, states))
            auto = ", ".join(f"{names[i]}={'on' if full[i] else 'off'}" for i in self.layout.auto)
            parts.append(f"{w:.6g} x {{{ctrl}{'; ' if ctrl and auto else ''}{auto}}}")
        text = " + ".join(parts)
        dcm = self.system.pattern(key).dcm
        if dcm is not None:
            text += f", {names[dcm.switch]} discontinuous in phase {dcm.j + 1}"
        return text


class AveragedEquations:
    """The averaged model's equations at one conduction pattern (``bg equations
    --averaged``): ``dx/dt = sum_j w_j rhs_j`` over the phases ``j``.

    Attributes
    ----------
    phases : list of (sympy expression, dict)
        Each phase's weight (the duty expression of a single PWM switch, else its
        number) and its mode, switch name -> on.
    states : list of str
    rhs : list of sympy expressions
        ``w_1*(rhs_1) + w_2*(rhs_2) + ...`` per state, unsimplified so that each
        phase's part stays visible.
    pattern : str
        The pattern, as ``bg simulate --averaged`` describes it.
    """

    def __init__(self, phases, states, rhs, pattern):
        self.phases, self.states, self.rhs, self.pattern = phases, states, rhs, pattern


def averaged_equations(spec, t_end: float = 1.0, compiler=None) -> list:
    """The averaged equations of ``spec`` in each conduction pattern that an averaged run
    over ``[0, t_end]`` passes through: ``[(t_entered, AveragedEquations), ...]``.

    Examples
    --------
    >>> from bondgraph import load
    >>> [(t, eq.pattern) for t, eq in averaged_equations(load("models/buck.yaml"), 0.01)]
    ... # doctest: +NORMALIZE_WHITESPACE
    [(0.0, '0.5 x {Q=on; D1=off} + 0.5 x {Q=off; D1=off}'),
     (..., '0.5 x {Q=on; D1=off} + 0.5 x {Q=off; D1=on}')]
    """
    from .simulation import simulate
    res = simulate(spec, float(t_end), averaged=True, samples=2, compiler=compiler)
    if not res.success:
        raise ModelError(f"--averaged: the averaged run to t={t_end:g} failed: {res.message}",
                         source=spec.source_of(None))
    seen, order = set(), []
    for t, key in [(0.0, res.modes[res.mode_index[0]])] + \
            [(e.t, e.new_key) for e in res.events]:
        if key not in seen:
            seen.add(key)
            order.append((float(t), key))
    return [(t, _pattern_equations(spec, res.run, key)) for t, key in order]


def _pattern_equations(spec, run, key) -> AveragedEquations:
    import sympy as sp

    from .equations import derive, sym
    from .expr import parse_expression
    layout = run.layout
    names = run.rt.switch_names
    controlled = [sw for sw in spec.switches if sw.kind != "diode"]
    weights = [sp.Float(w, 12) for w in layout.weights]
    if len(controlled) == 1 and len(layout.phases) == 2:
        text = str(controlled[0].option("duty", 0.5))
        pnames = {p.name: sym(p.name) for p in spec.parameters}
        duty = sp.Float(float(text)) if _is_number(text) else parse_expression(text, pnames)
        weights = [duty if on else 1 - duty for (on,), _ in layout.phases]
    phases, parts, states = [], [], None
    for w, full in zip(weights, layout.phase_keys(key)):
        mode = dict(zip(names, full))
        eq = derive(spec, mode)
        st = [s.name for s in eq.states]
        if states is not None and st != states:
            raise ModelError("--averaged: the phases' modes have different states "
                             f"({', '.join(states)} and {', '.join(st)})")
        states = st
        phases.append((w, mode))
        parts.append((w, list(eq.rhs)))
    rhs = [sp.Add(*[sp.Mul(w, r[i], evaluate=False) for w, r in parts], evaluate=False)
           for i in range(len(states))]
    return AveragedEquations(phases, states, rhs, run.describe(key))


def _is_number(text) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False
