"""Causal state equations of one mode, derived with sympy.

From a causal bond graph, every element contributes explicit assignments
(its causal outputs in terms of its inputs). They are ordered by their
dependency graph; strongly connected blocks are algebraic loops, solved in
closed form when linear. Storages in derivative causality contribute no
state: their time derivative is eliminated, which yields the implicit form
``E(x) dx/dt = f(x, u)`` (kept) and its explicit solution ``rhs``.

Everything else is *observed*: bond efforts and flows, element efforts,
flows and powers, and stored energies, as expressions of states and inputs.

Examples
--------
>>> from bondgraph.model import Model
>>> m = Model("rl"); m.parameters(V=2.0, R=1.0, L=0.5)
>>> _ = m.Se("V", "V"); _ = m.R("R", "R"); _ = m.I("L", "L"); _ = m.junction1("j")
>>> m.bonds("V -> j", "j -> R", "j -> L")
>>> eq = derive(m.spec())
>>> eq.rhs[0]
V.e - R*p_L/L
>>> sp.expand(eq.observed["R.p"])
R*p_L**2/L**2
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import networkx as nx
import numpy as np
import sympy as sp

from .causality import Causality, StorageCausality, assign_causality, check_initial
from .elements import Role
from .errors import AlgebraicLoopError, DerivationError
from .expr import names_in, parse_assignment, parse_expression
from .graph import TIME, BondGraph, build_graph, input_name
from .model import ModelSpec

__all__ = ["State", "Input", "Parameter", "Check", "ModeEquations", "derive", "derive_mode",
           "signal_names", "sym", "T"]


def sym(name: str) -> sp.Symbol:
    """The symbol of a model name (all model quantities are real)."""
    return sp.Symbol(name, real=True)


T = sym(TIME)


@dataclass(frozen=True)
class State:
    name: str
    symbol: sp.Symbol
    element: str
    quantity: str          # "p" (momentum), "q" (displacement) or "signal"
    initial: sp.Expr


@dataclass(frozen=True)
class Input:
    name: str
    symbol: sp.Symbol
    kind: str              # "Se" or "Sf"
    value: sp.Expr         # in t and parameters


@dataclass(frozen=True)
class Parameter:
    name: str
    symbol: sp.Symbol
    value: float | None    # a number, or None when defined by an expression
    definition: sp.Expr | None = None


@dataclass(frozen=True)
class Check:
    """A condition on the run's own numbers under which a symbolic decision holds.

    ``kind`` is ``"nonzero"`` (``expr`` is a divisor), ``"regular"`` (``expr`` is the
    square matrix of a linear algebraic loop, or ``E`` of derivative causality, that was
    solved symbolically) or ``"inverse"`` (``expr = (sol, g, var, y)``: the branch ``sol(y)``
    chosen as the inverse of the law ``y = g(var)``).
    """

    kind: str
    expr: object
    element: str
    what: str


@dataclass(frozen=True)
class ModeEquations:
    """State equations of one mode: ``E dx/dt = f`` and ``dx/dt = rhs``.

    ``supplies`` / ``dissipators`` map element names to the power they
    deliver / dissipate; ``storages`` maps names to stored energy; all are
    expressions of states, inputs and parameters.
    """

    name: str
    mode: Mapping[str, bool]
    states: tuple[State, ...]
    inputs: tuple[Input, ...]
    parameters: tuple[Parameter, ...]
    E: sp.Matrix
    f: sp.Matrix
    rhs: sp.Matrix
    observed: Mapping[str, sp.Expr]
    supplies: Mapping[str, sp.Expr]
    dissipators: Mapping[str, sp.Expr]
    storages: Mapping[str, sp.Expr]
    causality: Causality
    derivative_storages: tuple[str, ...] = ()
    algebraic_loops: tuple[tuple[str, ...], ...] = ()
    constraints: Mapping[str, sp.Expr] = field(default_factory=dict)
    #: derivative-causality storages: name -> (own state symbol, its value, its rate)
    dependent: Mapping[str, tuple] = field(default_factory=dict)
    #: every storage: name -> (own state symbol, stored energy in it, initial value)
    energy_functions: Mapping[str, tuple] = field(default_factory=dict)
    #: conditions on the numbers under which this derivation holds (see :class:`Check`)
    checks: tuple[Check, ...] = ()

    @property
    def x(self):
        return [s.symbol for s in self.states]

    @property
    def u(self):
        return [i.symbol for i in self.inputs]

    def expand_parameters(self, expr):
        """Replace derived parameters by their definitions, recursively."""
        defs = {p.symbol: p.definition for p in self.parameters if p.definition is not None}
        for _ in range(len(defs) + 1):
            new = _expr(expr).xreplace(defs)
            if new == expr:
                break
            expr = new
        return expr


def derive(spec_or_graph, mode: Mapping[str, bool] | None = None) -> ModeEquations:
    """Validate, assign causality and derive the equations of ``mode``."""
    bg = spec_or_graph if isinstance(spec_or_graph, BondGraph) else build_graph(spec_or_graph)
    return derive_mode(bg, assign_causality(bg, mode), mode or {})


class _Names:
    """Symbols of parameters, signals and inputs, and the expression parser over them."""

    def __init__(self, spec: ModelSpec, bg: BondGraph):
        self.params = {p.name: sym(p.name) for p in spec.parameters}
        self.signals = {s.name: sym(s.name) for s in spec.signals}
        # a source's input is its own effort or flow ('V.e'): never the parameter 'V'
        self.inputs = {e.name: sym(input_name(e)) for e in spec.elements
                       if bg.etype(e.name).role is Role.SOURCE
                       and not (set(names_in(e.value)) & {s.name for s in spec.signals})}

    def parse(self, text, el, extra=None):
        names = {**self.params, **self.signals, TIME: T, **(extra or {})}
        return parse_expression(text, names, source=el.source, element=el.name)


def derive_mode(bg: BondGraph, causality: Causality, mode: Mapping[str, bool],
                moduli: Mapping[str, sp.Expr] | None = None) -> ModeEquations:
    """Derive the equations of one mode from a causal bond graph.

    ``moduli`` optionally maps two-port names to sympy expressions that stand for their
    parsed modulus (e.g. an undefined function ``k_theta(theta_k)``, so that printed
    equations keep the modulus as one name, :mod:`bondgraph.paperform`); never text.

    Raises
    ------
    AlgebraicLoopError
        If an algebraic loop is nonlinear without a unique closed-form solution,
        or singular.
    DerivationError
        If a derivative-causality storage depends on itself.
    """
    spec = bg.spec
    nm = _Names(spec, bg)
    parameters = _parameters(spec, nm)
    eff = causality.effort_to
    E_ = {b: sym(f"{b}.e") for b in bg.graph.graph["bond_order"]}
    F_ = {b: sym(f"{b}.f") for b in bg.graph.graph["bond_order"]}
    assign: dict[sp.Symbol, tuple[sp.Expr, str]] = {}
    states, xdot, psi, dsym = [], {}, {}, {}
    inputs, supplies, dissipators, storages, elem_vars = [], {}, {}, {}, {}
    energy_fns, dep_state = {}, {}
    checks: list[Check] = []

    def put(var, expr, who):
        assign[var] = (_expr(expr), who)

    def divisor(expr, el, what):
        if not (expr.is_number and expr != 0):
            checks.append(Check("nonzero", expr, el.name, what))
        return expr

    for el in spec.elements:
        et = bg.etype(el.name)
        bonds = bg.bonds_of(el.name)
        if et.ports == 1:
            (b, d), = bonds
            s = 1 if d == "in" else -1
            e, f = E_[b], s * F_[b]
            elem_vars[el.name] = (e, f if et.role is not Role.SOURCE else -f)
        if et.role is Role.SOURCE:
            value = nm.parse(el.value, el)
            if nm.signals and value.has(*nm.signals.values()):
                u = value                  # modulated source: part of the equations
            else:
                u = nm.inputs[el.name]
                inputs.append(Input(el.name, u, el.type, value))
            if el.type == "Se":
                put(E_[b], u, el.name)
            else:
                put(F_[b], -s * u, el.name)
            supplies[el.name] = -s * E_[b] * F_[b]
        elif et.role is Role.RESISTOR:
            receives_flow = eff[b] != el.name
            if el.law is None:
                r = nm.parse(el.value, el)
                put(*((E_[b], r * f) if receives_flow else
                      (F_[b], s * E_[b] / divisor(r, el, "its resistance"))), el.name)
            else:
                ev, fv = sp.Dummy("e"), sp.Dummy("f")
                lhs, g = parse_assignment(el.law, {**nm.params, **nm.signals, "e": ev, "f": fv},
                                          targets={"e", "f"}, source=el.source,
                                          element=el.name)
                want = "e" if receives_flow else "f"
                if lhs != want:     # law gives lhs(other); causality needs other(lhs)
                    g = _invert(g, fv if lhs == "e" else ev, ev if lhs == "e" else fv, el,
                                checks)
                if want == "e":
                    put(E_[b], g.xreplace({fv: f}), el.name)
                else:
                    put(F_[b], s * g.xreplace({ev: e}), el.name)
            dissipators[el.name] = e * f
        elif et.role is Role.STORAGE:
            qty = et.state
            x = sym(f"{qty}_{el.name}")
            var, conj = (F_[b], E_[b]) if el.type == "I" else (E_[b], F_[b])
            own = f if el.type == "I" else e       # the co-energy variable of the element
            flow_like = F_[b] if el.type == "I" else E_[b]
            if el.law is None:
                k = nm.parse(el.value, el)
                law = x / divisor(k, el, "its value")
            else:
                _, law = parse_assignment(el.law, {**nm.params, **nm.signals, qty: x},
                                          targets=set(et.law_targets), source=el.source,
                                          element=el.name)
            energy = sp.integrate(law, (x, 0, x)) if el.law is not None else x**2 / (2 * k)
            initial = nm.parse(el.initial, el) if el.initial else sp.Integer(0)
            energy_fns[el.name] = (x, energy, initial)
            if causality.storage[el.name] is StorageCausality.INTEGRAL:
                states.append(State(x.name, x, el.name, qty, initial))
                put(flow_like, (s if el.type == "I" else 1) * law, el.name)
                xdot[x] = conj if el.type == "I" else s * conj
                storages[el.name] = energy
            else:
                check_initial(bg, el)
                x_of_own = _solve_state(law, x, own, el)
                D = sp.Dummy(f"d{x.name}")
                dsym[el.name] = D
                dep_state[el.name] = x
                psi[el.name] = x_of_own
                put(conj, (1 if el.type == "I" else s) * D, el.name)
                storages[el.name] = energy.xreplace({x: x_of_own})
        elif et.role is Role.TWO_PORT:
            (a, _), (c, _) = sorted(bonds, key=lambda kv: kv[1] != "in")
            m = moduli[el.name] if moduli and el.name in moduli else nm.parse(el.modulus, el)
            into = eff[a] == el.name
            if into:                       # this causality divides by the modulus
                divisor(m, el, "its modulus")
            if el.type in ("TF", "MTF"):
                pairs = ((E_[c], E_[a] / m), (F_[a], F_[c] / m)) if into else \
                    ((E_[a], m * E_[c]), (F_[c], m * F_[a]))
            else:
                pairs = ((F_[c], E_[a] / m), (F_[a], E_[c] / m)) if into else \
                    ((E_[a], m * F_[c]), (E_[c], m * F_[a]))
            for var, expr in pairs:
                put(var, expr, el.name)
            elem_vars[el.name] = (E_[a], F_[a], E_[c], F_[c])
        else:
            _junction(el, bonds, eff, E_, F_, mode, put)

    loops = []
    values = _solve_assignments(assign, loops, checks)
    sub = lambda ex: _expr(ex).xreplace(values)  # noqa: E731
    x_list = [st.symbol for st in states]
    for sig in spec.signals:
        target = bg.element(sig.integral_of)
        if target.type == "1":
            b0 = bg.bonds_of(target.name)[0][0]
            flow = F_[b0]
        else:
            flow = elem_vars[target.name][1]
        initial = nm.parse(sig.initial, sig) if sig.initial else sp.Integer(0)
        states.append(State(sig.name, nm.signals[sig.name], sig.integral_of, "signal", initial))
        xdot[nm.signals[sig.name]] = flow
        x_list.append(nm.signals[sig.name])

    G = sp.Matrix(len(x_list), 1, [sub(xdot[x]) for x in x_list])
    Ds = list(dsym.values())
    if Ds:
        J = sp.zeros(len(Ds), len(x_list))
        w = sp.zeros(len(Ds), 1)
        for i, (name, D) in enumerate(dsym.items()):
            Psi = sub(psi[name])
            if Psi.has(*Ds):
                raise DerivationError("storage in derivative causality depends on its own "
                                      "rate (an ill-posed model)", element=name,
                                      source=bg.element(name).source)
            if x_list:
                J[i, :] = sp.Matrix([Psi]).jacobian(x_list)
            w[i] = sp.diff(Psi, T) + sum(sp.diff(Psi, inp.symbol) * sp.diff(inp.value, T)
                                         for inp in inputs)
        GD = G.jacobian(Ds) if x_list else sp.zeros(0, len(Ds))
        if any(sp.diff(GD, D) != sp.zeros(*GD.shape) for D in Ds):
            raise DerivationError("derivative causality enters the state equations "
                                  "nonlinearly; this is not supported",
                                  element=next(iter(dsym)))
        G0 = G.xreplace({D: 0 for D in Ds})
        Emat = sp.eye(len(x_list)) - GD * J
        fvec = G0 + GD * w
        if Emat != sp.eye(len(x_list)):
            checks.append(Check("regular", Emat, next(iter(dsym)),
                                "the storages in derivative causality"))
            rhs = Emat.LUsolve(fvec)
        else:
            rhs = fvec
        rhs = rhs.applyfunc(lambda ex: sp.factor_terms(sp.together(ex)))
        Dval = {D: (J * rhs + w)[i] for i, D in enumerate(Ds)}
    else:
        Emat, fvec, rhs, Dval = sp.eye(len(x_list)), G, G, {}
    final = lambda ex: sub(ex).xreplace(Dval)  # noqa: E731

    observed = {}
    for b in bg.graph.graph["bond_order"]:
        observed[f"{b}.e"] = final(E_[b])
        observed[f"{b}.f"] = final(F_[b])
    for name, ev in elem_vars.items():
        if len(ev) == 2:
            observed[f"{name}.e"], observed[f"{name}.f"] = final(ev[0]), final(ev[1])
            observed[f"{name}.p"] = observed[f"{name}.e"] * observed[f"{name}.f"]
        else:
            for key, v in zip(("e1", "f1", "e2", "f2"), ev):
                observed[f"{name}.{key}"] = final(v)
            observed[f"{name}.p"] = observed[f"{name}.e1"] * observed[f"{name}.f1"]
    for el in spec.elements:
        if el.type in ("0", "1"):
            b0 = bg.bonds_of(el.name)[0][0]
            key = "e" if el.type == "0" else "f"
            observed[f"{el.name}.{key}"] = observed[f"{b0}.{key}"]
    for name, energy in storages.items():
        observed[f"{name}.E"] = final(energy)
    return ModeEquations(
        name=spec.name, mode=MappingProxyType(dict(mode)), states=tuple(states),
        inputs=tuple(inputs), parameters=parameters, E=Emat, f=fvec, rhs=rhs,
        observed=MappingProxyType(observed),
        supplies=MappingProxyType({k: final(v) for k, v in supplies.items()}),
        dissipators=MappingProxyType({k: final(v) for k, v in dissipators.items()}),
        storages=MappingProxyType({k: final(v) for k, v in storages.items()}),
        causality=causality, derivative_storages=tuple(dsym),
        algebraic_loops=tuple(loops),
        constraints=MappingProxyType({k: final(v) for k, v in psi.items()}),
        dependent=MappingProxyType({k: (dep_state[k], final(psi[k]), Dval[dsym[k]])
                                    for k in dsym}),
        energy_functions=MappingProxyType(energy_fns),
        checks=tuple(Check(c.kind, _final_check(c, final), c.element, c.what)
                     for c in checks))


def _final_check(c, final):
    """A check's expression in states, inputs and parameters (bond variables removed)."""
    if c.kind == "nonzero":
        return final(c.expr)
    if c.kind == "regular":
        return c.expr.applyfunc(final)
    return c.expr


