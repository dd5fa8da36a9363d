"""The symbolic side of a model: each mode's equations, as generated numpy source.

A mode is the tuple of switch states, in the order of the model's
``switches``; a model without switches has one mode, ``()``. For each mode
reached, causality is assigned again and the equations derived again
(:mod:`bondgraph.equations`), then turned into the source of every numeric
function a solver needs:

- the right-hand side over a *global* state vector: the storages' own states
  and the signals, then one energy integral per source and per resistor. A
  storage in derivative causality in every mode is not carried at all: in a
  model without switches, each one; with switches, a storage slaved to a
  source (an inertia at an imposed speed, see
  :func:`~bondgraph.causality.source_fixed_storages`). A storage in derivative
  causality in only some modes is slaved to its constraint there, and
  entering such a mode resets it; the ledger books the energy that removes;
- ``(A, b)`` and the quadratic power forms when the mode is affine;
- every signal as a quadratic form over ``vech(y y^T)``, ``y = [x, 1]``, when it
  is one (exact window statistics);
- guards of the diodes, generated from the equations: a diode on a
  1-junction is on while its flow is positive, off while the net effort across
  it, ``sum(sign*e)``, is negative;
- validity checks: the symbolic decisions (divisors, loop matrices, inverse
  branches) re-checked at the run's own numbers.

Nothing here holds numbers: a :class:`SymbolicModel` is shared by every model
of the same structure, and each run brings its own values.

Examples
--------
>>> from bondgraph.model import Model
>>> m = Model("rd"); m.parameters(E=1.0, R=1.0, L=1.0, Vf=0.0, Rd=0.1)
>>> _ = m.Se("E", "E"); _ = m.junction1("j"); _ = m.R("R", "R"); _ = m.I("L", "L")
>>> _ = m.junction1("d", switch="D"); _ = m.R("Rd", law="e = Vf + Rd*f")
>>> _ = m.switch("D", "diode")
>>> m.bonds("E -> j", "j -> R", "j -> L", "j -> d", "d -> Rd")
>>> sm = SymbolicModel(m.spec())
>>> sm.switch_names, sm.state_names
(('D',), ('p_L',))
"""
from __future__ import annotations

import networkx as nx
import sympy as sp

from .causality import StorageCausality, assign_causality, source_fixed_storages
from .elements import Role
from .equations import InverseLaw, T, _Names, _parameters, _slope, derive_mode, signal_names, sym
from .errors import CausalityConflict, DerivationError, ModelError, ModelErrors
from .expr import parse_expression
from .graph import build_graph, state_name
from .model import ModelSpec
from .numcode import HELPERS, function_source
from .runtime import INVERSE_PROBES

__all__ = ["SymbolicModel", "order_derived"]


def order_derived(parameters):
    """Derived parameters (``definition`` set) in dependency order.

    Raises
    ------
    ModelError
        If they are defined in a cycle.
    """
    g = nx.DiGraph()
    defs = {p.symbol: p for p in parameters if p.definition is not None}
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


