"""The state equations as a paper writes them: ``M(theta) dv/dt = F`` in named quantities.

:func:`paper_form` derives one mode again, with each modulus that depends on a signal
kept as a function of it, named after its element (``k_theta(theta_k)``). Then:

1. **Variables.** Each storage state is written in its co-energy variable ``v``: an I's
   flow ``p/I``, a C's effort ``q/C``. The name comes from the unit of the storage's
   value: ``i`` (H), ``omega`` (kg m^2), ``v`` (kg, F), else ``f_<I>`` or ``e_<C>``.
   A derived parameter with no unit takes the unit of a term of its sum (``Jeq = Jk +
   ...`` has Jk's). A name used twice, or already taken by the model, gets
   ``_<element>``. A source's input is printed by the source's name (``V`` for
   ``V.e``).
2. **Rows.** ``M`` is the Hessian, in ``v``, of the total stored energy, storages in
   derivative causality included (``1/2 v^T M v`` is Lagrange's kinetic co-energy).
   Row ``r`` reads ``sum_j M_rj dv_j/dt = F_r``, with ``F = M dv/dt`` expanded and grouped
   by the monomials of the ``v`` and the inputs. Signals follow as ``ds/dt = ...``.
3. **Names.** A coefficient is *simple* when it has no modulus function and at most two
   operations (``Rm``, ``kt/kl``); simple coefficients stay inline. The others are named:

   - ``M_rr``, in the row of storage ``X``: ``<initial of X>eq``, its equivalent inertia
     or capacitance (``Jeq`` for ``Jk``);
   - the coefficient of the row's own ``v``, sign reversed, is the equivalent damping:
     ``<initial of the first resistor, in model order, that occurs in it>eq`` (``beq``,
     from ``bm``);
   - the coefficient of another row's ``v``, with a gyrator in it, is a coupling:
     ``<initial of the first gyrator that occurs in it>eq`` (``keq``, from ``kt``);
   - a coefficient of ``v_r^2`` equal to ``-1/2 dM_rr/ds``, for a signal ``s``, is printed
     ``- 1/2 Jeq' v_r^2``, with ``Jeq' = dJeq/ds`` named too.

   A quantity equal to one already named (up to sign), or to a derived parameter of the
   model, reuses that name. A name the model already uses gets ``_<element>``. Any other
   coefficient stays inline. The named quantities and the derived parameters the rows
   use are listed with their definitions.

Only linear storages (a ``value``, no ``law``) in integral causality, with a stored
energy quadratic in ``v``, have a paper form. Otherwise :func:`paper_form` returns None.

Examples
--------
>>> from bondgraph.model import Model
>>> m = Model("rl"); m.parameters(V=1.0, R=2.0)
>>> _ = m.parameter("L", 0.5, unit="H")
>>> _ = m.Se("V", "V"); _ = m.junction1("j"); _ = m.R("R", "R"); _ = m.I("L", "L")
>>> m.bonds("V -> j", "j -> R", "j -> L")
>>> print(paper_form(m.spec()).text())
variables: i = p_L/L (I 'L'); inputs by their source's name: V (= V.e)
  L di/dt = V - R i
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.core.function import AppliedUndef
from sympy.printing.latex import LatexPrinter
from sympy.printing.str import StrPrinter

from .causality import assign_causality
from .equations import _Names, derive_mode, sym
from .expr import names_in
from .graph import build_graph
from .model import ModelSpec
from .symbolic import order_derived

__all__ = ["Named", "Row", "PaperForm", "paper_form"]

_UNIT_NAMES = {("I", "H"): "i", ("I", "kgm^2"): "omega", ("I", "kgm2"): "omega",
               ("I", "kg"): "v", ("C", "F"): "v"}
_KINDS = ("modulus", "inertia", "capacitance", "damping", "coupling", "derivative",
          "parameter")


@dataclass(frozen=True)
class Named:
    """A named quantity: ``symbol`` (as the rows use it) ``= definition``, a function of
    the signals ``args``; ``kind`` is one of modulus, inertia, capacitance, damping,
    coupling, derivative, parameter."""

    name: str
    symbol: sp.Expr
    args: tuple
    definition: sp.Expr
    kind: str
    what: str


@dataclass(frozen=True)
class Row:
    """``sum(c * dv/dt for c, v in lhs) = sum(c * m for c, m in rhs)``."""

    state: str
    lhs: tuple
    rhs: tuple

    @property
    def expr(self) -> sp.Expr:
        """The right-hand side as one expression."""
        return sp.Add(*[c * m for c, m in self.rhs])


@dataclass(frozen=True)
class PaperForm:
    """The rows, named quantities, variables ``(v, state, element, v in the state)``
    and inputs ``{symbol: source name}`` of :func:`paper_form`."""

    rows: tuple
    named: tuple
    variables: tuple
    inputs: dict

    def expand(self, expr, moduli=True):
        """``expr`` with the named quantities (and, with ``moduli``, the moduli functions)
        replaced by their definitions."""
        subs = {n.symbol: n.definition for n in self.named if moduli or n.kind != "modulus"}
        expr = expr if isinstance(expr, sp.Basic) else sp.Integer(expr)
        for _ in range(len(subs) + 1):          # definitions may use other names
            new = expr.xreplace(subs).doit()
            if new == expr:
                break
            expr = new
        return expr

    def text(self, latex=False) -> str:
        """Plain text, or LaTeX (``aligned`` blocks, the legend as comments)."""
        P, T = (_Latex if latex else _Text)(self), _Text(self)
        eq_ = " &= " if latex else " = "
        rows = ["".join(_term(c, 1, P, lead=k == 0, bare=True) + P.dot(v)
                        for k, (c, v) in enumerate(r.lhs)) + eq_ +
                ("".join(_term(c, m, P, lead=k == 0) for k, (c, m) in enumerate(r.rhs)) or "0")
                for r in self.rows]
        defs = []
        for n in sorted(self.named, key=lambda n: _KINDS.index(n.kind)):
            head = P.expr(n.symbol)
            if n.args and n.kind != "derivative":
                head += P.args(n.args)
            if n.kind == "derivative":
                head += " = " + P.derivative(n)
            what = n.what.replace("_", r"\_") if latex else n.what
            defs.append(f"{head}{eq_}{P.expr(n.definition)}" +
                        (rf" && \text{{{what}}}" if latex else f"   [{what}]"))
        if not latex:
            return "\n".join([T.legend()] + [f"  {r}" for r in rows] +
                             (["where"] + [f"  {d}" for d in defs] if defs else []))
        return "\n".join([f"% {T.legend()}"] + _aligned(rows) +
                         (["% where"] + _aligned(defs) if defs else []))


def _aligned(lines):
    ends = [r" \\"] * (len(lines) - 1) + [""]
    return ["\\begin{aligned}"] + [f"  {x}{e}" for x, e in zip(lines, ends)] + ["\\end{aligned}"]


class _Printing:
    """Inputs by their source's name; a modulus function by its name, ``'`` for d/ds."""

    def __init__(self, form):
        super().__init__()
        self.form = form
        self.moduli = {n.symbol for n in form.named if n.kind == "modulus"}

    def _print_Symbol(self, s):
        return super()._print_Symbol(sym(self.form.inputs.get(s, s.name)))

    def _print_Function(self, f, exp=None):
        if f in self.moduli:
            out = self._print(sym(f.func.__name__))
            return f"{out}^{{{exp}}}" if exp else out
        return super()._print_Function(f, exp) if exp else super()._print_Function(f)

    def _print_Derivative(self, d):
        if d.expr in self.moduli and len(d.variables) <= 3:
            return self._print(d.expr) + "'" * len(d.variables)
        return super()._print_Derivative(d)

    def args(self, args):
        return f"({', '.join(self.expr(a) for a in args)})"

    def legend(self):
        vs = ", ".join(f"{self.expr(v)} = {self.expr(x)} ({el.type} '{el.name}')"
                       for v, _, el, x in self.form.variables)
        ins = ", ".join(f"{self.expr(u)} (= {u})" for u in self.form.inputs)
        return f"variables: {vs}" + (f"; inputs by their source's name: {ins}" if ins else "")


class _Text(_Printing, StrPrinter):
    def expr(self, e):
        return self.doprint(e).replace("**", "^").replace("*", " ")

    def number(self, q):
        return str(q)

    def dot(self, v):
        return f"d{self.expr(v)}/dt"

    def derivative(self, n):
        return f"d{n.name[:-1]}/d{self.expr(n.args[0])}"


class _Latex(_Printing, LatexPrinter):
    def expr(self, e):
        return self.doprint(e)

    def number(self, q):
        return sp.latex(q)

    def dot(self, v):
        return rf"\frac{{d{self.expr(v)}}}{{dt}}"

    def derivative(self, n):
        return rf"\frac{{d{self.expr(sym(n.name[:-1]))}}}{{d{self.expr(n.args[0])}}}"


def _term(c, m, P, lead=False, bare=False):
    """``" - 1/2 Jeq' omega^2"``: sign, number, coefficient, monomial (``bare``: the
    coefficient alone, followed by a space, nothing for 1)."""
    neg = c.could_extract_minus_sign()
    c = -c if neg else c
    num, rest = c.as_coeff_Mul()
    parts = [] if num == 1 else [P.number(num)]
    if rest != 1:
        parts.append(f"({P.expr(rest)})" if isinstance(rest, sp.Add) else P.expr(rest))
    if m != 1:
        parts.append(P.expr(m))
    body = " ".join(parts)
    body = (body + " " if body else "") if bare else (body or "1")
    return ("-" if neg else "") + body if lead else (" - " if neg else " + ") + body


def _group(expr, gens):
    """``{monomial in gens: coefficient}`` of the expanded ``expr``, in order of appearance."""
    out = {}
    for t in sp.Add.make_args(sp.expand(expr)):
        c, m = t.as_independent(*gens, as_Add=False)
        out[m] = out.get(m, 0) + c
    return out


def _tidy(expr):
    """Grouped by the monomials of the moduli functions, each coefficient factored."""
    atoms = sorted(expr.atoms(AppliedUndef, sp.Derivative), key=str)
    if not atoms:
        return sp.factor_terms(expr)
    return sp.Add(*[sp.factor_terms(c) * m for m, c in _group(expr, atoms).items()])


def _simple(c):
    return not c.atoms(AppliedUndef, sp.Derivative) and sp.count_ops(c) <= 2


def _zero(e):
    """``e == 0`` identically; rejected at once when it is not zero at two generic points."""
    for k in (0, 1):
        x = e
        for group in (e.atoms(sp.Derivative), e.atoms(AppliedUndef), e.free_symbols):
            x = x.xreplace({a: sp.Rational(31 + 14 * ((3 * j + k) % 7), 100)
                            for j, a in enumerate(sorted(group, key=str))})
        try:
            if abs(complex(x.evalf(30))) > 1e-20:
                return False
        except (TypeError, ValueError):
            break
    return sp.cancel(sp.together(e)) == 0 or sp.simplify(e) == 0


class _Builder:
    """The state of one :func:`paper_form`: the model's names and what has been named."""

    def __init__(self, spec, mode):
        self.spec, self.bg = spec, build_graph(spec)
        self.nm = _Names(spec, self.bg)
        self.sigs = set(self.nm.signals.values())
        self.taken = {p.name for p in spec.parameters} | {s.name for s in spec.signals} | \
            {e.name for e in spec.elements}
        self.named, self.moduli = [], {}
        for el in spec.elements:
            if el.modulus is not None:
                m = self.nm.parse(el.modulus, el)
                args = tuple(sorted(m.free_symbols & self.sigs, key=str))
                if args:
                    self.moduli[el.name] = sp.Function(el.name, real=True)(*args)
                    self.named.append(Named(el.name, self.moduli[el.name], args, m,
                                            "modulus", f"modulus of {el.type} '{el.name}'"))
        self.eq = derive_mode(self.bg, assign_causality(self.bg, mode), dict(mode or {}),
                              self.moduli)
        self.defs = {p.symbol: p.definition for p in self.eq.parameters
                     if p.definition is not None}

    def unit_of(self, e):
        if isinstance(e, sp.Symbol):
            unit = next((p.unit for p in self.spec.parameters if p.name == e.name), None)
            return unit or (self.unit_of(self.defs[e]) if e in self.defs else None)
        if isinstance(e, sp.Add):
            return next((u for u in map(self.unit_of, e.args) if u), None)
        return None

    def initial(self, roles, c):
        """The initial of the first element of ``roles`` that occurs in ``c``."""
        have = {s.name for s in c.free_symbols}
        for e in self.spec.elements:
            if e.type not in roles:
                continue
            if e.name in self.moduli:
                if c.has(self.moduli[e.name]):
                    return e.name[0]
                continue
            text = e.modulus or e.value or (e.law or "").partition("=")[2]
            if text and names_in(text) & have:
                return e.name[0]
        return None

    def name(self, c, letter, kind, what, row):
        """The symbol standing for ``c``: a name it already has, else a new one."""
        for n in self.named:
            if n.kind not in ("modulus", "derivative") and _zero(n.definition - c):
                return n.symbol
        if not c.atoms(AppliedUndef, sp.Derivative) and not c.free_symbols & self.sigs:
            plain = self.eq.expand_parameters(c)
            for p in self.defs:
                if _zero(plain - self.eq.expand_parameters(p)):
                    return p
        name = f"{letter}eq"
        if name in self.taken:
            name = f"{name}_{row}"
        self.taken.add(name)
        self.named.append(Named(name, sym(name), _signals(c, self.sigs), _tidy(c), kind, what))
        return self.named[-1].symbol