def signal_names(bg: BondGraph) -> tuple[str, ...]:
    """Names of the observed signals of every mode, in :func:`derive_mode`'s order: bond
    efforts and flows, element efforts, flows and powers (two-ports: both ports), the
    junctions' common effort or flow, the storages' energies."""
    out = []
    for b in bg.graph.graph["bond_order"]:
        out += [f"{b}.e", f"{b}.f"]
    for el in bg.spec.elements:
        ports = bg.etype(el.name).ports
        if ports == 1:
            out += [f"{el.name}.e", f"{el.name}.f", f"{el.name}.p"]
        elif ports == 2:
            out += [f"{el.name}.{k}" for k in ("e1", "f1", "e2", "f2", "p")]
    for el in bg.spec.elements:
        if el.type in ("0", "1"):
            out.append(f"{el.name}.{'e' if el.type == '0' else 'f'}")
    out += [f"{el.name}.E" for el in bg.spec.elements
            if bg.etype(el.name).role is Role.STORAGE]
    return tuple(out)


def _expr(value) -> sp.Expr:
    """A sympy expression from an internal value; never from text (that is expr.py's job)."""
    if isinstance(value, sp.Basic):
        return value
    if isinstance(value, int) and not isinstance(value, bool):
        return sp.Integer(value)
    raise TypeError(f"internal error: {type(value).__name__} where an expression was expected")


