"""Model declaration: plain frozen data and the Python DSL that builds it.

A model is parameters, elements, bonds, signals and switches. Every field
that holds a quantity is an *expression string* in the safe grammar of
:mod:`bondgraph.expr`, so a model built in Python and one loaded from YAML
go through exactly the same code. A bare number given for an element field
becomes a parameter named ``"<element>_<field>"`` (``R_value``), so every number in
a model can be overridden.

Examples
--------
The reduced knee of Tucker & Fite (2010), Fig. 4:

>>> m = Model("rl")
>>> m.parameters(V=12.0, R=1.6, L=3.29e-4)
>>> _ = m.Se("V", value="V"); _ = m.R("R", value="R"); _ = m.I("L", value="L")
>>> _ = m.junction1("loop")
>>> m.bonds("V -> loop", "loop -> R", "loop -> L")
>>> spec = m.spec()
>>> [e.name for e in spec.elements]
['V', 'R', 'L', 'loop']
"""
from __future__ import annotations

import hashlib
import json
import numbers
from dataclasses import dataclass, field, replace

from .errors import ModelError, Source

__all__ = ["ParameterSpec", "ElementSpec", "BondSpec", "SignalSpec", "SwitchSpec",
           "EfficiencySpec", "ModelSpec", "Model", "parse_bond_text"]


@dataclass(frozen=True)
class ParameterSpec:
    """A named parameter: a number, or an expression of other parameters."""

    name: str
    value: float | str
    source: Source = Source()
    unit: str | None = None


@dataclass(frozen=True)
class ElementSpec:
    """One element. Quantity fields hold expression strings (or None)."""

    name: str
    type: str
    value: str | None = None
    law: str | None = None
    modulus: str | None = None
    initial: str | None = None
    switch: str | None = None
    source: Source = Source()
    #: a storage that should carry the state when it is rigidly coupled to others
    #: (see :func:`~bondgraph.causality.assign_causality`)
    state: bool = False
    #: an active element whose value may be negative (see
    #: :func:`bondgraph.validate.element_value_errors`)
    allow_negative: bool = False


@dataclass(frozen=True)
class BondSpec:
    """A bond; power flows from ``tail`` to ``head``."""

    name: str
    tail: str
    head: str
    source: Source = Source()


@dataclass(frozen=True)
class SignalSpec:
    """A displacement signal: the time integral of a junction's or element's flow."""

    name: str
    integral_of: str
    initial: str | None = None
    source: Source = Source()


@dataclass(frozen=True)
class SwitchSpec:
    """A switch driving switched junctions (see :mod:`bondgraph.switching`).

    ``kind`` is ``"pwm"`` (fields frequency, duty, phase), ``"table"``
    (``times``/``states``) or ``"diode"`` (autonomous).
    """

    name: str
    kind: str
    options: tuple[tuple[str, object], ...] = ()
    source: Source = Source()

    def option(self, key, default=None):
        return dict(self.options).get(key, default)


@dataclass(frozen=True)
class EfficiencySpec:
    """The efficiency a run reports: energy into ``stored_in`` over the energy from
    ``supplied_by`` (a source), or over the energy through the two-port ``through``
    (e.g. the electrical side of a motor's gyrator) when that is given."""

    stored_in: str
    supplied_by: str | None = None
    through: str | None = None
    source: Source = Source()

    @property
    def denominator(self) -> str:
        return self.through or self.supplied_by

    def describe(self) -> str:
        if self.through:
            return f"energy into {self.stored_in} over the energy through {self.through}"
        return f"energy into {self.stored_in} over the energy from {self.supplied_by}"


