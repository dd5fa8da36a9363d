"""The model as a networkx graph, and its validation.

Nodes are elements (attribute ``spec``, ``etype``); edges are bonds, directed
along the power half-arrow, keyed by bond name. :func:`build_graph` checks
everything first and then raises once, with every problem located by file,
line and element.

Examples
--------
>>> from bondgraph.model import Model
>>> m = Model("r"); m.parameters(E=1.0, R=2.0)
>>> _ = m.Se("E", "E"); _ = m.R("R", "R"); _ = m.bond("E", "R")
>>> bg = build_graph(m.spec())
>>> bg.bonds_of("R")
[('b1', 'in')]
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import networkx as nx

from .elements import ELEMENT_TYPES, SWITCH_KINDS, Role
from .errors import ExpressionError, ModelError, ModelErrors
from .expr import names_in
from .model import ModelSpec
from .validate import efficiency_errors

__all__ = ["BondGraph", "build_graph", "TIME", "state_name", "input_name"]

TIME = "t"
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


@dataclass(frozen=True)
class BondGraph:
    """A validated model: its spec and the networkx multigraph of bonds."""

    spec: ModelSpec
    graph: nx.MultiDiGraph

    def etype(self, name):
        return ELEMENT_TYPES[self.graph.nodes[name]["spec"].type]

    def element(self, name):
        return self.graph.nodes[name]["spec"]

    def bonds_of(self, name) -> list[tuple[str, str]]:
        """Bonds at an element as ``(bond, "in" | "out")``, in declaration order."""
        order = self.graph.graph["bond_order"]
        out = [(k, "in") for _, _, k in self.graph.in_edges(name, keys=True)]
        out += [(k, "out") for _, _, k in self.graph.out_edges(name, keys=True)]
        return sorted(out, key=lambda kv: order[kv[0]])

    def bond_ends(self, bond) -> tuple[str, str]:
        return self.graph.graph["bond_ends"][bond]

    def elements_with(self, *roles: Role) -> list[str]:
        return [e.name for e in self.spec.elements if self.etype(e.name).role in roles]


MAX_SWITCHES = 62   # as solvers._common: a mode is a bit mask in an int64


def build_graph(spec: ModelSpec) -> BondGraph:
    """Validate ``spec`` and return its :class:`BondGraph`.

    Raises
    ------
    ModelErrors
        Listing every problem found: unknown element types, dangling or doubly
        connected ports, duplicate names, bonds to unknown elements, missing
        parameters, junctions with fewer than two bonds, signals naming nothing.
    """
    errors: list[ModelError] = []
    if len(spec.switches) > MAX_SWITCHES:
        extra = spec.switches[MAX_SWITCHES]
        errors.append(ModelError(f"{len(spec.switches)} switches: at most {MAX_SWITCHES} are "
                                 "supported (a mode is a 64-bit mask); this is the first "
                                 "beyond", source=extra.source, element=extra.name))
    g = nx.MultiDiGraph(name=spec.name)
    elements = {}
    for e in spec.elements:
        if e.name in elements:
            first = elements[e.name].source
            errors.append(ModelError(f"duplicate name (first defined at {first})",
                                     source=e.source, element=e.name))
            continue
        elements[e.name] = e
        if not _IDENT.match(e.name) or e.name == TIME:
            errors.append(ModelError("element names must be identifiers (letters, digits, _) "
                                     f"other than '{TIME}'", source=e.source, element=e.name))
        if e.type not in ELEMENT_TYPES:
            errors.append(ModelError(f"unknown element type '{e.type}' (known: "
                                     f"{', '.join(ELEMENT_TYPES)})", source=e.source,
                                     element=e.name))
        g.add_node(e.name, spec=e)

    order, ends = {}, {}
    for i, b in enumerate(spec.bonds):
        bad = [n for n in (b.tail, b.head) if n not in elements]
        for n in bad:
            errors.append(ModelError(f"bond '{b.name}' ({b.tail} -> {b.head}) names an "
                                     f"unknown element '{n}'", source=b.source, element=n))
        if b.name in order:
            errors.append(ModelError(f"duplicate bond name '{b.name}'", source=b.source))
        if not _IDENT.match(b.name):
            errors.append(ModelError(f"bond name '{b.name}' must be an identifier",
                                     source=b.source))
        if b.tail == b.head and not bad:
            errors.append(ModelError(f"bond '{b.name}' connects '{b.tail}' to itself",
                                     source=b.source, element=b.tail))
        if bad or b.name in order or b.tail == b.head:
            continue
        order[b.name] = i
        ends[b.name] = (b.tail, b.head)
        g.add_edge(b.tail, b.head, key=b.name, spec=b)
    g.graph["bond_order"] = order
    g.graph["bond_ends"] = ends

    for name, e in elements.items():
        et = ELEMENT_TYPES.get(e.type)
        if et is None:
            continue
        n_in, n_out = g.in_degree(name), g.out_degree(name)
        if et.ports == 1 and n_in + n_out != 1:
            what = "dangling port: no bond" if n_in + n_out == 0 else \
                f"doubly connected port: {n_in + n_out} bonds on a one-port"
            errors.append(ModelError(what, source=e.source, element=name))
        elif et.ports == 2 and (n_in, n_out) != (1, 1):
            errors.append(ModelError(
                f"a two-port needs exactly one bond in and one out, has {n_in} in and "
                f"{n_out} out (dangling or doubly connected port)", source=e.source,
                element=name))
        elif et.role is Role.JUNCTION and n_in + n_out < 2:
            errors.append(ModelError(f"junction with fewer than two bonds ({n_in + n_out})",
                                     source=e.source, element=name))

    errors += _check_names(spec, elements)
    errors += efficiency_errors(spec)
    if not errors:                       # units are checked on a sound structure only
        from .units import infer_units
        errors += list(infer_units(spec).errors)
    if errors:
        raise ModelErrors(errors)
    return BondGraph(spec, g)


def state_name(element) -> str | None:
    """The state of a storage element (``p_<I>``, ``q_<C>``), None for other types."""
    et = ELEMENT_TYPES.get(element.type)
    return f"{et.state}_{element.name}" if et is not None and et.state else None


def input_name(element) -> str:
    """The input symbol of a source: its own effort (Se) or flow (Sf), ``V.e``."""
    return f"{element.name}.{'e' if element.type == 'Se' else 'f'}"


_AUTO_FIELDS = ("value", "law", "modulus", "initial")


def _check_namespaces(spec: ModelSpec, elements: dict) -> list[ModelError]:
    """Time is reserved; parameters, signals, states and bond/element signals never share a
    name. A clash is an error that names both."""
    errors = []
    owner: dict[str, tuple[str, object]] = {}      # name -> (what, spec item)

    def claim(name, what, item, element):
        if name == TIME:
            errors.append(ModelError(f"{what} '{name}': the name '{TIME}' is reserved for "
                                     "time", source=item.source, element=element))
            return
        if name in owner:
            first, other = owner[name]
            errors.append(ModelError(f"{what} '{name}' clashes with {first} '{name}' "
                                     f"(at {other.source})", source=item.source,
                                     element=element))
            return
        owner[name] = (what, item)

    for p in spec.parameters:
        head, dot, field = p.name.partition(".")
        auto = dot and field in _AUTO_FIELDS and (head in elements or
                                                  any(s.name == head for s in spec.signals))
        if not auto and not _IDENT.match(p.name):
            errors.append(ModelError(f"parameter name '{p.name}' must be an identifier "
                                     "(letters, digits, _)", source=p.source, element=p.name))
        claim(p.name, "parameter", p, p.name)
    for e in elements.values():
        name = state_name(e)
        if name is not None:
            claim(name, f"the state of {e.type} '{e.name}'", e, e.name)
    for s in spec.signals:
        if s.name in elements:
            errors.append(ModelError(f"signal '{s.name}' clashes with element '{s.name}' "
                                     f"(at {elements[s.name].source})", source=s.source,
                                     element=s.name))
        claim(s.name, "signal", s, s.name)
    for b in spec.bonds:
        if b.name in elements:     # 'b1.e' would name both the bond and the element
            errors.append(ModelError(f"bond '{b.name}' ({b.tail} -> {b.head}) has the name "
                                     f"of element '{b.name}' (at {elements[b.name].source}): "
                                     "their signals would clash; name the bond",
                                     source=b.source, element=b.name))
    return errors


def _check_names(spec: ModelSpec, elements: dict) -> list[ModelError]:
    """Fields present where required, and every name in every expression defined."""
    errors = _check_namespaces(spec, elements)
    params = {p.name: p for p in spec.parameters}
    signals = {}
    for s in spec.signals:
        signals.setdefault(s.name, s)
        target = elements.get(s.integral_of)
        if target is None:
            errors.append(ModelError(f"signal '{s.name}' names nothing: no element "
                                     f"'{s.integral_of}'", source=s.source, element=s.name))
        elif target.type != "1" and ELEMENT_TYPES.get(target.type, None) is not None \
                and ELEMENT_TYPES[target.type].ports != 1:
            errors.append(ModelError(f"signal '{s.name}' integrates '{s.integral_of}', "
                                     "which has no single flow (use a 1-junction or a "
                                     "one-port)", source=s.source, element=s.name))
    switches = {w.name: w for w in spec.switches}

    def check(text, allowed, where, source, element):
        if text is None:
            return
        try:
            used = names_in(text)
        except ExpressionError as exc:
            errors.append(ModelError(f"{where}: {exc.message}", source=source,
                                     element=element))
            return
        for n in sorted(used - allowed):
            hint = " (a signal, not allowed here)" if n in signals else ""
            errors.append(ModelError(f"{where} uses '{n}': missing parameter{hint}",
                                     source=source, element=element))

    pnames = set(params)
    for p in spec.parameters:
        if isinstance(p.value, float):
            if not math.isfinite(p.value):
                errors.append(ModelError(f"parameter '{p.name}' is not finite",
                                         source=p.source, element=p.name))
        else:
            check(p.value, pnames - {p.name}, f"parameter '{p.name}'", p.source, p.name)
    with_signals = pnames | set(signals)
    for e in elements.values():
        et = ELEMENT_TYPES.get(e.type)
        if et is None:
            continue
        if et.value and et.role is not Role.STORAGE and et.role is not Role.RESISTOR \
                and e.value is None:
            errors.append(ModelError("missing 'value'", source=e.source, element=e.name))
        if et.role in (Role.STORAGE, Role.RESISTOR):
            if (e.value is None) == (e.law is None):
                errors.append(ModelError("give exactly one of 'value' (linear) or 'law'",
                                         source=e.source, element=e.name))
        if e.law is not None and not et.law_targets:
            errors.append(ModelError(f"a {e.type} takes no 'law'", source=e.source,
                                     element=e.name))
        if et.modulus is None and e.modulus is not None:
            errors.append(ModelError(f"a {e.type} takes no 'modulus'", source=e.source,
                                     element=e.name))
        if et.modulus is not None and e.modulus is None:
            errors.append(ModelError("missing 'modulus'", source=e.source, element=e.name))
        if e.initial is not None and et.role is not Role.STORAGE:
            errors.append(ModelError("only C and I take 'initial'", source=e.source,
                                     element=e.name))
        if not isinstance(e.state, bool):
            errors.append(ModelError(f"'state' must be true or false, got {e.state!r}",
                                     source=e.source, element=e.name))
        elif e.state and et.role is not Role.STORAGE:
            errors.append(ModelError("only C and I take 'state' (a preferred state), not "
                                     f"a {e.type}", source=e.source, element=e.name))
        if e.switch is not None:
            if et.role is not Role.JUNCTION:
                errors.append(ModelError("only 0- and 1-junctions can be switched",
                                         source=e.source, element=e.name))
            elif e.switch not in switches:
                errors.append(ModelError(f"names an unknown switch '{e.switch}'",
                                         source=e.source, element=e.name))
        value_names = with_signals | ({TIME} if et.role is Role.SOURCE else set())
        check(e.value, value_names, "value", e.source, e.name)
        if e.law is not None:
            lhs, _, rhs = e.law.partition("=")
            if not rhs or lhs.strip() not in et.law_targets:
                errors.append(ModelError(
                    f"law must read '{' or '.join(t + ' = ...' for t in et.law_targets)}'",
                    source=e.source, element=e.name))
            else:
                law_vars = set(et.law_variables) - {lhs.strip()}
                check(rhs, with_signals | law_vars, "law", e.source, e.name)
        modulus_names = with_signals if et.modulus == "signal" else pnames
        check(e.modulus, modulus_names, "modulus", e.source, e.name)
        check(e.initial, pnames, "initial", e.source, e.name)
    for s in signals.values():
        check(s.initial, pnames, "initial", s.source, s.name)
    for w in switches.values():
        if w.kind not in SWITCH_KINDS:
            errors.append(ModelError(f"unknown switch kind '{w.kind}' (known: "
                                     f"{', '.join(SWITCH_KINDS)})", source=w.source,
                                     element=w.name))
        for key, val in w.options:
            if isinstance(val, str):
                check(val, pnames, key, w.source, w.name)
    return errors