def _parameters(spec, nm) -> tuple[Parameter, ...]:
    out = []
    for p in spec.parameters:
        if isinstance(p.value, float):
            out.append(Parameter(p.name, nm.params[p.name], p.value))
        else:
            expr = parse_expression(p.value, nm.params, source=p.source, element=p.name)
            out.append(Parameter(p.name, nm.params[p.name], None, expr))
    return tuple(out)


def _junction(el, bonds, eff, E_, F_, mode, put):
    sign = {b: (1 if d == "in" else -1) for b, d in bonds}
    common, summed = (E_, F_) if el.type == "0" else (F_, E_)
    if el.switch is not None and not mode.get(el.switch, True):
        for b, _ in bonds:          # off: zero effort (0) or zero flow (1) on every bond
            put(common[b], 0, el.name)
        return
    inward = el.type == "0"
    (c,) = [b for b, _ in bonds if (eff[b] == el.name) == inward]
    for b, _ in bonds:
        if b != c:
            put(common[b], common[c], el.name)
    put(summed[c], -sign[c] * sp.Add(*[sign[b] * summed[b] for b, _ in bonds if b != c]),
        el.name)


def _solve_assignments(assign, loops, checks) -> dict:
    """Order the assignments; solve algebraic loops (strongly connected blocks)."""
    dep = nx.DiGraph()
    dep.add_nodes_from(assign)
    for var, (expr, _) in assign.items():
        for s in expr.free_symbols:
            if s in assign:
                dep.add_edge(s, var)
    cond = nx.condensation(dep)
    values = {}
    for block in nx.topological_sort(cond):
        members = sorted(cond.nodes[block]["members"], key=str)
        if len(members) == 1 and not dep.has_edge(members[0], members[0]):
            v = members[0]
            values[v] = assign[v][0].xreplace(values)
            continue
        who = tuple(dict.fromkeys(assign[v][1] for v in members))
        loops.append(who)
        eqs = [v - assign[v][0].xreplace(values) for v in members]
        try:
            A, rhs = sp.linear_eq_to_matrix(eqs, members)
        except (sp.PolynomialError, ValueError, NotImplementedError):
            A = None
        if A is not None:
            if _singular(A):
                raise AlgebraicLoopError("singular algebraic loop (the loop's equations "
                                         f"are dependent) through {', '.join(who)}",
                                         element=who[0])
            checks.append(Check("regular", A.xreplace(values), who[0],
                                f"the algebraic loop through {', '.join(who)}"))
            sol = A.LUsolve(rhs)
            for v, ex in zip(members, sol):
                values[v] = sp.cancel(ex)        # expanded: no (R + r) - R cancellation
            continue
        try:
            sols = sp.solve(eqs, members, dict=True)
        except NotImplementedError:
            sols = []
        if len(sols) != 1:
            raise AlgebraicLoopError(
                f"nonlinear algebraic loop through {', '.join(who)} has "
                f"{'no' if not sols else len(sols)} closed-form solution"
                f"{'' if len(sols) == 1 else 's'}; add a storage element to break it",
                element=who[0])
        values.update(sols[0])
    return values