def paper_form(spec: ModelSpec, mode=None) -> PaperForm | None:
    """The paper form of ``spec`` in ``mode`` (default: every switch on), or None.

    See the module docstring for the rules. The rows and definitions are sympy
    expressions: :meth:`PaperForm.expand` substitutes the names back.
    """
    b = _Builder(spec, mode)
    eq = b.eq
    rate = {st.symbol: r for st, r in zip(eq.states, eq.rhs)}
    variables = []
    for st in (st for st in eq.states if st.quantity != "signal"):
        el = b.bg.element(st.element)
        if el.law is not None:
            return None
        k = b.nm.parse(el.value, el)
        unit = (b.unit_of(k) or "").replace("**", "^").replace("*", "").replace(" ", "")
        default = f"{'f' if el.type == 'I' else 'e'}_{el.name}"
        variables.append([_UNIT_NAMES.get((el.type, unit), default), st, el, k])
    names = [v[0] for v in variables]
    for v in variables:
        v[0] = sym(f"{v[0]}_{v[2].name}" if names.count(v[0]) > 1 or v[0] in b.taken else v[0])
    vs = [v[0] for v in variables]
    sub = {st.symbol: k * v for v, st, _, k in variables}
    rates = [sp.cancel(sp.together(sum(sp.diff(st.symbol / k, x) * rate[x] for x in rate)
                                   .xreplace(sub))) for _, st, _, k in variables]
    M = sp.hessian(sp.Add(*eq.storages.values()).xreplace(sub), vs) if vs else sp.zeros(0)
    if any(sp.diff(M, v) != sp.zeros(*M.shape) for v in vs):
        return None
    M = M.applyfunc(sp.cancel)
    u = {i.symbol: i.name for i in eq.inputs}
    rows = []
    for r, (v, st, el, _) in enumerate(variables):
        Mrr, row = M[r, r], f"the row of {el.type} '{el.name}'"
        what = "inertia" if el.type == "I" else "capacitance"
        lead = Mrr if _simple(Mrr) else b.name(Mrr, el.name[0], what,
                                               f"equivalent {what} of {row}", el.name)
        lhs = [(lead, v)] + [(M[r, j], w) for j, w in enumerate(vs) if j != r and M[r, j] != 0]
        F = sp.cancel(sp.together(sum(M[r, j] * rates[j] for j in range(len(vs)))))
        s = _signals(Mrr, b.sigs)
        terms = []
        for m, c in sorted(_group(F, vs + list(u)).items(), key=lambda t: _order(t[0], v, vs, u)):
            c = sp.cancel(sp.together(c))
            if c == 0:
                continue
            simple = _simple(c)
            if m == v and not simple and (letter := b.initial(("R",), c)):
                terms.append((-b.name(-c, letter, "damping", f"equivalent damping of {row}",
                                      el.name), m))
            elif m in vs and not simple and (letter := b.initial(("GY", "MGY"), c)):
                sign = -1 if c.could_extract_minus_sign() else 1
                other = variables[vs.index(m)][2]
                terms.append((sign * b.name(sign * c, letter, "coupling", f"coupling of {row} "
                                            f"and the row of {other.type} '{other.name}'",
                                            el.name), m))
            elif m == v**2 and isinstance(lead, sp.Symbol) and len(s) == 1 and \
                    _zero(c + sp.diff(Mrr, s[0]) / 2):
                prime = sym(f"{lead}'")
                b.named.append(Named(prime.name, prime, s, _tidy(sp.diff(Mrr, s[0])),
                                     "derivative", f"derivative of {lead} in {s[0]}"))
                terms.append((-sp.Rational(1, 2) * prime, m))
            else:
                terms.append((c if simple else _tidy(c), m))
        rows.append(Row(st.name, tuple(lhs), tuple(terms)))
    for st in (st for st in eq.states if st.quantity == "signal"):
        g = _group(sp.cancel(rate[st.symbol].xreplace(sub)), vs + list(u))
        rows.append(Row(st.name, ((sp.Integer(1), st.symbol),),
                        tuple((c, m) for m, c in g.items())))
    return PaperForm(tuple(rows), _listed(b, rows, eq),
                     tuple((v, st, el, st.symbol / k) for v, st, el, k in variables), u)


