"""One validation stage for a run's numbers, on every path (cold, warm, ``overrides=``).

:func:`validate` runs before any number is used. Structure was checked when
the model was read and compiled (:mod:`bondgraph.graph`); this checks what
can differ from run to run: the parameter values and the derived ones, what
the efficiency names, the switch schedules, the span and the window. The
symbolic decisions of each mode (divisors, algebraic loops, inverse
branches) are re-checked at these numbers when the mode is first used
(:meth:`bondgraph.runtime.Runtime.check_mode`).

Examples
--------
>>> from bondgraph.model import Model
>>> m = Model("r"); m.parameters(E=1.0, R=2.0)
>>> _ = m.Se("E", "E"); _ = m.R("R", "R"); _ = m.bond("E", "R")
>>> validate(m.spec(), {"E": 1.0, "R": float("nan")}, t_end=1.0)
Traceback (most recent call last):
...
bondgraph.errors.ModelErrors: 1 problem in the model:
  <dsl>: element 'R': parameter 'R' is not finite (nan)
"""
from __future__ import annotations

import math

from .elements import ELEMENT_TYPES, Role
from .errors import ModelError, ModelErrors
from .model import ModelSpec
from .units import infer_units

__all__ = ["validate", "efficiency_errors", "element_value_errors"]

# (field, test, what is required): a linear element's value at the run's numbers
_SIGN_RULES = {
    "I": ("value", lambda v, neg: v > 0 or (neg and v < 0), "> 0"),
    "C": ("value", lambda v, neg: v > 0 or (neg and v < 0), "> 0"),
    "R": ("value", lambda v, neg: v >= 0 or neg, ">= 0"),
    "TF": ("modulus", lambda v, neg: v != 0, "non-zero"),
    "GY": ("modulus", lambda v, neg: v != 0, "non-zero"),
}


def validate(spec: ModelSpec, values: dict, *, switches=(), initial=None, state_names=(),
             t_end=None, window=None) -> None:
    """Check a run's numbers against its spec; raise once, listing every problem.

    Parameters
    ----------
    spec : ModelSpec
    values : mapping of every parameter (derived ones too) to its value
    switches : :meth:`Runtime.switch_settings` of the run, optional
    initial, state_names : the initial state and its names, optional
    t_end : float, optional
    window : (t0, t1), optional

    Raises
    ------
    ModelErrors
        Non-finite parameters (a derived one is named with its definition), an
        ``efficiency`` that names nothing, bad schedules (PWM frequency, duty, phase;
        table times not sorted or outside ``[0, t_end]``, states not 0 or 1), a bad span
        or a window outside ``0 <= t0 < t1 <= t_end``.
    """
    errors: list[ModelError] = []
    params = {p.name: p for p in spec.parameters}
    for name, v in values.items():
        p = params.get(name)
        if p is None or math.isfinite(v):
            continue
        what = f"parameter '{name}' is not finite ({v})" if isinstance(p.value, float) else \
            f"parameter '{name}' = {p.value} is not finite ({v}) at these values"
        errors.append(ModelError(what, source=p.source, element=name))
    for name, v in zip(state_names, initial if initial is not None else ()):
        if not math.isfinite(v):
            errors.append(ModelError(f"the initial value of state '{name}' is not finite "
                                     f"({v})", source=spec.source_of(name), element=name))
    errors += element_value_errors(spec, values)
    errors += list(infer_units(spec).errors)      # also on a warm cache (no build_graph)
    errors += efficiency_errors(spec)
    if t_end is not None and not (math.isfinite(t_end) and t_end > 0):
        errors.append(ModelError(f"the end time must be finite and > 0, got {t_end:g}",
                                 source=spec.source_of(None)))
        t_end = None
    errors += _switches(spec, switches, t_end)
    if window is not None:
        t0, t1 = (float(v) for v in window)
        span = f"[0, {t_end:g}]" if t_end is not None else "the run"
        if not (math.isfinite(t0) and math.isfinite(t1) and 0.0 <= t0 < t1 and
                (t_end is None or t1 <= t_end)):
            errors.append(ModelError(f"window {t0:g}:{t1:g} must satisfy 0 <= t0 < t1 <= "
                                     f"t_end (within {span})", source=spec.source_of(None)))
    if errors:
        raise ModelErrors(errors)