@dataclass(frozen=True)
class ModelSpec:
    """A whole model as plain, immutable data: the input of every compiler stage."""

    name: str
    parameters: tuple[ParameterSpec, ...] = ()
    elements: tuple[ElementSpec, ...] = ()
    bonds: tuple[BondSpec, ...] = ()
    signals: tuple[SignalSpec, ...] = ()
    switches: tuple[SwitchSpec, ...] = ()
    file: str = "<dsl>"
    description: str = ""
    #: the efficiency a run reports (see :class:`EfficiencySpec`)
    efficiency: EfficiencySpec | None = None

    def element(self, name: str) -> ElementSpec:
        for e in self.elements:
            if e.name == name:
                return e
        raise KeyError(name)

    def source_of(self, name: str | None) -> Source:
        """Where ``name`` (an element, switch, parameter or signal) is defined; the
        file alone when it is none of them."""
        for section in (self.elements, self.switches, self.parameters, self.signals):
            for item in section:
                if item.name == name:
                    return item.source
        return Source(self.file)

    def parameter_values(self) -> dict[str, float | str]:
        return {p.name: p.value for p in self.parameters}

    def with_parameters(self, overrides: dict[str, float]) -> "ModelSpec":
        """Return a copy with parameter values replaced (numbers only).

        Raises
        ------
        ModelError
            If a name is not a parameter of the model.
        """
        known = {p.name for p in self.parameters}
        for name, v in overrides.items():
            if name not in known:
                raise ModelError(f"--set {name}: no parameter of that name "
                                 f"(known: {', '.join(sorted(known))})",
                                 source=Source(self.file))
            if not isinstance(v, numbers.Real):
                raise ModelError(f"--set {name}: value must be a number, got {v!r}")
        params = tuple(replace(p, value=float(overrides[p.name])) if p.name in overrides
                       else p for p in self.parameters)
        return replace(self, parameters=params)


def parse_bond_text(text: str, source: Source = Source()) -> tuple[str, str]:
    """Split ``"a -> b"`` into ``("a", "b")``.

    >>> parse_bond_text("V -> j1")
    ('V', 'j1')
    """
    parts = [s.strip() for s in str(text).split("->")]
    if len(parts) != 2 or not all(parts):
        raise ModelError(f"bond '{text}' is not of the form 'tail -> head'", source=source)
    return parts[0], parts[1]