def _signals(expr, sigs) -> tuple:
    """The signals ``expr`` depends on, through the moduli functions too."""
    found = expr.free_symbols | {a for f in expr.atoms(AppliedUndef) for a in f.args}
    return tuple(sorted(found & sigs, key=str))


def _listed(b, rows, eq) -> tuple:
    """What the rows use: the named quantities, the moduli and the derived parameters
    (with the ones their definitions use), each once."""
    exprs = [c for rw in rows for c, _ in rw.lhs + rw.rhs] + [m for rw in rows for _, m in rw.rhs]
    out = [n for n in b.named if n.kind != "modulus"]
    used = {n.symbol for n in out} | {p for p in b.defs if any(e.has(p) for e in exprs)}
    while more := {p for p in b.defs if any(b.defs[q].has(p) for q in used if q in b.defs)} - used:
        used |= more
    moduli = [n for n in b.named if n.kind == "modulus" and
              any(e.has(n.symbol) for e in exprs + [n.definition for n in out])]
    derived = [Named(q.name, q.symbol, (), q.definition, "parameter", "derived parameter")
               for q in order_derived(eq.parameters) if q.symbol in used]
    return tuple(moduli + out + derived)


def _order(m, v, vs, u):
    """Inputs, constants, the row's own variable, the other variables, then the rest."""
    if m in u:
        return (0, list(u).index(m), "")
    if m == 1:
        return (1, 0, "")
    if m == v:
        return (2, 0, "")
    if m in vs:
        return (3, vs.index(m), "")
    return (4, 0, str(m))