def element_value_errors(spec, values) -> list:
    """Linear storages at or below zero, negative resistances and zero transformer or
    gyrator moduli, at the run's numbers. ``allow_negative: true`` on an element (an
    active element, a negative-impedance converter) lets its value be negative; zero
    stays refused for a storage (it would divide by zero) and for a modulus.

    Only values that are a parameter (or a bare number) are judged here; a value written
    as an expression is judged by the same rules with the mode's checks
    (:meth:`bondgraph.runtime.Runtime.check_mode`, kinds ``positive`` and
    ``nonnegative``).
    """
    out = []
    for el in spec.elements:
        rule = _SIGN_RULES.get(el.type)
        if rule is None:
            continue
        field, ok, need = rule
        text = getattr(el, field)
        v = values.get(text) if isinstance(text, str) else None
        if v is None or not math.isfinite(v):
            continue
        negative = bool(getattr(el, "allow_negative", False))
        if not ok(v, negative):
            what = {"value": "value", "modulus": "modulus"}[field]
            hint = "" if field == "modulus" or v == 0 else \
                " (an active element may opt in with 'allow_negative: true')"
            named = f" '{text}'" if text != f"{el.name}_{field}" else ""
            out.append(ModelError(f"{el.type} {what}{named} = {v:g} must be {need}{hint}",
                                  source=el.source, element=el.name))
    return out


def efficiency_errors(spec) -> list:
    """What is wrong with the ``efficiency`` a spec declares (structural: also run by
    :func:`bondgraph.graph.build_graph`, hence by ``bg check``)."""
    eff = spec.efficiency
    if eff is None:
        return []
    etype = {e.name: ELEMENT_TYPES.get(e.type) for e in spec.elements}
    out = []
    for field, name, role, what in (("stored_in", eff.stored_in, Role.STORAGE, "a storage (C, I)"),
                                    ("supplied_by", eff.supplied_by, Role.SOURCE,
                                     "a source (Se, Sf)"),
                                    ("through", eff.through, Role.TWO_PORT,
                                     "a two-port (TF, GY, MTF, MGY)")):
        if name is None:
            continue
        et = etype.get(name)
        if et is None:
            out.append(ModelError(f"efficiency: {field} '{name}' names no element",
                                  source=eff.source, element=name))
        elif et.role is not role:
            out.append(ModelError(f"efficiency: {field} '{name}' must be {what}, not a "
                                  f"{et.name}", source=eff.source, element=name))
    return out


def _switches(spec, settings, t_end):
    out = []
    for sw in settings:
        src, name = spec.source_of(sw["name"]), sw["name"]
        if sw["kind"] == "pwm":
            f, duty, phase = sw["frequency"], sw["duty"], sw["phase"]
            if not (math.isfinite(f) and f > 0):
                out.append(ModelError(f"pwm frequency must be finite and > 0, got {f:g}",
                                      source=src, element=name))
            if not (math.isfinite(duty) and 0.0 <= duty <= 1.0):
                out.append(ModelError(f"pwm duty must be in [0, 1], got {duty:g}",
                                      source=src, element=name))
            if not math.isfinite(phase):
                out.append(ModelError(f"pwm phase must be finite, got {phase:g}", source=src,
                                      element=name))
            continue
        times, states = sw["times"], sw["states"]
        bad = [t for t in times if not math.isfinite(t)]
        if bad:
            out.append(ModelError(f"table times must be finite, got {bad[0]:g}", source=src,
                                  element=name))
            continue
        for a, b in zip(times, times[1:]):
            if b < a:
                out.append(ModelError(f"table times must be sorted: {b:g} follows {a:g}",
                                      source=src, element=name))
                break
        if times and times[0] < 0:
            out.append(ModelError(f"table times must be >= 0, got {times[0]:g}", source=src,
                                  element=name))
        if times and t_end is not None and times[-1] > t_end:
            out.append(ModelError(f"table time {times[-1]:g} is after the end of the run "
                                  f"({t_end:g}): shorten the table or lengthen the run",
                                  source=src, element=name))
        if any(s not in (0.0, 1.0) for s in states):
            out.append(ModelError("table states must be 0 or 1", source=src, element=name))
    return out
