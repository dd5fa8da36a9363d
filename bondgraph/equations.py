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
from sympy.core.symbol import Str as _Str

from .causality import Causality, StorageCausality, assign_causality, check_initial
from .elements import Role
from .errors import AlgebraicLoopError, DerivationError
from .expr import names_in, parse_assignment, parse_expression
from .graph import TIME, BondGraph, build_graph, input_name
from .model import ModelSpec

__all__ = ["State", "Input", "Parameter", "Check", "ModeEquations", "derive", "derive_mode",
           "signal_names", "sym", "T", "InverseLaw", "OddRoot"]

#: Use a law's closed-form real inverse when sympy gives one (an odd power, or a unique real
#: branch). False: every nonlinear law the causality needs inverted is inverted numerically
#: (:class:`InverseLaw`). For tests and diagnosis; it is not part of the structure key, so
#: use it with a fresh ``Compiler(disk=False)``.
CLOSED_FORM_INVERSES = True
#: sympy's ``solve`` is tried on a law only up to this many operations (a larger law goes
#: straight to the numerical inverse: solving it could take minutes), and on a polynomial
#: law only up to degree 2: Cardano's formula for a cubic (``q/C0 + k*q^3``) loses most of
#: its digits to cancellation at large arguments (it failed the 1e-8 check of the inverse
#: at 370 V) and differentiates into pages, and a quartic's is pages long already
SOLVE_MAX_OPS = 40
SOLVE_MAX_DEGREE = 2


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
    solved symbolically), ``"inverse"`` (``expr = (sol, g, var, y)``: the branch ``sol(y)``
    chosen as the inverse of the law ``y = g(var)``), ``"monotone"`` (``expr = (g, var)``:
    a nonlinear law the causality inverts, whose slope must not change sign) or
    ``"solution"`` (``expr = (x, y)``: the inverse ``x`` at its argument ``y``, checked for
    a real solution where ``y`` is constant).
    """

    kind: str
    expr: object
    element: str
    what: str


class OddRoot(sp.Function):
    """``OddRoot(z, n)``: the real ``n``-th root of ``z`` for odd ``n`` (``sign(z)*|z|^(1/n)``),
    the closed-form inverse of a law ``y = a*(x + b)^n + c``. Differentiable away from 0
    (``1/(n*OddRoot(z, n)^(n-1))``, no ``DiracDelta``); printed to numpy as ``cbrt(z)`` for
    ``n = 3``, and as ``real_root(z, n)`` in equations.

    Examples
    --------
    >>> z = sp.Symbol("z", real=True)
    >>> OddRoot(-8, 3), sp.diff(OddRoot(z, 3), z)
    (-2, 1/(3*real_root(z, 3)**2))
    """

    nargs = 2
    is_real = True

    @classmethod
    def eval(cls, z, n):
        if z.is_zero:
            return sp.Integer(0)
        if z.is_number and n.is_Integer:
            return sp.sign(z) * sp.root(sp.Abs(z), n)
        return None

    def fdiff(self, argindex=1):
        if argindex != 1:
            raise sp.ArgumentIndexError(self, argindex)
        n = self.args[1]
        return 1 / (n * self**(n - 1))

    def _sympystr(self, printer):
        return f"real_root({printer._print(self.args[0])}, {self.args[1]})"

    def _latex(self, printer, exp=None):
        z, n = self.args
        base = rf"\sqrt[{n}]{{{printer._print(z)}}}"
        return rf"\left({base}\right)^{{{exp}}}" if exp else base

    def _numpycode(self, printer):
        z, n = printer._print(self.args[0]), int(self.args[1])
        if n == 3:
            return f"cbrt({z})"
        return f"(sign({z})*abs({z})**(1/{n}))"


class InverseLaw(sp.Function):
    """``InverseLaw(y, x, g, k, name)``: the real ``x`` with ``g(x) = y``, the inverse of the
    law ``y = g(x)`` of element ``name`` (its index ``k`` in the model) when the causality
    needs it and it has no real closed form. ``x`` is bound here (a Dummy: ``g``'s own
    variable); ``g`` may depend on parameters and signals, which are free.

    Its derivative is ``(dy - dg|_x) / g'(x)`` at ``x = InverseLaw(...)`` (the implicit
    function theorem): in ``y``, ``1/g'(x)``, so the analytic Jacobian keeps working.
    Generated numpy code calls a safeguarded, vectorised Newton solver
    (:data:`bondgraph.numcode.HELPERS`, ``inverse_law``) with ``g`` and ``g'`` as lambdas;
    equations print it as ``inv[name](y)``.

    Examples
    --------
    >>> f, y = sp.Dummy("f"), sp.Symbol("y", real=True)
    >>> node = InverseLaw(y, f, f + sp.sin(f), 0, "Rx")
    >>> node, sp.diff(node, y)
    (inv[Rx](y), 1/(cos(inv[Rx](y)) + 1))
    >>> round(float(InverseLaw(2, f, f + sp.sin(f), 0, "Rx").evalf()), 10)
    1.1060601577
    """

    nargs = 5
    is_real = True
    is_commutative = True
    _numcode_helpers = ("inverse_law",)

    @classmethod
    def eval(cls, y, x, g, k, name):
        return None

    def __new__(cls, y, x, g, k, name, **kwargs):
        return super().__new__(cls, y, x, g, sp.Integer(k), _Str(str(name)), **kwargs)

    @property
    def law(self):
        """``(x, g)``: the law's own variable and the law."""
        return self.args[1], self.args[2]

    @property
    def element(self) -> str:
        return self.args[4].name

    @property
    def index(self) -> int:
        return int(self.args[3])

    @property
    def _numcode_bound(self):
        return (self.args[1],)

    @property
    def free_symbols(self):
        y, x, g = self.args[:3]
        return y.free_symbols | (g.free_symbols - {x})

    def _slope(self):
        x, g = self.law
        return _slope(g, x).xreplace({x: self})

    def fdiff(self, argindex=1):
        if argindex != 1:
            raise sp.ArgumentIndexError(self, argindex)
        return 1 / self._slope()

    def _eval_derivative(self, s):
        y, (x, g) = self.args[0], self.law
        dy, dg = sp.diff(y, s), _slope(g, s).xreplace({x: self})
        if dy == 0 and dg == 0:
            return sp.Integer(0)
        return (dy - dg) / self._slope()

    def _eval_evalf(self, prec):
        if self.free_symbols:
            return None
        x, g = self.law
        try:
            y = float(self.args[0].evalf(prec))
            space = _numeric_helpers()
            gf = sp.lambdify(x, g, "numpy")
            dgf = sp.lambdify(x, _slope(g, x), "numpy")
            v = float(space["_bg_inverse_law"](gf, dgf, y, self.index))
        except (TypeError, ValueError, ArithmeticError):
            return None
        return sp.Float(v, prec) if np.isfinite(v) else None

    def _sympystr(self, printer):
        return f"inv[{self.element}]({printer._print(self.args[0])})"

    def _latex(self, printer, exp=None):
        base = (rf"\operatorname{{inv}}_{{\mathrm{{{self.element}}}}}"
                rf"\left({printer._print(self.args[0])}\right)")
        return rf"{base}^{{{exp}}}" if exp else base

    def _numpycode(self, printer):
        y, (x, g) = self.args[0], self.law
        xi = sp.Symbol("_xi")
        gi, dgi = g.xreplace({x: xi}), _slope(g, x).xreplace({x: xi})
        return (f"_bg_inverse_law(lambda _xi: {printer._print(gi)}, "
                f"lambda _xi: {printer._print(dgi)}, {printer._print(y)}, {self.index})")


