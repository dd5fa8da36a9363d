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
>>> r = regeneration(derive(knee_reduced()))
>>> (r.port, r.drive)
('V', 'tau_ext')
>>> r.damping_short
beq + keq**2/Rm
>>> r.efficiency_gamma
gamma*keq**2*(1 - gamma)/(Rm*beq + gamma*keq**2)
"""
from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np
import sympy as sp

from .analysis import AnalysisError, signal_expression, steady_state
from .equations import ModeEquations, sym
from .errors import Source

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
    efficiency_gamma: sp.Expr
    gamma_peak: tuple


def motor_port(eqs: ModeEquations, spec=None) -> tuple[str, str]:
    """``(port, drive)``: the two sources on either side of the model's one gyrator."""
    sources = [u.name for u in eqs.inputs if u.kind in SOURCES]
    if spec is None or len(sources) != 2:
        if len(sources) == 2:
            return sources[0], sources[1]
        raise AnalysisError(f"model '{eqs.name}': no motor port found ({len(sources)} "
                            "sources, expected an electrical and a mechanical one; name them: port, drive)")
    gys = [el for el in spec.elements if el.type == "GY"]
    if len(gys) != 1:
        raise AnalysisError(f"model '{eqs.name}': {len(gys)} gyrators; name the sources: "
                            "port, drive")
    g = nx.Graph()
    g.add_nodes_from(el.name for el in spec.elements)
    into = None
    for b in spec.bonds:
        if gys[0].name in (b.tail, b.head):
            if b.head == gys[0].name:
                into = b.tail
            continue
        g.add_edge(b.tail, b.head)
    side = nx.node_connected_component(g, into) if into is not None else set()
    port = [s for s in sources if s in side]
    if len(port) != 1:
        raise AnalysisError(f"model '{eqs.name}': no single source on the electrical side of "
                            f"gyrator '{gys[0].name}'; name them: port, drive")
    return port[0], next(s for s in sources if s != port[0])


def _kind(eqs, name):
    for u in eqs.inputs:
        if u.name == name:
            return u.kind
    raise AnalysisError(f"'{name}' is not a source of model '{eqs.name}'", element=name)


def _effort_flow(eqs, name):
    """``(the source's input signal, its conjugate)``: ``('V.e', 'V.f')`` for an Se."""
    return (f"{name}.e", f"{name}.f") if _kind(eqs, name) == "Se" else \
        (f"{name}.f", f"{name}.e")


def regeneration(eqs: ModeEquations, port: str | None = None, drive: str | None = None,
                 angle: str | None = None, spec=None) -> Regeneration:
    """Derive the regeneration quantities of ``eqs`` at the motor port ``(port, drive)``.

    Parameters
    ----------
    eqs : ModeEquations
    port, drive : str, optional
        The electrical and the mechanical source (default: :func:`motor_port`).
    angle : str, optional
        The configuration the grid runs over: a parameter or a state. Default: the
        model's one configuration state, if it has one.
    spec : ModelSpec, optional
        Lets :func:`motor_port` tell the sides of the gyrator apart.
    """
    if port is None or drive is None:
        p, d = motor_port(eqs, spec)
        port, drive = port or p, drive or d
    if port == drive:
        raise AnalysisError("the port and the drive must be two different sources")
    w, gamma = sym("omega"), sym("gamma")
    angle_sym = _angle(eqs, angle)
    d_in, d_out = _effort_flow(eqs, drive)
    p_in, p_out = _effort_flow(eqs, port)
    if not d_in.endswith(".e"):
        raise AnalysisError(f"drive '{drive}': an effort source (torque) is expected",
                            element=drive)
    speed = signal_expression(eqs, d_out)
    constant = [d_out] + [c for c, s in _coenergies(eqs) if not speed.has(s)]
    V = sym(port if port.isidentifier() else "V")

    open_ = steady_state(eqs, {d_out: w, p_out: 0}, constant)
    short = steady_state(eqs, {d_out: w, p_in: 0}, constant)
    t_open, t_short = tidy(open_[d_in]), tidy(short[d_in])
    v_open = tidy(open_[p_in])
    run = steady_state(eqs, {d_out: w, p_in: V}, constant)
    eta = tidy(run.efficiency(port, drive))
    along = {V: (1 - gamma) * v_open}
    absorbed = -run.power(port) if port in eqs.supplies else run.power(port)
    eta_g = tidy(_low_order(absorbed.xreplace(along), w) /
                 _low_order(run.power(drive).xreplace(along), w))
    return Regeneration(eqs, port, drive, w, gamma, angle_sym, t_open, t_short,
                        _slope(t_open, w), _slope(t_short, w), v_open, eta, eta_g,
                        _peak(eta_g, gamma))


def _angle(eqs, angle):
    if angle is not None:
        names = {p.name: p.symbol for p in eqs.parameters if p.definition is None}
        names.update({s.name: s.symbol for s in eqs.states})
        if angle not in names:
            raise AnalysisError(f"angle '{angle}': not a parameter or a state of model "
                                f"'{eqs.name}'", element=angle)
        return names[angle]
    config = [s.symbol for s in eqs.states if s.quantity == "signal"]
    return config[0] if len(config) == 1 else None


