"""Unit inference: every bond's effort and flow, from the elements on it, checked.

Every element, parameter, signal and switch adds constraints between dimensions with
unknowns (:mod:`bondgraph.units.exprdim`), each with a priority, which
:mod:`bondgraph.units.solve` solves; :func:`infer_units` returns what it found as a
:class:`~bondgraph.units.unitmap.UnitMap`, :func:`check_units` raises on a mismatch.
"""
from __future__ import annotations

from ..elements import ELEMENT_TYPES, Role
from ..errors import ModelError, ModelErrors
from ..model import ElementSpec, ModelSpec
from .convert import to_si
from .dimension import _HZ, _S, DIMENSIONLESS, _flow_text, _say
from .exprdim import _POWER, _TIME, _Dims, _known, _Syntax, _unknown
from .solve import _Need, _Solver
from .unitmap import UnitMap

__all__ = ["check_units", "infer_units"]

#: the dimension of each switch option that may be an expression
_SWITCH_UNITS = {"frequency": _HZ, "duty": DIMENSIONLESS, "phase": DIMENSIONLESS,
                 "times": _S, "states": DIMENSIONLESS}


class _Infer(_Solver):
    """The constraints of one model (:meth:`collect`), solved (:meth:`solve`)."""

    def __init__(self, spec: ModelSpec):
        super().__init__()
        self.spec, self.params = spec, {p.name: p for p in spec.parameters}
        self.pforms = {}
        self.elements = {e.name: e for e in spec.elements}
        self.ins = {n: [] for n in self.elements}
        self.outs = {n: [] for n in self.elements}
        parent = {}

        def root(b):
            while parent[b] != b:
                parent[b] = parent[parent[b]]
                b = parent[b]
            return b
        for b in spec.bonds:
            if b.tail in self.elements and b.head in self.elements and b.tail != b.head:
                self.outs[b.tail].append(b.name)
                self.ins[b.head].append(b.name)
                parent.setdefault(b.name, b.name)
        for e in spec.elements:
            if e.type in ("0", "1"):        # both junctions share effort and flow units
                bs = self.ins[e.name] + self.outs[e.name]
                for b in bs[1:]:
                    parent[root(b)] = root(bs[0])
        self.group = {b: root(b) for b in parent}
        self.signals = {}
        for s in spec.signals:
            bs = self.ins.get(s.integral_of, []) + self.outs.get(s.integral_of, [])
            self.signals[s.name] = self.F(bs[0]) * _TIME if bs else \
                _unknown("signal", s.name)

    def E(self, bond):
        return _unknown("bond", self.group[bond])

    def F(self, bond):
        return _POWER / self.E(bond)

    # -- expressions
    def resolve(self, extra):
        def get(name):
            if name in extra:
                return extra[name]
            if name in self.params:
                return self.param(name)
            if name in self.signals:
                return self.signals[name]
            if name == "t":
                return _TIME
            return None if name == "pi" else _unknown("name", name)
        return get

    def parse(self, text, prio, owner, source, where, extra=None):
        text = str(text)
        if (name := text.strip()) in self.params or name in self.signals:
            return self.resolve({})(name)

        def need(a, b, message):
            self.needs.append(_Need(prio, a, b, owner, source,
                                    lambda x, y: f"{where}: {message(x.pretty(), y.pretty())}"))
        try:
            return _Dims(text, self.resolve(extra or {}), need).parse().form
        except (_Syntax, RecursionError):
            return None     # bondgraph.graph reports the syntax

    def param(self, name):
        """A parameter's form: its unit's dimension, else its expression's, else unknown."""
        if name in self.pforms:
            return self.pforms[name] or _unknown("param", name)    # None: a cycle
        p = self.params[name]
        if p.unit is not None:
            try:
                dim = to_si(1.0, p.unit, what=f"parameter '{name}'", source=p.source,
                            element=name)[1]
                self.pforms[name] = form = _known(dim)
            except ModelError as exc:
                self.errors.append(exc)
                self.pforms[name] = form = _unknown("param", name)
            if isinstance(p.value, str):
                got = self.parse(p.value, 3, name, p.source, f"parameter '{name}'")
                if got is not None:
                    self.needs.append(_Need(3, got, form, name, p.source, lambda a, b: (
                        f"parameter '{name}' is declared in {p.unit}, but its value "
                        f"'{p.value}' is in {a.pretty()}")))
            return form
        self.pforms[name] = None
        form = self.parse(p.value, 1, name, p.source, f"parameter '{name}' = '{p.value}'") \
            if isinstance(p.value, str) else None
        self.pforms[name] = form = form or _unknown("param", name)
        return form

    def field(self, el, what, text, want, prio, must, extra=None, given=True, label=None):
        """``text`` (shown as ``label``), a field of ``el``, must be in ``want``."""
        label = label or text
        got = self.parse(text, prio, el.name, el.source, f"{el.type} {what} '{label}'", extra)
        if got is None:
            return
        p = self.params.get(str(text).strip())
        unit = p.unit if p is not None and given else None

        def shown(d):   # a parameter's unit as given, and its SI name when they differ
            same = unit is None or str(unit).replace(" ", "") == d.pretty().replace(" ", "")
            return d.pretty() if same else f"{unit} (= {d.pretty()})"
        self.needs.append(_Need(prio, got, want, el.name, el.source, lambda a, b: (
            f"{el.type} {what} '{label}' is in {shown(a)}, but {must(b)}")))

    # -- the elements
    def collect(self):
        for el in self.spec.elements:
            et = ELEMENT_TYPES.get(el.type)
            if et is None or et.role is Role.JUNCTION:
                continue
            ins, outs = self.ins[el.name], self.outs[el.name]
            if et.ports == 1 and len(ins + outs) == 1:
                self.one_port(el, (ins + outs)[0])
            elif et.ports == 2 and len(ins) == 1 and len(outs) == 1:
                self.two_port(el, ins[0], outs[0])
        for s in self.spec.signals:
            if s.initial is not None:
                el = _blank(s, type="signal")
                self.field(el, "initial value", s.initial, self.signals[s.name], 3,
                           lambda b, of=s.integral_of: f"the signal (the integral of "
                                                       f"'{of}''s flow) is in {_say(b)}")
        for w in self.spec.switches:
            for key, val in w.options:
                for v in (val if isinstance(val, tuple) else (val,)):
                    if isinstance(v, str) and key in _SWITCH_UNITS:
                        el = _blank(w, f"{w.kind} switch")
                        self.field(el, key, v, _known(_SWITCH_UNITS[key]), 3,
                                   lambda b, key=key: f"a {key} must be in {_say(b)}")
        for p in self.spec.parameters:
            self.param(p.name)

    def one_port(self, el, b):
        e, f = self.E(b), self.F(b)
        if el.type in ("Se", "Sf"):
            want, what = (e, "effort") if el.type == "Se" else (f, "flow")
            self.field(el, "value", el.value, want, 0,
                       lambda d: f"the {what} here is in {_say(d)}{self.origin(want, el)}")
            return
        kind = {"R": (e / f, "resistance", "{e}/{f}", 3), "I": (e * _TIME / f, "inertance",
                "{e} s/{f}", 1), "C": (f * _TIME / e, "capacitance", "{f} s/{e}", 1)}
        want, what, how, prio = kind[el.type]
        if el.value is not None:
            self.field(el, "value", el.value, want, prio, lambda d: (
                f"the {what} here must be in {_say(d)} "
                f"({how.format(e=self.show(e), f=self.show(f, e))}){self.origin(want, el)}"))
        state = {"I": ("p", e * _TIME), "C": ("q", f * _TIME)}.get(el.type)
        lhs, _, rhs = (el.law or "").partition("=")
        lhs = lhs.strip()
        if rhs and lhs in ELEMENT_TYPES[el.type].law_targets:      # e = g(f), e = g(q)...
            target = e if lhs == "e" else f
            extra = {"e": e, "f": f} if el.type == "R" else {state[0]: state[1]}
            name = "effort" if lhs == "e" else "flow"
            self.field(el, "law", rhs, target, 3, lambda d: (
                f"the {name} here is in {_say(d)}{self.origin(target, el)}"),
                extra={k: v for k, v in extra.items() if k != lhs}, given=False, label=el.law)
        if el.initial is not None and state is not None:
            self.field(el, "initial value", el.initial, state[1], 3, lambda d: (
                f"its state {state[0]}_{el.name} is in {_say(d)}"))

    def two_port(self, el, b1, b2):
        gy = el.type in ("GY", "MGY")
        want = self.E(b1) / (self.F(b2) if gy else self.E(b2))
        how = "e1/f2" if gy else "e1/e2"
        self.field(el, "modulus", el.modulus, want, 2, lambda d: (
            f"the modulus here must be in {_say(d)} ({how} = {self.show(self.E(b1))}/"
            f"{self.show(self.F(b2), self.E(b2)) if gy else self.show(self.E(b2))})"
            f"{self.origin(want, el)}"))

    # -- messages
    def show(self, form, effort=None):
        """A bond's effort or flow for a message; a flow beside an effort in N m is rad/s."""
        d = self.value(form)
        if d is None:
            return "?"
        t = d.pretty() if effort is None else _flow_text(d, self.value(effort))
        return f"({t})" if "/" in t else t

    def origin(self, form, el):
        who = sorted({self.prov[k] for k in form.coef if self.prov.get(k, el.name) != el.name})
        return f"; the bond units come from {', '.join(repr(w) for w in who)}" if who else ""

    # -- the result
    def unit_map(self) -> UnitMap:
        """What was solved (after :meth:`collect`, which gives every parameter a form)."""
        bonds = {b.name: (self.value(self.E(b.name)), self.value(self.F(b.name)))
                 for b in self.spec.bonds if b.name in self.group}
        params = {n: d for n in self.params if (d := self.value(self.pforms[n])) is not None}
        return UnitMap(self.spec, bonds, params, tuple(self.errors))