def _slope(g, x):
    """``dg/dx``, with the ``DiracDelta`` of a ``sign``, ``abs`` or ``min``/``max`` kink
    dropped (it is zero almost everywhere, and numpy has no such function)."""
    d = sp.diff(g, x)
    return d.replace(lambda e: isinstance(e, sp.DiracDelta), lambda e: sp.Integer(0)) \
        if d.has(sp.DiracDelta) else d


def _numeric_helpers():
    if not _HELPER_SPACE:
        from .numcode import HELPERS, compile_source
        _HELPER_SPACE.update(compile_source(HELPERS["inverse_law"]))
    return _HELPER_SPACE


_HELPER_SPACE: dict = {}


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

    def signed(expr, el, kind, what):
        """A linear element's value written as an expression, judged at the run's numbers
        (a value that is one parameter is judged by bondgraph.validate, with the
        element's allow_negative)."""
        if el.value in nm.params or expr.is_number or getattr(el, "allow_negative", False):
            return expr
        checks.append(Check(kind, expr, el.name, what))
        return expr

    for index, el in enumerate(spec.elements):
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
                r = signed(nm.parse(el.value, el), el, "nonnegative", "its resistance")
                put(*((E_[b], r * f) if receives_flow else
                      (F_[b], s * E_[b] / divisor(r, el, "its resistance"))), el.name)
            else:
                ev, fv = sp.Dummy("e"), sp.Dummy("f")
                lhs, g = parse_assignment(el.law, {**nm.params, **nm.signals, "e": ev, "f": fv},
                                          targets={"e", "f"}, source=el.source,
                                          element=el.name)
                want = "e" if receives_flow else "f"
                if lhs != want:     # law gives lhs(other); causality needs other(lhs)
                    arg, bond_var = (ev, e) if lhs == "e" else (fv, f)
                    n0 = len(checks)
                    g = _invert(g, fv if lhs == "e" else ev, arg, el, checks, index)
                    checks[n0:] = [_on_bond(c, arg, bond_var) for c in checks[n0:]]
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
                k = signed(nm.parse(el.value, el), el, "positive", "its value")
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
                x_of_own = _solve_state(law, x, own, el, checks, index)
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