@dataclass
class Model:
    """Builder for a :class:`ModelSpec`, one call per element and bond.

    Element methods return the element name, so bonds can be written as
    ``m.bond(V, j1)``. An element may place its own bonds, as in a model file:
    ``at=`` a junction for a one-port, ``between=(from, to)`` for a two-port or a
    junction (:func:`bondgraph.devices.placed_bonds`); they are made at once.

    >>> m = Model("rl")
    >>> m.parameters(V=12.0, R=1.6, L=3.29e-4)
    >>> m.junction1("loop"); m.Se("V", "V", at="loop"); m.R("R", "R", at="loop")
    'loop'
    'V'
    'R'
    >>> [(b.tail, b.head) for b in m.spec().bonds]
    [('V', 'loop'), ('loop', 'R')]
    """

    name: str
    description: str = ""
    _parameters: dict = field(default_factory=dict)
    _elements: list = field(default_factory=list)
    _bonds: list = field(default_factory=list)
    _signals: list = field(default_factory=list)
    _switches: list = field(default_factory=list)
    _efficiency: EfficiencySpec | None = None

    # -- parameters --------------------------------------------------------
    def parameter(self, name: str, value: float | str, unit: str | None = None) -> str:
        self._parameters[name] = ParameterSpec(name, _number_or_text(value), unit=unit)
        return name

    def parameters(self, **values: float | str) -> None:
        for k, v in values.items():
            self.parameter(k, v)

    # -- elements ----------------------------------------------------------
    def add(self, name: str, type: str, *, value=None, law=None, modulus=None,
            initial=None, switch=None, state=False, allow_negative=False, at=None,
            between=None) -> str:
        """Add an element; ``state=True`` on a C or I prefers it as the state of the
        storages it is rigidly coupled to; ``allow_negative=True`` lets an active
        element's value be negative; ``at`` and ``between`` make its bonds (see the
        class)."""
        from .devices import placed_bonds
        if between is not None and (isinstance(between, str) or not all(
                isinstance(v, str) for v in between)):
            raise ModelError(f"'between' must be a pair of names (from, to), got "
                             f"{between!r}", element=name)
        try:
            placed = placed_bonds(name, str(type), at=at,
                                  between=tuple(between) if between is not None else None)
        except ValueError as exc:
            raise ModelError(str(exc), element=name) from None
        if not isinstance(state, bool):
            raise ModelError(f"'state' must be True or False, got {state!r}", element=name)
        if not isinstance(allow_negative, bool):
            raise ModelError(f"'allow_negative' must be True or False, got {allow_negative!r}",
                             element=name)
        fields = {}
        for key, v in (("value", value), ("law", law), ("modulus", modulus),
                       ("initial", initial)):
            if isinstance(v, numbers.Real) and not isinstance(v, bool):
                pname = f"{name}_{key}"
                if pname in self._parameters:
                    raise ModelError(f"'{key}={v!r}' would become parameter '{pname}', which "
                                     "the model already has; name the number as a parameter",
                                     element=name)
                self._parameters[pname] = ParameterSpec(pname, float(v))
                v = pname
            fields[key] = v
        self._elements.append(ElementSpec(name, str(type), switch=switch, state=state,
                                          allow_negative=allow_negative, **fields))
        for tail, head in placed:
            self.bond(tail, head)
        return name

    def Se(self, name, value, **kw): return self.add(name, "Se", value=value, **kw)
    def Sf(self, name, value, **kw): return self.add(name, "Sf", value=value, **kw)
    def R(self, name, value=None, **kw): return self.add(name, "R", value=value, **kw)
    def C(self, name, value=None, **kw): return self.add(name, "C", value=value, **kw)
    def I(self, name, value=None, **kw): return self.add(name, "I", value=value, **kw)  # noqa: E743
    def TF(self, name, modulus, **kw): return self.add(name, "TF", modulus=modulus, **kw)
    def GY(self, name, modulus, **kw): return self.add(name, "GY", modulus=modulus, **kw)
    def MTF(self, name, modulus, **kw): return self.add(name, "MTF", modulus=modulus, **kw)
    def MGY(self, name, modulus, **kw): return self.add(name, "MGY", modulus=modulus, **kw)
    def junction0(self, name, switch=None, **kw): return self.add(name, "0", switch=switch, **kw)
    def junction1(self, name, switch=None, **kw): return self.add(name, "1", switch=switch, **kw)

    # -- bonds, signals, switches -----------------------------------------
    def bond(self, tail: str, head: str, name: str | None = None) -> str:
        name = name or f"b{len(self._bonds) + 1}"
        self._bonds.append(BondSpec(name, tail, head))
        return name

    def bonds(self, *texts: str) -> None:
        for t in texts:
            self.bond(*parse_bond_text(t))

    def signal(self, name: str, integral_of: str, initial=None) -> str:
        if isinstance(initial, numbers.Real):
            pname = f"{name}.initial"
            self._parameters[pname] = ParameterSpec(pname, float(initial))
            initial = pname
        self._signals.append(SignalSpec(name, integral_of, initial))
        return name

    def switch(self, name: str, kind: str, **options) -> str:
        self._switches.append(SwitchSpec(name, kind, tuple(sorted(options.items()))))
        return name

    def efficiency(self, stored_in: str, supplied_by: str | None = None,
                   through: str | None = None) -> None:
        """Report energy into ``stored_in`` over the energy from ``supplied_by`` or through
        the two-port ``through``."""
        self._efficiency = EfficiencySpec(stored_in, supplied_by, through)

    def spec(self) -> ModelSpec:
        """Freeze the declaration into a :class:`ModelSpec`."""
        from .units import apply_units
        return apply_units(ModelSpec(self.name, tuple(self._parameters.values()),
                                     tuple(self._elements), tuple(self._bonds),
                                     tuple(self._signals), tuple(self._switches),
                                     description=self.description, efficiency=self._efficiency))


def _number_or_text(v):
    if isinstance(v, bool):
        raise ModelError(f"parameter value {v!r} is not a number or expression")
    if isinstance(v, numbers.Real):
        return float(v)
    return str(v)


def _structure(item) -> list:
    """The fields of a spec item that shape the equations (never its source)."""
    return [v for f, v in vars(item).items() if f != "source"]


def structure_key(spec: ModelSpec) -> str:
    """Hash of everything that shapes the equations; numeric parameter values excluded.

    Examples
    --------
    >>> m = Model("r"); m.parameters(R=1.0)
    >>> a = structure_key(m.spec()); m.parameters(R=2.0)
    >>> a == structure_key(m.spec())
    True
    """
    doc = [spec.name,
           [[p.name, "<number>" if isinstance(p.value, float) else p.value, p.unit]
            for p in spec.parameters],
           [_structure(e) for e in spec.elements], [_structure(b) for b in spec.bonds],
           [_structure(s) for s in spec.signals], [_structure(w) for w in spec.switches],
           None if spec.efficiency is None else _structure(spec.efficiency)]
    return hashlib.sha256(json.dumps(doc, default=str).encode()).hexdigest()


def numeric_values(spec: ModelSpec) -> dict[str, float]:
    """The numeric parameter values of ``spec`` (derived parameters excluded)."""
    return {p.name: p.value for p in spec.parameters if isinstance(p.value, float)}
