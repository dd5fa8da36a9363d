"""Regeneration analysis of a motor port (Tucker & Fite 2010, Sections III and V).

A *motor port* is an electrical source (``port``, the motor leads) and a mechanical source
(``drive``, the imposed torque or speed) joined through a gyrator. At a constant drive speed
``omega`` (:func:`bondgraph.analysis.steady_state`):

- leads open (port flow 0) and leads shorted (port effort 0) bound the resistive torque:
  ``b_open`` and ``b_short`` are its slopes in ``omega`` at rest (eqs. 11-14);
- the port effort ``V`` spans the manifold between them as ``V = (1 - gamma) V_open``
  (eq. 19), ``V_open`` the open-lead effort, and the efficiency of regeneration
  ``P_port / P_drive`` (eq. 18, generated power positive) becomes ``eta(gamma)``
  (eq. 20) in the quasi-static limit ``omega -> 0``; its peak is where
  ``d eta / d gamma = 0``.

Everything is derived from the compiled equations.

Examples
--------
>>> from bondgraph import derive
>>> from bondgraph.examples import knee_reduced
>>> r = regeneration(derive(knee_reduced()), port="V", drive="tau_ext")
>>> (r.port, r.drive)
('V', 'tau_ext')
>>> r.damping_short
beq + keq**2/Rm
>>> r.efficiency_gamma
gamma*keq**2*(1 - gamma)/(Rm*beq + gamma*keq**2)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp
from sympy.functions.elementary.trigonometric import TrigonometricFunction

from .analysis import AnalysisError, coenergy_signals, signal_expression, steady_state
from .equations import ModeEquations, _expr, sym
from .errors import Source
from .numcode import lambdify

__all__ = ["Regeneration", "regeneration", "motor_port", "numeric"]

SOURCES = ("Se", "Sf")


@dataclass(frozen=True)
class Regeneration:
    """The derived regeneration quantities of one motor port (expressions).

    ``speed`` and ``gamma`` are the symbols of the drive's speed and of the normalised
    damping; ``angle`` the configuration symbol the grid runs over (or None).
    """

    equations: ModeEquations
    port: str
    drive: str
    speed: sp.Symbol
    gamma: sp.Symbol
    angle: sp.Symbol | None
    torque_open: sp.Expr
    torque_short: sp.Expr
    damping_open: sp.Expr
    damping_short: sp.Expr
    port_open_effort: sp.Expr
    efficiency: sp.Expr
    efficiency_gamma: sp.Expr | None
    gamma_peak: tuple


ELECTRICAL_UNITS = frozenset({"V", "mV", "kV", "A", "mA", "kA"})


def _source_units(spec) -> dict:
    """Source name -> the unit of its value, when the value is one parameter with a unit."""
    units = {p.name: p.unit for p in spec.parameters if p.unit}
    return {el.name: units.get(el.value) for el in spec.elements
            if el.type in SOURCES and isinstance(el.value, str)}


def motor_port(eqs: ModeEquations, spec=None, port=None, drive=None) -> tuple[str, str]:
    """``(port, drive)``: the electrical source and the mechanical one.

    A gyrator is symmetric, so the graph cannot tell its electrical side: the units of
    the sources' values do (V or A for the port). Either one given picks the other when
    only one source is left. Anything ambiguous is an error asking for both names.
    """
    sources = [u.name for u in eqs.inputs if u.kind in SOURCES]
    for name in (port, drive):
        if name is not None and name not in sources:
            raise AnalysisError(f"'{name}' is not a source of model '{eqs.name}' (sources: "
                                f"{', '.join(sources) or 'none'})", element=name)
    if port is not None and drive is not None:
        return port, drive
    if len(sources) < 2:
        raise AnalysisError(f"model '{eqs.name}': no motor port: it needs an electrical and a "
                            f"mechanical source, and the model has {len(sources)} source(s)")
    units = _source_units(spec) if spec is not None else {}
    electric = [s for s in sources if units.get(s) in ELECTRICAL_UNITS]
    mechanical = [s for s in sources if units.get(s) and units[s] not in ELECTRICAL_UNITS]
    if port is None:
        rest = [s for s in sources if s != drive]
        cand = [s for s in electric if s != drive]
        port = cand[0] if len(cand) == 1 else (rest[0] if len(rest) == 1 and
                                                rest[0] not in mechanical else None)
    if drive is None and port is not None:
        rest = [s for s in sources if s != port]
        cand = [s for s in mechanical if s != port]
        drive = cand[0] if len(cand) == 1 else (rest[0] if len(rest) == 1 and
                                                 rest[0] not in electric else None)
    if port is None or drive is None:
        seen = ", ".join(f"{s} in {units.get(s) or 'no unit'}" for s in sources) or "none"
        raise AnalysisError(
            f"model '{eqs.name}': cannot tell the electrical source from the mechanical one "
            f"(sources: {seen}); name them (--port, --drive)")
    return port, drive


def _fresh(eqs, base):
    """A symbol named ``base`` (with ``_`` appended as needed) that the model does not use."""
    used = {s.name for s in eqs.x} | {p.name for p in eqs.parameters} | \
        {u.name for u in eqs.inputs} | {str(u.symbol) for u in eqs.inputs}
    name = base
    while name in used:
        name += "_"
    return sym(name)


def regeneration(eqs: ModeEquations, port: str | None = None, drive: str | None = None,
                 angle: str | None = None, spec=None) -> Regeneration:
    """Derive the regeneration quantities of ``eqs`` at the motor port ``(port, drive)``.

    The drive's flow is held at the speed ``omega`` (a source of either kind: an Se's
    flow is a condition, an Sf's its input), the port's flow at 0 (leads open), its effort
    at 0 (shorted) or at ``V``; every other source stays at its model value.

    Parameters
    ----------
    eqs : ModeEquations
    port, drive : str, optional
        The electrical and the mechanical source (default: :func:`motor_port`, which
        needs ``spec`` to read the units of the sources' values).
    angle : str, optional
        The configuration the grid runs over: a parameter or a configuration state the
        damping depends on. Default: the model's one configuration state, if it has one.
    spec : ModelSpec, optional
    """
    port, drive = motor_port(eqs, spec, port, drive)
    if port == drive:
        raise AnalysisError("the port and the drive must be two different sources")
    w, gamma, V = _fresh(eqs, "omega"), _fresh(eqs, "gamma"), _fresh(eqs, "V")
    speed = signal_expression(eqs, f"{drive}.f")
    constant = [f"{drive}.f"] + [c for c, s in coenergy_signals(eqs) if not speed.has(s)]
    others = {f"{u.name}.{'e' if u.kind == 'Se' else 'f'}": u.value for u in eqs.inputs
              if u.name not in (port, drive)}

    def at(**given):
        return steady_state(eqs, {f"{drive}.f": w, **others,
                                  **{f"{port}.{k}": v for k, v in given.items()}}, constant)
    open_, short, run = at(f=0), at(e=0), at(e=V)
    torque = f"{drive}.e"
    t_open, t_short = tidy(open_[torque]), tidy(short[torque])
    v_open = tidy(open_[f"{port}.e"])
    eta = tidy(run.efficiency(port, drive))
    along = {V: (1 - gamma) * v_open}
    (kn, num), (kd, den) = (_low_order(run.absorbed(port).xreplace(along), w),
                            _low_order(run.power(drive).xreplace(along), w))
    eta_g = tidy(num / den) if kn == kd else None      # else no limit independent of omega
    b_open, b_short = _slope(t_open, w), _slope(t_short, w)
    return Regeneration(eqs, port, drive, w, gamma, _angle(eqs, angle, b_short), t_open,
                        t_short, b_open, b_short, v_open, eta, eta_g,
                        _peak(eta_g, gamma) if eta_g is not None else ())


class _AngleError(AnalysisError):
    """A bad ``angle``: located at the parameter's line, not an element's."""


def _angle(eqs, angle, damping):
    config = {s.name: s.symbol for s in eqs.states if s.quantity == "signal"}
    if angle is None:
        return next(iter(config.values())) if len(config) == 1 else None
    names = {p.name: p.symbol for p in eqs.parameters if p.definition is None}
    names.update(config)
    if angle not in names:
        raise _AngleError(f"angle '{angle}': not a parameter or a configuration state of "
                          f"model '{eqs.name}'", element=angle)
    if not eqs.expand_parameters(damping).has(names[angle]):
        raise _AngleError(f"angle '{angle}': the damping does not depend on it",
                          element=angle)
    return names[angle]


TIDY_OPS = 150          # simplify expressions up to this size (the reduced knee's are ~10)


def tidy(expr):
    """``sympy.simplify`` (then ``factor``) when ``expr`` is small and free of trigonometric
    functions; the others (the full knee's, pages of sines) stay as derived: they are
    evaluated, not read."""
    expr = _expr(expr)
    if sp.count_ops(expr) > TIDY_OPS or expr.has(TrigonometricFunction):
        return expr             # (trigsimp on the full knee's linkage: tens of seconds)
    s = sp.simplify(expr)
    f = sp.factor(s)
    return f if sp.count_ops(f) <= sp.count_ops(s) else s


def _slope(expr, w):
    return tidy(sp.diff(expr, w).xreplace({w: 0}))


def _low_order(power, w, orders=4):
    """``(k, c)``: the leading Taylor term ``c omega^k`` of ``power(omega)`` at rest. The
    quasi-static efficiency is the ratio of the two powers' leading terms when they have
    the same order (2 for a motor port); another source loading the drive at rest (a
    constant torque) makes the drive's power order 1, and then there is no such limit."""
    d = power
    for k in range(1, orders + 1):
        d = sp.diff(d, w)
        c = d.xreplace({w: 0})
        if c != 0:
            return k, c / sp.factorial(k)
    raise AnalysisError("a power that vanishes to fourth order at rest")


def _peak(eta_g, gamma):
    """Stationary points of ``eta(gamma)``: roots of the numerator of its derivative
    (closed forms when ``eta`` is small enough to be read; else empty)."""
    if sp.count_ops(eta_g) > TIDY_OPS:
        return ()
    num, _ = sp.fraction(sp.together(sp.diff(eta_g, gamma)))
    return tuple(tidy(r) for r in sp.solve(num, gamma))


def numeric(expr, args, values, what="the expression"):
    """``expr`` as a numpy function of ``args`` (symbols), the other symbols at ``values``
    (name -> float), through :func:`bondgraph.numcode.lambdify`: only argument names and
    numbers reach the generated code. The function returns
    real floats; a division by zero, or a complex or non-finite value, raises
    :class:`~bondgraph.analysis.AnalysisError` naming ``what``."""
    expr = _expr(expr)
    dummies = [sp.Dummy() for _ in args]
    subs = dict(zip(args, dummies))
    for s in expr.free_symbols:
        if s not in subs:
            if s.name not in values:
                raise AnalysisError(f"no value for '{s.name}'")
            subs[s] = sp.Float(values[s.name])
    expr = expr.xreplace(subs)
    if expr.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        raise AnalysisError(f"{what} is singular at these parameter values (a division by "
                            "zero)")
    f = lambdify(tuple(dummies), expr)       # the project's one code generator

    def call(*a):
        with np.errstate(all="ignore"):
            out = np.asarray(f(*a))
        if np.iscomplexobj(out):
            if np.any(out.imag != 0):
                raise AnalysisError(f"{what} is not real at these parameter values")
            out = out.real
        out = np.broadcast_to(out.astype(float),
                              np.broadcast(*[np.asarray(x) for x in a]).shape if a else ())
        if not np.all(np.isfinite(out)):
            raise AnalysisError(f"{what} is not finite at these parameter values "
                                "(the model is singular there)")
        return out if out.ndim else float(out)
    return call


def regen_numbers(spec, values, angles, speeds, port=None, drive=None, angle=None,
                  n_gamma=101) -> dict:
    """The numbers of ``bg regen``: the manifold over ``angles`` x ``speeds``, the angle of
    maximum damping, and the efficiency curve with its peak (plain, JSON-ready data).

    ``values`` maps every parameter (derived ones too) to its number. The peak and the angle
    of maximum damping are maximised on the derived expressions (bounded Brent), not read
    off the grid.
    """
    from .equations import derive
    eqs = derive(spec)
    try:
        return _numbers(spec, eqs, values, angles, speeds, port, drive, angle, n_gamma)
    except AnalysisError as exc:
        where = {p.name: p.source for p in spec.parameters}
        if not isinstance(exc, _AngleError):
            where.update({el.name: el.source for el in spec.elements})   # elements first
        src = where.get(exc.element) or Source(spec.file)
        raise AnalysisError(exc.message, source=src, element=exc.element) from None


def _numbers(spec, eqs, values, angles, speeds, port, drive, angle, n_gamma):
    r = regeneration(eqs, port, drive, angle, spec=spec)
    a = r.angle
    base = {k: v for k, v in values.items()
            if all(p.definition is None for p in eqs.parameters if p.name == k)}
    if a is not None:
        base.pop(a.name, None)
    out = {"model": spec.name, "port": r.port, "drive": r.drive,
           "angle": a.name if a is not None else None}
    out.update(_manifold(r, eqs, base, angles, speeds))
    out["efficiency"] = None if r.efficiency_gamma is None else \
        _efficiency(r, eqs, base, _angle_value(eqs, a, values), out["angles"], n_gamma)
    out["expressions"] = {"damping_open": str(r.damping_open),
                          "damping_short": str(r.damping_short),
                          "port_open_effort": str(r.port_open_effort),
                          "efficiency_gamma": None if r.efficiency_gamma is None
                          else str(r.efficiency_gamma),
                          "gamma_peak": [str(x) for x in r.gamma_peak]}
    return out


def _manifold(r, eqs, base, angles, speeds):
    """Torques over angle x speed, the damping bounds over the angles, and the angle of
    maximum shorted damping (bounded Brent on the derived ``b_short``, about the grid's
    best point)."""
    from scipy.optimize import minimize_scalar
    a, w = r.angle, r.speed
    cfg = [a] if a is not None else []
    angles = np.asarray(angles if a is not None else [np.nan], float)
    speeds = np.asarray(speeds, float)
    A, W = np.meshgrid(angles, speeds, indexing="ij")
    grid = (A, W) if a is not None else (W,)

    where = "" if a is None else f" over {a.name} in [{angles.min():g}, {angles.max():g}]"

    def fn(expr, args, what):
        return numeric(eqs.expand_parameters(expr), args, base, what + where)
    t_open = fn(r.torque_open, cfg + [w], "the torque with the leads open")(*grid)
    t_short = fn(r.torque_short, cfg + [w], "the torque with the leads shorted")(*grid)
    b_open = fn(r.damping_open, cfg, "the damping with the leads open")
    b_short = fn(r.damping_short, cfg, "the damping with the leads shorted")
    at = (lambda f, x: f(x)) if a is not None else (lambda f, x: f())
    bo = np.array([at(b_open, x) for x in angles], float)
    bs = np.array([at(b_short, x) for x in angles], float)
    out = {"angles": angles.tolist() if a is not None else [], "speeds": speeds.tolist(),
           "torque_open": t_open.tolist(), "torque_short": t_short.tolist(),
           "damping_open": bo.tolist(), "damping_short": bs.tolist(),
           "torque_range": [float(min(t_open.min(), t_short.min())),
                            float(max(t_open.max(), t_short.max()))]}
    for name, arr in (("leads open", bo), ("leads shorted", bs)):
        if np.any(arr < 0):
            raise AnalysisError(f"the damping with the {name} is negative ({arr.min():.6g}): "
                                "a resistance or a friction coefficient is negative, and the "
                                "analysis needs a passive model")
    if a is not None and len(angles) > 1:
        k = int(np.argmax(bs))
        lo, hi = angles[max(k - 1, 0)], angles[min(k + 1, len(angles) - 1)]
        best = minimize_scalar(lambda x: -b_short(x), bounds=(lo, hi), method="bounded",
                               options={"xatol": 1e-10})
        out["max_damping"] = {"angle": float(best.x), "damping_short": float(-best.fun),
                              "damping_open": float(b_open(best.x))}
    return out


def _efficiency(r, eqs, base, at, angles, n_gamma):
    """eta(gamma) at the model's angle, its peak (the closed-form stationary point when
    there is one in (0, 1), else bounded Brent), and the peak's range over ``angles``."""
    from scipy.optimize import minimize_scalar
    a, g = r.angle, r.gamma
    cfg = [a] if a is not None else []
    eta = numeric(eqs.expand_parameters(r.efficiency_gamma), [g] + cfg, base,
                  "the efficiency eta(gamma)")
    roots = []
    for x in r.gamma_peak:
        try:
            roots.append(numeric(eqs.expand_parameters(x), cfg, base))
        except AnalysisError:            # singular here: the search below decides
            pass

    def peak(th):
        curve = (lambda x: eta(x, th)) if a is not None else eta
        found = []
        for root in roots:
            try:
                v = root(th) if a is not None else root()
            except AnalysisError:        # a complex or singular stationary point
                continue
            if 0.0 < v < 1.0:
                found.append(v)
        if found:
            x = max(found, key=curve)
            return float(curve(x)), x
        best = minimize_scalar(lambda x: -curve(x), bounds=(0.0, 1.0), method="bounded",
                               options={"xatol": 1e-12})
        return float(-best.fun), float(best.x)
    gammas = np.linspace(0.0, 1.0, n_gamma)
    e, x = peak(at)
    out = {"angle_value": at, "gamma": gammas.tolist(),
           "eta": np.asarray(eta(gammas, at) if a is not None else eta(gammas),
                             float).tolist(),
           "peak": {"eta": e, "gamma": x}}
    if a is not None:
        peaks = [peak(th)[0] for th in angles]
        out["peak_over_angles"] = [float(min(peaks)), float(max(peaks))]
    return out


def _angle_value(eqs, a, values):
    if a is None:
        return None
    if a.name in values:
        return float(values[a.name])
    for s in eqs.states:
        if s.symbol == a:
            return float(numeric(eqs.expand_parameters(s.initial), [], values)())
    raise AnalysisError(f"no value for '{a.name}'")