class SymbolicModel:
    """A model compiled mode by mode (see the module docstring).

    Parameters
    ----------
    spec : ModelSpec
        Only its structure is used; its numbers are never read.
    """

    def __init__(self, spec: ModelSpec):
        self.spec = spec
        self.bg = build_graph(spec)
        self._check_switches()
        self.switch_names = tuple(w.name for w in spec.switches)
        self.controlled = tuple(w.kind in ("pwm", "table") for w in spec.switches)
        self.names = _Names(spec, self.bg)
        self.parameters = _parameters(spec, self.names)
        self.psyms = tuple(p.symbol for p in self.parameters)
        storages = [e for e in spec.elements if self.bg.etype(e.name).role is Role.STORAGE]
        self.storage_names = tuple(e.name for e in storages)
        self.not_states = self._storages_without_state()
        self._own_state = tuple(e.name for e in storages if e.name not in self.not_states)
        self.x = tuple([sym(state_name(self.bg.element(k))) for k in self._own_state] +
                       [sym(s.name) for s in spec.signals])
        self.state_names = tuple(s.name for s in self.x)
        self.supply_names = tuple(e.name for e in spec.elements
                                  if self.bg.etype(e.name).role is Role.SOURCE)
        self.input_names = tuple(k for k in self.supply_names if k in self.names.inputs)
        self.dissipator_names = tuple(e.name for e in spec.elements
                                      if self.bg.etype(e.name).role is Role.RESISTOR)
        self.ledger = tuple([(k, "supplied") for k in self.supply_names] +
                            [(k, "dissipated") for k in self.dissipator_names])
        self.u = tuple(self.names.inputs[k] for k in self.input_names)
        self._input_values = [self.names.parse(self.bg.element(k).value, self.bg.element(k))
                              for k in self.input_names]
        self.time_varying_inputs = {u for u, v in zip(self.u, self._input_values) if v.has(T)}

    # -- structure ----------------------------------------------------------------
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

    def _storages_without_state(self) -> tuple[str, ...]:
        """Storages in derivative causality in every mode: without switches, those of the
        one mode; with switches, those slaved to a source."""
        if self.spec.switches:
            return source_fixed_storages(self.bg)
        c = assign_causality(self.bg, {})
        return tuple(k for k, v in c.storage.items() if v is StorageCausality.DERIVATIVE)

    def describe(self, key) -> str:
        return "{" + ", ".join(f"{n}={'on' if v else 'off'}"
                               for n, v in zip(self.switch_names, key)) + "}"

    # -- the runtime's numeric parts ------------------------------------------------
    def _option(self, value, w):
        """A switch option as an expression of the parameters."""
        if isinstance(value, (int, float)):
            return sp.Float(float(value))
        return parse_expression(str(value), self.names.params, source=w.source, element=w.name)

    def runtime_parts(self) -> tuple[dict, dict]:
        """``(meta, sources)`` of the :class:`~bondgraph.runtime.Runtime` (generated code)."""
        syms = list(self.psyms)
        sources = {}
        derived = []
        for i, prm in enumerate(order_derived(self.parameters)):
            derived.append(prm.name)
            sources[f"derived_{i}"] = function_source(f"derived_{i}", (syms,), prm.definition)
        x0 = []
        for name in self._own_state:
            el = self.bg.element(name)
            x0.append(self.names.parse(el.initial, el) if el.initial else sp.Integer(0))
        for s in self.spec.signals:
            x0.append(self.names.parse(s.initial, s) if s.initial else sp.Integer(0))
        sources["initial"] = function_source("initial", (syms,), x0 or [0])
        sources["inputs"] = function_source("inputs", (T, syms), self._input_values or [0])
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
                             "n_rows": len(w.option("times", ()))})
        meta = {"switch_names": list(self.switch_names), "controlled": list(self.controlled),
                "state_names": list(self.state_names), "storage_names": list(self.storage_names),
                "ledger": [list(e) for e in self.ledger],
                "parameters": [p.name for p in self.parameters],
                "n_inputs": len(self.u), "time_varying": bool(self.time_varying_inputs),
                "derived": derived, "switches": switches, "signals": list(signal_names(self.bg))}
        return meta, sources

    # -- one mode ---------------------------------------------------------------------
    def _causality(self, key):
        modemap = dict(zip(self.switch_names, key))
        try:
            return assign_causality(self.bg, modemap)
        except CausalityConflict as exc:
            if not self.spec.switches:
                raise
            nodes = [n for n in (*exc.message.split("'")[1::2], *exc.elements)
                     if n in self.bg.graph and self.bg.element(n).type == "0"]
            hint = (f" (0-junction '{nodes[0]}' may float in this mode: when every bond "
                    "imposes its flow, nothing determines its effort; a leakage resistance to "
                    "ground fixes that)") if nodes else ""
            raise DerivationError(f"mode {self.describe(key)} has no valid causality: "
                                  f"{exc.message}{hint}", source=exc.source,
                                  element=exc.element) from None

    def equations(self, key=()):
        """The :class:`~bondgraph.equations.ModeEquations` of mode ``key``."""
        key = tuple(bool(v) for v in key)
        return derive_mode(self.bg, self._causality(key), dict(zip(self.switch_names, key)))

    def derive(self, key):
        """Derive one mode: ``(sources, meta)``, the source of every numeric function."""
        eq = self.equations(key)
        missing = [k for k in self.not_states if k not in eq.dependent]
        if missing:                                  # pragma: no cover - by construction
            raise DerivationError(f"internal: {missing} not slaved in mode {self.describe(key)}")
        slaved = {eq.dependent[k][0]: eq.dependent[k][1] for k in self.not_states}
        own = {s.name: r for s, r in zip(eq.states, eq.rhs)}
        rates = []
        for name, x in zip(self._own_state + tuple(s.name for s in self.spec.signals), self.x):
            rates.append(eq.dependent[name][2] if name in eq.dependent else own[x.name])
        powers = [eq.supplies[k] for k in self.supply_names] + \
                 [eq.dissipators[k] for k in self.dissipator_names]
        x, u, ps = list(self.x), list(self.u), list(self.psyms)
        args = (T, x, u, ps)
        n, m = len(x), len(powers)
        zero = {s: 0 for s in x}
        varying = self.time_varying_inputs

        def constant(e):
            return not (e.has(T) or e.has(*x) or (varying and e.has(*varying)))

        funcs = {}

        def fn(name, a, expr, cse=True):
            funcs[name] = (a, expr, cse)

        f = sp.Matrix(rates + powers)
        Jx = f.jacobian(x) if n else sp.zeros(n + m, 0)
        fn("rhs", args, f)
        fn("jac", args, Jx.row_join(sp.zeros(n + m, m)))
        meta = {"n": n, "m": m, "affine": False, "quadratic": False}
        A = sp.Matrix(rates).jacobian(x) if n else sp.zeros(0, 0)
        b = sp.Matrix(rates).xreplace(zero)
        if all(constant(e) for e in list(A) + list(b)):
            fn("affine", (u, ps), [A, b])
            meta["affine"] = True
            Qs = [sp.hessian(P, x) / 2 for P in powers] if n else []
            Ls = [sp.Matrix([P]).jacobian(x).xreplace(zero) for P in powers] if n else []
            cs = [P.xreplace(zero) for P in powers]
            if n and all(constant(e) for M in Qs + Ls for e in M) and \
                    all(constant(c) for c in cs):
                fn("quadratic", (u, ps), [Qs, Ls, cs])
                meta["quadratic"] = True
        meta["guards"] = self._guards(key, eq, x, zero, constant, fn, args, u, ps)
        meta["reset_idx"] = None
        targets = [(self.x.index(sym_), val) for k, (sym_, val, _) in eq.dependent.items()
                   if k not in self.not_states]
        if targets:
            meta["reset_idx"] = [i for i, _ in targets]
            fn("reset", args, [v for _, v in targets], cse=False)
            lin = [sp.Matrix([v]).jacobian(x) for _, v in targets]
            offs = [v.xreplace(zero) for _, v in targets]
            if all(constant(e) for row in lin for e in row) and all(constant(o) for o in offs):
                fn("reset_rows", (u, ps), [[*r] for r in lin], cse=False)
                fn("reset_offs", (u, ps), offs, cse=False)
        names = list(eq.observed)
        fn("observed", args, [eq.observed[k] for k in names])
        meta["observed"] = names
        if meta["affine"]:
            meta["forms"] = self._forms(eq, names, x, constant, fn, u, ps)
        energy = sum((e for _, e, _ in eq.energy_functions.values()), sp.Integer(0))
        fn("energy", (x, u, ps), energy.xreplace(slaved), cse=False)
        meta["checks"] = self._checks(eq, fn, constant, u, ps)
        meta["inverse_laws"] = self._inverse_laws(funcs)
        sources = {name: function_source(name, *spec) for name, spec in funcs.items()}
        return _helpers_once(sources), meta

    def _inverse_laws(self, funcs):
        """``[index, element, variable, given]`` of every law the mode's code inverts
        numerically (:class:`~bondgraph.equations.InverseLaw`), for the runtime's reports:
        generated code names an element by its index only."""
        found = {}
        for _, expr, _ in funcs.values():
            stack = [expr]
            while stack:
                e = stack.pop()
                if isinstance(e, (list, tuple)):
                    stack.extend(e)
                elif isinstance(e, sp.MatrixBase):
                    stack.extend(list(e))
                elif isinstance(e, sp.Basic):
                    for node in e.atoms(InverseLaw):
                        found[node.index] = node
        out = []
        for k in sorted(found):
            node = found[k]
            el = self.spec.elements[k]
            var = str(node.law[0].name)
            given = {"C": "e", "I": "f"}.get(el.type) or ("e" if var == "f" else "f")
            out.append([k, node.element, var, given])
        return out

    def _guards(self, key, eq, x, zero, constant, fn, args, u, ps):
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
            fn(f"guard{k}", args, g, cse=False)
            is_affine = all(constant(e) for e in grad) and constant(g.xreplace(zero))
            if is_affine:
                fn(f"guard{k}_c", (u, ps), list(grad), cse=False)
                fn(f"guard{k}_d", (u, ps), g.xreplace(zero), cse=False)
            guards.append([i, direction, f"{w.name}.{'off' if key[i] else 'on'}", is_affine])
        return guards

    def _forms(self, eq, names, x, constant, fn, u, ps):
        """Signals that are quadratic forms over ``vech(y y^T)``, ``y = [x, 1]``: the
        generated ``forms(u, p)`` returns their coefficient rows; returns their indices."""
        n = len(x)
        zero = {s: 0 for s in x}
        rows, keep, seen = [], [], {}
        for k, name in enumerate(names):
            g = eq.observed[name]
            if g not in seen:
                seen[g] = _quadratic_coefficients(g, x, zero, constant, n)
            if seen[g] is not None:
                rows.append(seen[g])
                keep.append(k)
        fn("forms", (u, ps), sp.Matrix(rows) if rows else [0])
        return keep

    def _checks(self, eq, fn, constant, u, ps):
        """Generated functions of ``(u, p)`` for the checks that depend on no state."""
        out = []
        for c in eq.checks:
            if c.kind == "inverse":
                sol, g, var, y = c.expr
                if not all(constant(e) for e in (sol.xreplace({y: 0}), g.xreplace({var: 0}))):
                    continue
                expr = [g.xreplace({var: sol.xreplace({y: v})}) - v for v in INVERSE_PROBES]
            elif c.kind == "monotone":
                g, var = c.expr
                slope = _slope(g, var)
                if not constant(slope.xreplace({var: 0})) or slope.has(T):
                    continue
                with sp.evaluate(False):      # sqrt(-0.23) is NaN in the code, not complex
                    expr = [slope.xreplace({var: sp.Float(v)}) for v in INVERSE_PROBES]
            elif c.kind == "solution":
                if not all(constant(e) for e in c.expr):
                    continue
                expr = list(c.expr)
            else:
                expr = c.expr
                parts = list(expr) if isinstance(expr, sp.MatrixBase) else [expr]
                if not all(constant(e) for e in parts):
                    continue
            k = len(out)
            fn(f"check{k}", (u, ps), expr, cse=False)
            out.append([c.kind, c.element, c.what])
        return out


def _helpers_once(sources):
    """A mode's sources with each helper of :data:`~bondgraph.numcode.HELPERS` kept in the
    first function that calls it only: they are compiled into one namespace."""
    for text in HELPERS.values():
        head = text + "\n\n"
        first = True
        for name, src in sources.items():
            if head in src:
                if not first:
                    sources[name] = src.replace(head, "", 1)
                first = False
    return sources


def _quadratic_coefficients(g, x, zero, constant, n):
    """Coefficients of ``g`` over ``vech(y y^T)``, ``y = [x, 1]`` (row by row, upper
    triangle), or None if ``g`` is not a quadratic form with constant coefficients."""
    c0 = g.xreplace(zero)
    grad = [sp.diff(g, s) for s in x]
    lin = [gi.xreplace(zero) for gi in grad]
    hess = [[sp.diff(gi, s) for s in x] for gi in grad]
    if not (constant(c0) and all(constant(v) for v in lin) and
            all(constant(h) for row in hess for h in row)):
        return None
    out = []
    for i in range(n + 1):
        for j in range(i, n + 1):
            if j < n:
                out.append(hess[i][i] / 2 if i == j else hess[i][j])
            elif i < n:
                out.append(lin[i])
            else:
                out.append(c0)
    return out
