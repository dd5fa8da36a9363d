"""Switched bond graphs: one set of equations per mode, derived lazily.

Switches drive switched junctions. A mode is the tuple of switch states
(in the order of the model's ``switches``). For each mode reached, causality
is re-assigned and the equations re-derived (then cached). The
compiler turns each mode into the data the hybrid solver needs:

- the right-hand side over a *global* state vector: every storage's own
  state and every signal, then the energy integrals. A storage in
  derivative causality in a mode (e.g. an inductor whose current an open
  switch forces to zero) is slaved to its constraint there, and entering
  the mode resets it to that constraint. The energy this jump removes is
  booked in the ledger under ``jumps`` and reported to the user, never
  dropped;
- ``(A, b)`` and the quadratic power forms when the mode is affine;
- guard functions for autonomous switches (diodes), generated from the
  equations. A diode on a 1-junction conducts along its bonds' direction: on
  while its flow is positive, off while the net effort across it
  ``sum(sign*e)`` is negative.

Controlled switches follow a schedule: ``pwm`` (``frequency``, ``duty``,
``phase`` as a fraction of the period) or ``table`` (``times``, ``states``).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import sympy as sp

from .causality import assign_causality
from .cache import ModeCache
from .codegen import ParameterTable
from .elements import Role
from .equations import T, _Names, _parameters, derive_mode, sym
from .errors import CausalityConflict, DerivationError, ModelError, ModelErrors
from .expr import parse_expression
from .graph import build_graph
from .model import ModelSpec

__all__ = ["SwitchedModel", "ModeFunctions"]


@dataclass(frozen=True)
class ModeFunctions:
    """Numeric functions of one mode, all of ``(t, x, u, p)`` over the global state."""

    key: tuple
    energy: Callable                 # (x, p) -> total stored energy
    rhs: Callable
    jac: Callable
    affine: Callable | None          # (u, p) -> (A, b)
    quadratic: Callable | None       # (u, p) -> (Q, L, c)
    guards: tuple                    # (switch index, direction, g(t,x,u,p), grad(u,p)|None, d(u,p))
    reset: Callable | None           # (x, u, p) -> x, or None when no storage is slaved
    reset_affine: Callable | None    # (u, p) -> (R, r)
    observed: Callable
    observed_names: tuple
    derive_seconds: float
    from_cache: bool = False


class SwitchedModel:
    """A model with switches, compiled mode by mode.

    Parameters
    ----------
    spec : ModelSpec

    Examples
    --------
    >>> from bondgraph.model import Model
    >>> m = Model("rd"); m.parameters(E=1.0, R=1.0, L=1.0, Vf=0.0, Rd=0.1)
    >>> _ = m.Se("E", "E"); _ = m.junction1("j"); _ = m.R("R", "R"); _ = m.I("L", "L")
    >>> _ = m.junction1("d", switch="D"); _ = m.R("Rd", law="e = Vf + Rd*f")
    >>> _ = m.switch("D", "diode")
    >>> m.bonds("E -> j", "j -> R", "j -> L", "j -> d", "d -> Rd")
    >>> sm = SwitchedModel(m.spec())
    >>> sm.switch_names, sm.state_names
    (('D',), ('p_L',))
    """

    def __init__(self, spec: ModelSpec):
        self.spec = spec
        self.bg = build_graph(spec)
        self._check_switches()
        self.switch_names = tuple(w.name for w in spec.switches)
        self.controlled = tuple(w.kind in ("pwm", "table") for w in spec.switches)
        names = _Names(spec, self.bg)
        self.names = names
        self.parameters = _parameters(spec, names)
        self.table = ParameterTable.of(self.parameters)
        storages = [e for e in spec.elements if self.bg.etype(e.name).role is Role.STORAGE]
        self.storage_names = tuple(e.name for e in storages)
        self.x = tuple([sym(f"{self.bg.etype(e.name).state}_{e.name}") for e in storages] +
                       [sym(s.name) for s in spec.signals])
        self.state_names = tuple(s.name for s in self.x)
        self.supply_names = tuple(e.name for e in spec.elements
                                  if self.bg.etype(e.name).role is Role.SOURCE)
        self.input_names = tuple(k for k in self.supply_names if k in names.inputs)
        self.dissipator_names = tuple(e.name for e in spec.elements
                                      if self.bg.etype(e.name).role is Role.RESISTOR)
        self.ledger = tuple([(k, "supplied") for k in self.supply_names] +
                            [(k, "dissipated") for k in self.dissipator_names])
        self.u = tuple(names.inputs[k] for k in self.input_names)
        self._modes: dict[tuple, ModeFunctions] = {}
        from .simulation import structure_key
        self.cache = ModeCache(structure_key(spec))
        self._init_fns()

    # -- validation -----------------------------------------------------------
    def _check_switches(self):
        errors = []
        for w in self.spec.switches:
            driven = [e for e in self.spec.elements if e.switch == w.name]
            if not driven:
                errors.append(ModelError("switch drives no junction", source=w.source,
                                         element=w.name))
            if w.kind == "diode" and (len(driven) != 1 or driven[0].type != "1"):
                errors.append(ModelError("a diode switch must drive exactly one 1-junction",
                                         source=w.source, element=w.name))
            if w.kind == "pwm" and w.option("frequency") is None:
                errors.append(ModelError("pwm switch needs 'frequency'", source=w.source,
                                         element=w.name))
            if w.kind == "table" and len(w.option("times", ())) != len(w.option("states", ())):
                errors.append(ModelError("table switch needs 'times' and 'states' of equal "
                                         "length", source=w.source, element=w.name))
        if errors:
            raise ModelErrors(errors)

    def _num(self, value, w):
        """A switch option as a function of the parameter vector."""
        if isinstance(value, (int, float)):
            return lambda p: float(value)
        expr = parse_expression(str(value), self.names.params, source=w.source, element=w.name)
        return sp.lambdify((list(self.table.symbols),), expr, "numpy")

    def _init_fns(self):
        syms = list(self.table.symbols)
        x0 = []
        for name in self.storage_names:
            el = self.bg.element(name)
            x0.append(self.names.parse(el.initial, el) if el.initial else sp.Integer(0))
        for s in self.spec.signals:
            x0.append(self.names.parse(s.initial, s) if s.initial else sp.Integer(0))
        self._x0 = sp.lambdify((syms,), x0 or [0], "numpy")
        inputs = []
        for k in self.input_names:
            el = self.bg.element(k)
            inputs.append(self.names.parse(el.value, el))
        self._input_exprs = inputs
        self.time_varying_inputs = {u for u, v in zip(self.u, inputs) if v.has(T)}
        self._u = sp.lambdify((T, syms), inputs or [0], "numpy")

    # -- runtime data ---------------------------------------------------------
    def parameter_vector(self, overrides=None):
        return self.table.vector(overrides)

    def inputs(self, t, p):
        return np.asarray(self._u(t, p), dtype=float)[: len(self.u)]

    def initial_state(self, p):
        x = np.asarray(self._x0(p), dtype=float)[: len(self.x)]
        return np.concatenate([x, np.zeros(len(self.ledger))])

    def schedule(self, p) -> Callable:
        """``schedule(t0, t1) -> (times, states)`` over the controlled switches."""
        specs = [w for w, c in zip(self.spec.switches, self.controlled) if c]
        parts = []
        for w in specs:
            if w.kind == "pwm":
                f = self._num(w.option("frequency"), w)(p)
                duty = self._num(w.option("duty", 0.5), w)(p)
                phase = self._num(w.option("phase", 0.0), w)(p)
                if not (f > 0 and 0.0 <= duty <= 1.0):
                    raise ModelError(f"pwm needs frequency > 0 and 0 <= duty <= 1 "
                                     f"(got {f:g}, {duty:g})", source=w.source, element=w.name)
                parts.append(("pwm", 1.0 / f, duty, phase))
            else:
                times = [self._num(v, w)(p) for v in w.option("times")]
                states = [bool(self._num(v, w)(p)) for v in w.option("states")]
                parts.append(("table", np.asarray(times), np.asarray(states)))
        return lambda t0, t1: _merge_schedules(parts, t0, t1)

    # -- modes ----------------------------------------------------------------
    def describe(self, key) -> str:
        return "{" + ", ".join(f"{n}={'on' if v else 'off'}"
                               for n, v in zip(self.switch_names, key)) + "}"

    def mode(self, key) -> ModeFunctions:
        key = tuple(bool(v) for v in key)
        hit = self._modes.get(key)
        if hit is None:
            hit = self._modes[key] = self._derive(key)
        return hit

    @property
    def modes_derived(self) -> int:
        return len(self._modes)

    def _derive(self, key) -> ModeFunctions:
        t0 = time.perf_counter()
        cached = self.cache.load(key)
        if cached is None:
            funcs, meta = self._symbolic(key)
            self.cache.store(key, funcs, meta)
        else:
            funcs, meta = cached
        return _assemble(key, funcs, meta, time.perf_counter() - t0, cached is not None)

    def _symbolic(self, key):
        """Derive one mode and lambdify everything the solver needs."""
        modemap = dict(zip(self.switch_names, key))
        try:
            causality = assign_causality(self.bg, modemap)
        except CausalityConflict as exc:
            nodes = [n for n in (*exc.message.split("'")[1::2], *exc.elements)
                     if n in self.bg.graph and self.bg.element(n).type == "0"]
            hint = (f" (0-junction '{nodes[0]}' may float in this mode: when every bond "
                    "imposes its flow, nothing determines its effort; a leakage resistance to "
                    "ground fixes that)") if nodes else ""
            raise DerivationError(f"mode {self.describe(key)} has no valid causality: "
                                  f"{exc.message}{hint}", source=exc.source,
                                  element=exc.element) from None
        eq = derive_mode(self.bg, causality, modemap)
        own = {s.name: r for s, r in zip(eq.states, eq.rhs)}
        rates = []
        for name, x in zip(self.storage_names + tuple(s.name for s in self.spec.signals),
                           self.x):
            rates.append(eq.dependent[name][2] if name in eq.dependent else own[x.name])
        powers = [eq.supplies[k] for k in self.supply_names] + \
                 [eq.dissipators[k] for k in self.dissipator_names]
        x, u, ps = list(self.x), list(self.u), list(self.table.symbols)
        hidden = [sp.Dummy(s.name) if s in set(u) else s for s in ps]
        args = (T, x, u, hidden)
        n, m = len(x), len(powers)
        zero = {s: 0 for s in x}
        varying = self.time_varying_inputs

        def constant(e):
            return not (e.has(T) or e.has(*x) or (varying and e.has(*varying)))

        def fn(a, expr, cse=True):
            return sp.lambdify(a, expr, "numpy", cse=cse)

        f = sp.Matrix(rates + powers)
        Jx = f.jacobian(x) if n else sp.zeros(n + m, 0)
        funcs = {"rhs": fn(args, f), "jac": fn(args, Jx.row_join(sp.zeros(n + m, m)))}
        meta = {"n": n, "m": m, "affine": False, "quadratic": False}
        A = sp.Matrix(rates).jacobian(x) if n else sp.zeros(0, 0)
        b = sp.Matrix(rates).xreplace(zero)
        if all(constant(e) for e in list(A) + list(b)):
            funcs["affine"], meta["affine"] = fn((u, hidden), [A, b]), True
            Qs = [sp.hessian(P, x) / 2 for P in powers]
            Ls = [sp.Matrix([P]).jacobian(x).xreplace(zero) for P in powers]
            cs = [P.xreplace(zero) for P in powers]
            if n and all(constant(e) for M in Qs + Ls for e in M) and \
                    all(constant(c) for c in cs):
                funcs["quadratic"], meta["quadratic"] = fn((u, hidden), [Qs, Ls, cs]), True
        guards = []
        for i, w in enumerate(self.spec.switches):
            if w.kind != "diode":
                continue
            (j,) = [e.name for e in self.spec.elements if e.switch == w.name]
            if key[i]:
                g, direction = eq.observed[f"{j}.f"], -1
            else:
                g = sum((1 if d == "in" else -1) * eq.observed[f"{bd}.e"]
                        for bd, d in self.bg.bonds_of(j))
                direction = +1
            grad = sp.Matrix([g]).jacobian(x) if x else sp.zeros(1, 0)
            k = len(guards)
            funcs[f"guard{k}"] = fn(args, g, cse=False)
            is_affine = all(constant(e) for e in grad) and constant(g.xreplace(zero))
            if is_affine:
                funcs[f"guard{k}_c"] = fn((u, hidden), list(grad), cse=False)
                funcs[f"guard{k}_d"] = fn((u, hidden), g.xreplace(zero), cse=False)
            guards.append([i, direction, f"{w.name}.{'off' if key[i] else 'on'}", is_affine])
        meta["guards"] = guards
        meta["reset_idx"] = None
        if eq.dependent:
            targets = [(self.x.index(sym_), val) for _, (sym_, val, _) in eq.dependent.items()]
            meta["reset_idx"] = [i for i, _ in targets]
            funcs["reset"] = fn(args, [v for _, v in targets], cse=False)
            lin = [sp.Matrix([v]).jacobian(x) for _, v in targets]
            offs = [v.xreplace(zero) for _, v in targets]
            if all(constant(e) for row in lin for e in row) and all(constant(o) for o in offs):
                funcs["reset_rows"] = fn((u, hidden), [[*r] for r in lin], cse=False)
                funcs["reset_offs"] = fn((u, hidden), offs, cse=False)
        names = list(eq.observed)
        funcs["observed"] = fn(args, [eq.observed[k] for k in names])
        meta["observed"] = names
        energy = sum((e for _, e, _ in eq.energy_functions.values()), sp.Integer(0))
        funcs["energy"] = fn((x, hidden), energy, cse=False)
        return funcs, meta


def _assemble(key, funcs, meta, seconds, from_cache) -> ModeFunctions:
    """Wrap a mode's raw functions into the :class:`ModeFunctions` the driver uses."""
    n, m = meta["n"], meta["m"]

    def arrays(f):
        return lambda uu, p: tuple(np.asarray(v, float) for v in f(uu, p))

    affine = arrays(funcs["affine"]) if meta["affine"] else None
    quadratic = None
    if meta["quadratic"]:
        q_f = funcs["quadratic"]

        def quadratic(uu, p):
            Q, L, c = q_f(uu, p)
            return (np.asarray(Q, float).reshape(m, n, n), np.asarray(L, float).reshape(m, n),
                    np.asarray(c, float).reshape(m))
    guards = tuple((i, direction, funcs[f"guard{k}"],
                    funcs.get(f"guard{k}_c") if aff else None,
                    funcs.get(f"guard{k}_d") if aff else None, name)
                   for k, (i, direction, name, aff) in enumerate(meta["guards"]))
    reset = reset_affine = None
    idx = meta["reset_idx"]
    if idx is not None:
        vals = funcs["reset"]

        def reset(xx, uu, p, t=0.0):
            out = np.array(xx, dtype=float, copy=True)
            out[idx] = np.asarray(vals(t, out[:n], uu, p), dtype=float)
            return out
        if "reset_rows" in funcs:
            rows, offs = funcs["reset_rows"], funcs["reset_offs"]

            def reset_affine(uu, p):
                R, r = np.eye(n), np.zeros(n)
                R[idx] = np.asarray(rows(uu, p), dtype=float).reshape(len(idx), n)
                r[idx] = np.asarray(offs(uu, p), dtype=float)
                return R, r
    return ModeFunctions(key, funcs["energy"], funcs["rhs"], funcs["jac"], affine, quadratic,
                         guards, reset, reset_affine, funcs["observed"],
                         tuple(meta["observed"]), seconds, from_cache)


def _edges(part, t0, t1):
    """Edge times of one controlled switch and the state from each edge on."""
    if part[0] == "table":
        _, times, states = part
        return np.asarray(times, float), np.asarray(states, bool)
    _, period, duty, phase = part
    if duty in (0.0, 1.0):
        return np.array([-np.inf]), np.array([duty == 1.0])
    k = np.arange(math.floor((t0 - phase * period) / period) - 1,
                  math.ceil((t1 - phase * period) / period) + 2, dtype=float)
    on = (phase + k) * period
    times = np.column_stack([on, on + duty * period]).ravel()
    return times, np.tile([True, False], k.size)


def _merge_schedules(parts, t0, t1):
    """Union of the edges of every controlled switch, with the joint state from each on."""
    if not parts:
        return np.array([t0]), np.zeros((1, 0), bool)
    per = [_edges(part, t0, t1) for part in parts]
    edges = np.unique(np.concatenate([t for t, _ in per]))
    times = np.concatenate([[t0], edges[(edges > t0) & (edges <= t1)]])
    cols = []
    for et, es in per:
        i = np.searchsorted(et, times, side="right") - 1
        cols.append(np.where(i >= 0, es[np.maximum(i, 0)], False))
    return times, np.column_stack(cols)