def _on_bond(c, arg, bond_var):
    """A ``"solution"`` check with the law's argument ``arg`` (a Dummy) replaced by the
    bond variable it stands for."""
    if c.kind != "solution":
        return c
    return Check(c.kind, tuple(v.xreplace({arg: bond_var}) for v in c.expr), c.element,
                 c.what)


def _final_check(c, final):
    """A check's expression in states, inputs and parameters (bond variables removed)."""
    if c.kind == "nonzero":
        return final(c.expr)
    if c.kind == "regular":
        return c.expr.applyfunc(final)
    if c.kind == "solution":
        return tuple(final(e) for e in c.expr)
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


def _invert(g, var, result, el, checks, index=0):
    """Solve ``y = g(var)`` for ``var`` and return it as a function of ``result`` (= y).

    A linear law is inverted exactly; any other law through :func:`_law_inverse` (a closed
    form when there is a real one, else the numerical :class:`InverseLaw`).
    """
    slope = sp.diff(g, var)
    if not slope.has(var) and slope != 0:          # linear law: the inverse is exact
        if not slope.is_number:
            checks.append(Check("nonzero", slope, el.name, "the slope of its law"))
        return (result - g.xreplace({var: 0})) / slope
    return _law_inverse(g, var, result, el, checks, index)


def _law_inverse(g, var, result, el, checks, index, given=None):
    """``var`` as a function of ``result``, for a nonlinear law ``result = g(var)``.

    In order of preference: an odd power ``a*(var + b)^n + c`` is inverted by the real root
    (:class:`OddRoot`); a law sympy solves (small enough to try, see
    :data:`SOLVE_MAX_OPS`) with exactly one real branch, free of ``I`` and printable to
    numpy, by that branch (checked at the run's numbers, kind ``"inverse"``); any other by
    :class:`InverseLaw`, a Newton iteration at run time. Every nonlinear inverse is checked
    at the run's numbers for a monotone law (kind ``"monotone"``: otherwise the inverse is
    ambiguous) and, where its argument is constant, for a real solution there (kind
    ``"solution"``).
    """
    name = str(var.name).lstrip("_") if isinstance(var, sp.Dummy) else var.name
    given = given or ("e" if name == "f" else "f" if name == "e" else "its output")
    what = f"its law '{el.law}' (the causality needs {name} from {given})"
    y = sp.Dummy("y", real=True)
    inverse, odd = (_odd_power_inverse(g, var, y, el, checks) if CLOSED_FORM_INVERSES
                    else (None, False))
    if inverse is None and CLOSED_FORM_INVERSES:
        inverse = _closed_form_inverse(g, var, y)
        if inverse is not None:
            checks.append(Check("inverse", (inverse, g, var, y), el.name,
                                "the inverse of its law chosen when the equations were "
                                "derived"))
    if not var.is_real:              # real from here on: d|f|/df = sign(f), not re and im
        real = sp.Dummy(name, real=True)
        g, var = g.xreplace({var: real}), real
    if inverse is None:
        inverse = InverseLaw(y, var, g, index, el.name)
    if not odd:
        checks.append(Check("monotone", (g, var), el.name, what))
    out = inverse.xreplace({y: result})
    checks.append(Check("solution", (out, result), el.name,
                        f"its law '{el.law}', solved for {name} at {given} ="))
    return out


