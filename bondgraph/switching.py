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
  dropped. A storage slaved to a source in *every* mode (an inertia at an
  imposed speed; see :func:`~bondgraph.causality.source_fixed_storages`) is
  not carried at all: its energy is observed from its constraint;
- ``(A, b)`` and the quadratic power forms when the mode is affine;
- guard functions for autonomous switches (diodes), generated from the
  equations. A diode on a 1-junction conducts along its bonds' direction: on
  while its flow is positive, off while the net effort across it
  ``sum(sign*e)`` is negative.

Controlled switches follow a schedule: ``pwm`` (``frequency``, ``duty``,
``phase`` as a fraction of the period) or ``table`` (``times``, ``states``).
"""
from __future__ import annotations

from typing import Callable

import sympy as sp

from .causality import assign_causality, source_fixed_storages
from .codegen import ParameterTable, _order_derived
from .numcode import function_source
from .elements import Role
from .equations import T, _Names, _parameters, derive_mode, sym
from .errors import CausalityConflict, DerivationError, ModelError, ModelErrors
from .expr import parse_expression
from .graph import build_graph
from .model import ModelSpec, structure_key
from .runtime import ModeFunctions, SwitchedRuntime

__all__ = ["SwitchedModel", "ModeFunctions"]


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
        # slaved to a source in every mode (e.g. an inertia at imposed speed): not a state
        self.slaved = source_fixed_storages(self.bg)
        self._own_state = tuple(e.name for e in storages if e.name not in self.slaved)
        self.x = tuple([sym(f"{self.bg.etype(k).state}_{k}") for k in self._own_state] +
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
        self.runtime = SwitchedRuntime(*self._numeric_parts(), structure_key(spec),
                                       derive=self._symbolic)
        self.cache = self.runtime.cache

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

    def _option(self, value, w):
        """A switch option as an expression of the parameters."""
        if isinstance(value, (int, float)):
            return sp.Float(float(value))
        return parse_expression(str(value), self.names.params, source=w.source, element=w.name)

    def _numeric_parts(self):
        """``(meta, sources)`` of the :class:`SwitchedRuntime` (generated code, no sympy)."""
        syms = list(self.table.symbols)
        sources = {}
        derived = []
        for i, prm in enumerate(_order_derived(self.parameters)):
            derived.append(prm.name)
            sources[f"derived_{i}"] = function_source(f"derived_{i}", (syms,), prm.definition)
        x0 = []
        for name in self._own_state:
            el = self.bg.element(name)
            x0.append(self.names.parse(el.initial, el) if el.initial else sp.Integer(0))
        for s in self.spec.signals:
            x0.append(self.names.parse(s.initial, s) if s.initial else sp.Integer(0))
        sources["initial"] = function_source("initial", (syms,), x0 or [0])
        inputs = [self.names.parse(self.bg.element(k).value, self.bg.element(k))
                  for k in self.input_names]
        self.time_varying_inputs = {u for u, v in zip(self.u, inputs) if v.has(T)}
        sources["inputs"] = function_source("inputs", (T, syms), inputs or [0])
        switches = []
        for k, (w, ctrl) in enumerate(zip(self.spec.switches, self.controlled)):
            if not ctrl:
                continue
            if w.kind == "pwm":
                opts = {"frequency": w.option("frequency"), "duty": w.option("duty", 0.5),
                        "phase": w.option("phase", 0.0)}
            else:
                opts = {f"{col}{i}": v for col in ("times", "states")
                        for i, v in enumerate(w.option(col))}
            fns = {}
            for opt, value in opts.items():
                fns[opt] = f"sw{k}_{opt}"
                sources[fns[opt]] = function_source(fns[opt], (syms,), self._option(value, w))
            switches.append({"name": w.name, "kind": w.kind, "options": fns,
                             "source": [w.source.file, w.source.line],
                             "n_rows": len(w.option("times", ()))})
        meta = {"switch_names": list(self.switch_names), "controlled": list(self.controlled),
                "state_names": list(self.state_names), "storage_names": list(self.storage_names),
                "ledger": [list(e) for e in self.ledger], "parameters": list(self.table.names),
                "n_inputs": len(self.u), "time_varying": bool(self.time_varying_inputs),
                "derived": derived, "switches": switches}
        return meta, sources

    # -- runtime data (see SwitchedRuntime) ----------------------------------------
    def parameter_vector(self, overrides=None):
        """This model's numbers, then ``overrides`` (see ``SwitchedRuntime.parameter_vector``)."""
        return self.runtime.parameter_vector({**self.table.defaults, **(overrides or {})})

    def inputs(self, t, p):
        return self.runtime.inputs(t, p)

    def initial_state(self, p):
        return self.runtime.initial_state(p)

    def schedule(self, p) -> Callable:
        """``schedule(t0, t1) -> (times, states)`` over the controlled switches."""
        return self.runtime.schedule(p)

    # -- modes ----------------------------------------------------------------
    def describe(self, key) -> str:
        return self.runtime.describe(key)

    def mode(self, key) -> ModeFunctions:
        return self.runtime.mode(key)

    @property
    def modes_derived(self) -> int:
        return self.runtime.modes_derived

    @property
    def _modes(self):
        return self.runtime._modes

    def _symbolic(self, key):
        """Derive one mode; the source of every numeric function the solver needs."""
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
        missing = [k for k in self.slaved if k not in eq.dependent]
        if missing:                                  # pragma: no cover - by construction
            raise DerivationError(f"internal: {missing} not slaved in mode {self.describe(key)}")
        slaved = {eq.dependent[k][0]: eq.dependent[k][1] for k in self.slaved}
        own = {s.name: r for s, r in zip(eq.states, eq.rhs)}
        rates = []
        for name, x in zip(self._own_state + tuple(s.name for s in self.spec.signals),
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

        def fn(a, expr, cse=True):         # generated below, once all are known
            return a, expr, cse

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
        targets = [(self.x.index(sym_), val) for k, (sym_, val, _) in eq.dependent.items()
                   if k not in self.slaved]
        if targets:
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
        energy = energy.xreplace(slaved)
        funcs["energy"] = fn((x, hidden), energy, cse=False)
        return {name: function_source(name, *spec) for name, spec in funcs.items()}, meta