def _coenergies(eqs):
    out = []
    for s in eqs.states:
        if s.quantity in ("p", "q"):
            out.append((f"{s.element}.{'f' if s.quantity == 'p' else 'e'}", s.symbol))
    return out


TIDY_OPS = 150          # simplify expressions up to this size (the reduced knee's are ~10)


def tidy(expr):
    """``sympy.simplify`` (then ``factor``) when ``expr`` is small; large expressions (the
    full knee's, pages of sines) stay as derived: they are evaluated, not read."""
    expr = sp.sympify(expr)
    if sp.count_ops(expr) > TIDY_OPS:
        return expr
    s = sp.simplify(expr)
    f = sp.factor(s)
    return f if sp.count_ops(f) <= sp.count_ops(s) else s


def _slope(expr, w):
    return tidy(sp.diff(expr, w).xreplace({w: 0}))


def _low_order(power, w, orders=4):
    """The leading Taylor coefficient of ``power(omega)`` at rest (quasi-static limit:
    the efficiency is the ratio of the two powers' leading terms, both of order 2 here)."""
    d = power
    for k in range(1, orders + 1):
        d = sp.diff(d, w)
        c = d.xreplace({w: 0})
        if c != 0:
            return c / sp.factorial(k)
    raise AnalysisError("a power that vanishes to fourth order at rest")


def _peak(eta_g, gamma):
    """Stationary points of ``eta(gamma)``: roots of the numerator of its derivative
    (closed forms when ``eta`` is small enough to be read; else empty)."""
    if sp.count_ops(eta_g) > TIDY_OPS:
        return ()
    num, _ = sp.fraction(sp.together(sp.diff(eta_g, gamma)))
    return tuple(tidy(r) for r in sp.solve(num, gamma))


def numeric(expr, args, values):
    """``expr`` as a numpy function of ``args`` (symbols), the other symbols at ``values``
    (name -> float). Only dummy names reach the generated code."""
    expr = sp.sympify(expr)
    dummies = [sp.Dummy() for _ in args]
    subs = dict(zip(args, dummies))
    for s in expr.free_symbols:
        if s not in subs:
            if s.name not in values:
                raise AnalysisError(f"no value for '{s.name}'")
            subs[s] = sp.Float(values[s.name])
    f = sp.lambdify(dummies, expr.xreplace(subs), modules="numpy")
    return lambda *a: np.broadcast_to(np.asarray(f(*a), float),
                                      np.broadcast(*[np.asarray(x) for x in a]).shape) \
        if a else float(f())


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
        where = {el.name: el.source for el in spec.elements}
        where.update({p.name: p.source for p in spec.parameters if hasattr(p, "source")})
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
    out["efficiency"] = _efficiency(r, eqs, base, _angle_value(eqs, a, values),
                                    out["angles"], n_gamma)
    out["expressions"] = {"damping_open": str(r.damping_open),
                          "damping_short": str(r.damping_short),
                          "port_open_effort": str(r.port_open_effort),
                          "efficiency_gamma": str(r.efficiency_gamma),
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

    def fn(expr, args):
        return numeric(eqs.expand_parameters(expr), args, base)
    t_open, t_short = fn(r.torque_open, cfg + [w])(*grid), fn(r.torque_short, cfg + [w])(*grid)
    b_open, b_short = fn(r.damping_open, cfg), fn(r.damping_short, cfg)
    at = (lambda f, x: f(x)) if a is not None else (lambda f, x: f())
    bo = np.array([at(b_open, x) for x in angles], float)
    bs = np.array([at(b_short, x) for x in angles], float)
    for name, arr in (("torque (leads open)", t_open), ("torque (leads shorted)", t_short),
                      ("damping (leads open)", bo), ("damping (leads shorted)", bs)):
        bad = ~np.isfinite(arr)
        if bad.any():
            where = "" if a is None else \
                f" at {a.name} = {(A if arr.ndim == 2 else angles)[bad][0]:g}"
            raise AnalysisError(f"{name} is not finite{where}: the model is singular there")
    out = {"angles": angles.tolist() if a is not None else [], "speeds": speeds.tolist(),
           "torque_open": t_open.tolist(), "torque_short": t_short.tolist(),
           "damping_open": bo.tolist(), "damping_short": bs.tolist(),
           "torque_range": [float(min(t_open.min(), t_short.min())),
                            float(max(t_open.max(), t_short.max()))]}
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
    eta = numeric(eqs.expand_parameters(r.efficiency_gamma), [g] + cfg, base)
    roots = [numeric(eqs.expand_parameters(x), cfg, base) for x in r.gamma_peak]

    def peak(th):
        curve = (lambda x: eta(x, th)) if a is not None else eta
        found = []
        for root in roots:
            v = complex(root(th) if a is not None else root())
            if abs(v.imag) < 1e-12 and 0.0 < v.real < 1.0:
                found.append(v.real)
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