def _singular(A) -> bool:
    """``det(A) == 0`` identically. A clearly regular matrix at a generic point of its
    symbols settles it without the symbolic determinant (slow on resistor networks)."""
    free = sorted(A.free_symbols, key=str)
    point = {s: 0.5 + 0.6180339887 * ((7 * j + 3) % 11) / 11 for j, s in enumerate(free)}
    try:
        M = np.array(A.xreplace(point).evalf(), dtype=complex)
        if np.linalg.cond(M) < 1e8:
            return False
    except (TypeError, ValueError):
        pass
    return sp.simplify(A.det()) == 0


def _invert(g, var, result, el, checks):
    """Solve ``y = g(var)`` for ``var`` and return it as a function of ``result`` (= y).

    Branches that are not real inverses (checked at sample points) are dropped.
    """
    slope = sp.diff(g, var)
    if not slope.has(var) and slope != 0:          # linear law: the inverse is exact
        if not slope.is_number:
            checks.append(Check("nonzero", slope, el.name, "the slope of its law"))
        return (result - g.xreplace({var: 0})) / slope
    y = sp.Dummy("y", real=True)
    sols = [s for s in sp.solve(sp.Eq(y, g), var) if _real_inverse(s, g, var, y)]
    if len(sols) != 1:
        raise DerivationError("the causality here needs the inverse of the law, which has "
                              f"{len(sols) or 'no'} real closed-form solution(s)",
                              source=el.source, element=el.name)
    checks.append(Check("inverse", (sols[0], g, var, y), el.name,
                        "the inverse of its law chosen when the equations were derived"))
    return sols[0].xreplace({y: result})


def _real_inverse(sol, g, var, y):
    others = sorted((sol.free_symbols | g.free_symbols) - {var, y}, key=str)
    for k, v in enumerate((0.1, 0.37, -0.23)):
        point = {s: 0.5 + 0.25 * ((j + k) % 3) for j, s in enumerate(others)}
        x_val = complex(sol.xreplace({**point, y: v}).evalf())
        if abs(x_val.imag) > 1e-9 * (1 + abs(x_val)):
            return False
        back = complex(g.xreplace({**point, var: x_val.real}).evalf())
        if abs(back - v) > 1e-8 * (1 + abs(v)):
            return False
    return True


def _solve_state(law, x, own, el):
    """For derivative causality: the energy variable as a function of the co-energy one."""
    if sp.diff(law, x, 2) == 0 and law.subs(x, 0) == 0:
        return own / sp.diff(law, x)
    sols = sp.solve(sp.Eq(own, law), x)
    if len(sols) != 1:
        raise DerivationError("derivative causality needs the inverse of this element's "
                              "law, which has no unique closed form", source=el.source,
                              element=el.name)
    return sols[0]