def _odd_power_inverse(g, var, y, el, checks):
    """``(OddRoot((y - c)/a, n) - b, True)`` for ``g = a*(var + b)^n + c``, ``n >= 3`` odd,
    else ``(None, False)``."""
    try:
        poly = sp.Poly(g, var)
    except sp.PolynomialError:
        return None, False
    n = poly.degree()
    if n < 3 or n % 2 == 0 or any(c.has(var) for c in poly.all_coeffs()):
        return None, False
    a = poly.LC()
    b = sp.cancel(poly.coeff_monomial(var**(n - 1)) / (n * a))
    c = sp.expand(g - a * (var + b)**n)
    if c.has(var):
        return None, False
    if not a.is_number:
        checks.append(Check("nonzero", a, el.name, "the leading coefficient of its law"))
    elif a == 0:
        return None, False
    return OddRoot(sp.cancel((y - c) / a), n) - b, True


def _closed_form_inverse(g, var, y):
    """The unique real, printable branch of ``var = g^-1(y)`` from ``sympy.solve``, or None
    (none, several, too large a law to try, a law with a kink, or ``solve`` gives up)."""
    if sp.count_ops(g) > SOLVE_MAX_OPS or g.has(*_KINKED):
        return None
    try:
        if sp.Poly(g, var).degree() > SOLVE_MAX_DEGREE:
            return None
    except sp.PolynomialError:
        pass                                         # not a polynomial in var: try
    try:
        sols = sp.solve(sp.Eq(y, g), var)
    except (NotImplementedError, ValueError, TypeError):
        return None
    sols = [s for s in sols if not s.has(sp.I) and _printable(s)
            and _real_inverse(s, g, var, y)]
    return sols[0] if len(sols) == 1 else None


#: laws with these go straight to the numerical inverse: ``solve`` splits them into cases
#: (a cubic with an ``abs`` ran for more than ten minutes)
_KINKED = (sp.Abs, sp.sign, sp.Min, sp.Max, sp.Piecewise, sp.Heaviside)


def _printable(expr) -> bool:
    """Whether numpy code can be generated for ``expr`` (no LambertW, RootOf, ...)."""
    from sympy.printing.numpy import NumPyPrinter
    try:
        NumPyPrinter({"fully_qualified_modules": False, "inline": True,
                      "allow_unknown_functions": False, "strict": True}).doprint(expr)
    except Exception:                                 # noqa: BLE001 - any refusal
        return False
    return True


def _real_inverse(sol, g, var, y):
    others = sorted((sol.free_symbols | g.free_symbols) - {var, y}, key=str)
    for k, v in enumerate((0.1, 0.37, -0.23)):
        point = {s: 0.5 + 0.25 * ((j + k) % 3) for j, s in enumerate(others)}
        try:
            x_val = complex(sol.xreplace({**point, y: v}).evalf())
        except (TypeError, ValueError):
            return False
        if abs(x_val.imag) > 1e-9 * (1 + abs(x_val)):
            return False
        back = complex(g.xreplace({**point, var: x_val.real}).evalf())
        if abs(back - v) > 1e-8 * (1 + abs(v)):
            return False
    return True


def _solve_state(law, x, own, el, checks, index=0):
    """For derivative causality: the energy variable as a function of the co-energy one
    (a nonlinear law through :func:`_law_inverse`)."""
    if sp.diff(law, x, 2) == 0 and sp.diff(law, x) != 0:       # linear: exact
        return (own - law.subs(x, 0)) / sp.diff(law, x)
    if sp.diff(law, x) == 0:
        raise DerivationError("derivative causality needs the inverse of this element's "
                              "law, which does not depend on its state", source=el.source,
                              element=el.name)
    return _law_inverse(law, x, own, el, checks, index,
                        given="e" if el.type == "C" else "f")