def _blank(item, type):
    """An element-like record for a signal or switch, to name it in messages."""
    return ElementSpec(item.name, type, source=item.source)


def infer_units(spec: ModelSpec) -> UnitMap:
    """Infer the unit of every bond, parameter and signal; collect every mismatch.

    Rules: a junction's bonds share effort and flow units; every bond's effort times flow
    is W; R value = e/f, I value = e s/f, C value = f s/e; a law ``e = g(f)`` (R),
    ``e = g(q)`` (C), ``f = g(p)`` (I) is checked through its expression; TF/MTF modulus
    = e1/e2, GY/MGY modulus = e1/f2; Se's value is the effort, Sf's the flow; ``t`` is
    in s; a declared signal is its flow times s; sums need one unit, functions such as
    sin, exp, log a dimensionless argument, ``^`` a number exponent (or dimensionless base
    and exponent). A parameter without a unit is an unknown, solved where one constraint
    leaves it alone (sources first, then storages, two-ports, the rest); one that stays
    unknown is fine. Never raises on a mismatch: see :attr:`UnitMap.errors`.

    Examples
    --------
    >>> from bondgraph.model import Model
    >>> m = Model("x"); _ = m.parameter("V", 5.0, unit="V"); _ = m.parameter("k", 0.1)
    >>> _ = m.Se("V", "V"); _ = m.GY("k", "k"); _ = m.junction1("shaft")
    >>> _ = m.parameter("J", 0.01, unit="kg m^2"); _ = m.I("J", "J")
    >>> m.bonds("V -> k", "k -> shaft", "shaft -> J")
    >>> um = infer_units(m.spec())
    >>> um.parameters["k"].pretty(), um.signal_unit("J.f"), um.signal_unit("J.e")
    ('V s', 'rad/s', 'N m')
    """
    inf = _Infer(spec)
    inf.collect()
    inf.solve()
    return inf.unit_map()


def check_units(spec: ModelSpec) -> UnitMap:
    """:func:`infer_units`, raising on any mismatch or bad unit.

    Raises
    ------
    ModelError
        One problem, naming the element (file and line) and both units;
        :class:`~bondgraph.errors.ModelErrors` for several.

    Examples
    --------
    >>> from bondgraph.model import Model
    >>> m = Model("x"); _ = m.parameter("V", 5.0, unit="V"); _ = m.parameter("R", 2, unit="kg")
    >>> _ = m.Se("V", "V"); _ = m.R("R", "R"); m.bonds("V -> R")
    >>> try:
    ...     check_units(m.spec())
    ... except ModelError as exc:
    ...     print(exc.element, "|", exc.message.replace("; ", "\\n"))
    R | R value 'R' is in kg, but the resistance here must be in ohm (V/A)
    the bond units come from 'V'
    """
    um = infer_units(spec)
    if len(um.errors) == 1:
        raise um.errors[0]
    if um.errors:
        raise ModelErrors(list(um.errors))
    return um
