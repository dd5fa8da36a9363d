"""Causality assignment by SCAP (sequential causality assignment procedure).

Causality is recorded per bond as the element that *receives the effort*
(the end carrying the causal stroke). Order: fixed causality (sources, and
switched junctions that are off), preferred integral causality on storages
(those marked ``state: true`` first), propagation through junctions and
two-ports after every choice, then arbitrary choices on resistors, then on any
bond still free. A storage that cannot get integral causality gets derivative
causality; that is not an error, unless it is marked ``state: true`` and a
source or another preferred storage is what prevents it
(:func:`check_preferred_states`). No symbols are involved: only the graph and
enum labels.

Examples
--------
>>> from bondgraph.model import Model
>>> from bondgraph.graph import build_graph
>>> m = Model("rc"); m.parameters(E=1.0, R=1.0, C=1.0)
>>> for name, kind in [("E", "Se"), ("R", "R"), ("C", "C")]: _ = m.add(name, kind, value=name)
>>> _ = m.junction1("j")
>>> m.bonds("E -> j", "j -> R", "j -> C")
>>> c = assign_causality(build_graph(m.spec()))
>>> c.storage["C"]
<StorageCausality.INTEGRAL: 'integral'>
>>> c.effort_to["b2"]  # the 1-junction imposes the effort on R: R = e/f form
'R'
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from types import MappingProxyType
from typing import Mapping

from .elements import Role
from .errors import CausalityConflict, DerivationError, ModelError
from .graph import BondGraph

__all__ = ["StorageCausality", "Causality", "assign_causality", "check_preferred_states",
           "check_initial", "source_fixed_storages"]


class StorageCausality(Enum):
    INTEGRAL = "integral"
    DERIVATIVE = "derivative"


@dataclass(frozen=True)
class Causality:
    """Result of SCAP.

    Attributes
    ----------
    effort_to : mapping bond -> element that receives the bond's effort
    storage : mapping storage name -> :class:`StorageCausality`
    reason : mapping bond -> how it was decided (``"fixed by Se 'V'"``, ...)
    mode : mapping switch -> on/off used for switched junctions
    """

    effort_to: Mapping[str, str]
    storage: Mapping[str, StorageCausality]
    reason: Mapping[str, str]
    mode: Mapping[str, bool]

    def receives_effort(self, bond: str, element: str) -> bool:
        return self.effort_to[bond] == element

    @property
    def derivative_storages(self) -> tuple[str, ...]:
        return tuple(k for k, v in self.storage.items() if v is StorageCausality.DERIVATIVE)


class _Conflict(Exception):
    def __init__(self, message, elements):
        super().__init__(message)
        self.elements = elements


class _Scap:
    def __init__(self, bg: BondGraph, mode: Mapping[str, bool]):
        self.bg = bg
        self.mode = mode
        self.eff = {b: None for b in bg.graph.graph["bond_order"]}
        self.why = {}
        self.origin = {}

    def other(self, bond, element):
        tail, head = self.bg.bond_ends(bond)
        return head if element == tail else tail

    def is_off(self, name):
        sw = self.bg.element(name).switch
        return sw is not None and not self.mode.get(sw, True)

    def set(self, bond, receiver, why, origin, queue):
        cur = self.eff[bond]
        if cur is not None:
            if cur != receiver:
                raise _Conflict(
                    f"bond '{bond}' must carry effort into '{receiver}' ({why}), but its "
                    f"effort already goes into '{cur}' ({self.why[bond]})",
                    (origin, self.origin[bond]))
            return
        self.eff[bond] = receiver
        self.why[bond] = why
        self.origin[bond] = origin
        queue.extend(self.bg.bond_ends(bond))

    def propagate(self, queue):
        while queue:
            name = queue.pop()
            self.rule(name, queue)

    def rule(self, name, queue):
        et = self.bg.etype(name)
        bonds = [b for b, _ in self.bg.bonds_of(name)]
        known = {b: self.eff[b] for b in bonds if self.eff[b] is not None}
        free = [b for b in bonds if self.eff[b] is None]
        el = self.bg.element(name)
        if et.role is Role.SOURCE:
            want = name if el.type == "Sf" else self.other(bonds[0], name)
            if bonds[0] in known and known[bonds[0]] != want:
                what = "flow" if el.type == "Sf" else "effort"
                there = self.other(bonds[0], name)
                raise _Conflict(f"source '{name}' cannot impose its {what} on '{there}': "
                                f"'{self.origin[bonds[0]]}' already imposes it "
                                f"({self.why[bonds[0]]})",
                                (name, self.origin[bonds[0]], there))
            return
        if et.role is Role.JUNCTION:
            if self.is_off(name):
                return
            # 0: exactly one bond brings effort in; 1: exactly one bond takes effort out.
            inward = el.type == "0"
            chosen = [b for b, r in known.items() if (r == name) == inward]
            if len(chosen) > 1:
                srcs = tuple(dict.fromkeys(self.origin[b] for b in chosen))
                what = "effort" if inward else "flow"
                raise _Conflict(f"{len(chosen)} bonds impose the {what} of {el.type}-junction "
                                f"'{name}' (from {', '.join(map(repr, srcs))})",
                                srcs + (name,))
            if len(chosen) == 1:
                for b in free:
                    recv = self.other(b, name) if inward else name
                    self.set(b, recv, f"propagated at '{name}'", self.origin[chosen[0]], queue)
            elif len(free) == 1:
                recv = name if inward else self.other(free[0], name)
                self.set(free[0], recv, f"propagated at '{name}'",
                         self.origin.get(bonds[0], name), queue)
            elif not free:
                what = "effort" if inward else "flow"
                srcs = tuple(dict.fromkeys(self.origin[b] for b in bonds))
                raise _Conflict(f"nothing determines the {what} of {el.type}-junction "
                                f"'{name}' (every bond has it imposed from outside: "
                                f"{', '.join(map(repr, srcs))})", srcs + (name,))
            return
        if et.role is Role.TWO_PORT and known and free:
            (b0, r0), = known.items()
            into = r0 == name
            transformer = el.type in ("TF", "MTF")
            recv_into = (not into) if transformer else into
            self.set(free[0], name if recv_into else self.other(free[0], name),
                     f"propagated through {el.type} '{name}'", self.origin[b0], queue)

    def attempt(self, bond, receiver, why, origin):
        """Assign and propagate; on conflict, undo and re-raise."""
        saved = (dict(self.eff), dict(self.why), dict(self.origin))
        try:
            self.set(bond, receiver, why, origin, queue := [])
            self.propagate(queue)
        except _Conflict:
            self.eff, self.why, self.origin = saved
            raise


def assign_causality(bg: BondGraph, mode: Mapping[str, bool] | None = None) -> Causality:
    """Assign causality to every bond of ``bg`` for the given switch ``mode``.

    Parameters
    ----------
    bg : BondGraph
    mode : mapping of switch name to bool, optional
        Switch states; missing switches are on. Off 1-junctions impose zero
        flow on all their bonds, off 0-junctions zero effort.

    Returns
    -------
    Causality

    Raises
    ------
    CausalityConflict
        If sources (or off switches) impose contradictory causality, naming
        the elements involved.
    ModelError
        If a storage marked ``state: true`` cannot take integral causality
        (:func:`check_preferred_states`).
    """
    mode = dict(mode or {})
    s = _Scap(bg, mode)
    spec = bg.spec

    def fixed(bond, receiver, why, origin):
        try:
            s.attempt(bond, receiver, why, origin)
        except _Conflict as exc:
            el = bg.element(exc.elements[0])
            raise CausalityConflict(f"causality conflict: {exc}", elements=tuple(
                dict.fromkeys(exc.elements)), source=el.source) from None

    for e in spec.elements:
        et = bg.etype(e.name)
        bonds = [b for b, _ in bg.bonds_of(e.name)]
        if et.role is Role.SOURCE:
            recv = e.name if e.type == "Sf" else s.other(bonds[0], e.name)
            fixed(bonds[0], recv, f"fixed by {e.type} '{e.name}'", e.name)
        elif et.role is Role.JUNCTION and s.is_off(e.name):
            for b in bonds:
                recv = e.name if e.type == "1" else s.other(b, e.name)
                fixed(b, recv, f"switch '{e.switch}' off at '{e.name}'", e.name)

    storages = [e for e in spec.elements if bg.etype(e.name).role is Role.STORAGE]
    preferred = [e for e in storages if e.state]
    if preferred:
        check_preferred_states(bg)
    kind = {}
    for e in preferred + [e for e in storages if not e.state]:   # preferred ones first
        (b, _), = bg.bonds_of(e.name)
        integral_recv = e.name if e.type == "I" else s.other(b, e.name)
        if s.eff[b] is None:
            note = " (state: true)" if e.state else ""
            try:
                s.attempt(b, integral_recv, f"integral causality on {e.type} '{e.name}'"
                          f"{note}", e.name)
            except _Conflict:   # a preferred one only here when this mode's switches force it
                deriv = s.other(b, e.name) if e.type == "I" else e.name
                fixed(b, deriv, f"derivative causality on {e.type} '{e.name}'", e.name)
        kind[e.name] = (StorageCausality.INTEGRAL if s.eff[b] == integral_recv
                        else StorageCausality.DERIVATIVE)
    storage = {e.name: kind[e.name] for e in storages}

    for e in spec.elements:
        if bg.etype(e.name).role is Role.RESISTOR:
            (b, _), = bg.bonds_of(e.name)
            if s.eff[b] is None:
                _either(s, fixed, b, e.name, f"arbitrary choice on R '{e.name}'")
    for b in list(s.eff):
        if s.eff[b] is None:
            tail, head = bg.bond_ends(b)
            _either(s, fixed, b, head, f"arbitrary choice on bond '{b}'")
    if any(v is None for v in s.eff.values()):  # pragma: no cover - SCAP always closes
        raise DerivationError("causality could not be completed")
    return Causality(MappingProxyType(dict(s.eff)), MappingProxyType(storage),
                     MappingProxyType(dict(s.why)), MappingProxyType(mode))


def check_initial(bg: BondGraph, el) -> None:
    """A storage in derivative causality in a model without switches, rigidly coupled to
    another storage (not slaved to a source: that case is a known jump at t = 0), never
    carries a state, so an ``initial`` on it would be silently unused: an error naming it."""
    if el.initial and not bg.spec.switches and el.name not in source_fixed_storages(bg):
        raise ModelError(
            f"'initial: {el.initial}' is never used: {el.type} '{el.name}' takes derivative "
            "causality (it is rigidly coupled to a storage that carries the state); give "
            f"the initial value on that storage, or mark '{el.name}' 'state: true'",
            source=el.source, element=el.name)


def check_preferred_states(bg: BondGraph) -> None:
    """Check that every storage marked ``state: true`` can take integral causality.

    Only the sources' fixed causality and the preferred storages themselves are
    assigned (every switch on), each followed by its propagation, which makes only
    forced choices. So a conflict means that no causal assignment honours the
    preference: the storage is forced into derivative causality by a source, or it
    is rigidly coupled to another preferred storage. A switch that is off in some
    mode may still force a preferred storage into derivative causality there; that
    mode then slaves it, as it would any storage.

    Raises
    ------
    ModelError
        Naming the storage (file, line, element) and what prevents it.

    Examples
    --------
    >>> from bondgraph.model import Model
    >>> from bondgraph.graph import build_graph
    >>> m = Model("two"); m.parameters(J1=1.0, J2=2.0, k=3.0)
    >>> _ = m.I("J1", "J1", state=True); _ = m.I("J2", "J2", state=True)
    >>> _ = m.TF("k", "k"); _ = m.junction1("a"); _ = m.junction1("b")
    >>> m.bonds("a -> J1", "a -> k", "k -> b", "b -> J2")
    >>> import textwrap
    >>> try:
    ...     check_preferred_states(build_graph(m.spec()))
    ... except ModelError as exc:
    ...     print(textwrap.fill(str(exc), 80))
    <dsl>: element 'J2': 'state: true' on I 'J2' cannot be honoured: it is rigidly
    coupled to I 'J1', also marked 'state: true', and only one of them can carry the
    state
    """
    s = _Scap(bg, {})
    try:
        for e in bg.spec.elements:
            if bg.etype(e.name).role is Role.SOURCE:
                (b, _), = bg.bonds_of(e.name)
                recv = e.name if e.type == "Sf" else s.other(b, e.name)
                s.attempt(b, recv, f"fixed by {e.type} '{e.name}'", e.name)
    except _Conflict:
        return          # the sources conflict: assign_causality reports that itself
    for e in bg.spec.elements:
        if not (e.state and bg.etype(e.name).role is Role.STORAGE):
            continue
        (b, _), = bg.bonds_of(e.name)
        recv = e.name if e.type == "I" else s.other(b, e.name)
        try:
            s.attempt(b, recv, f"integral causality on {e.type} '{e.name}' (state: true)",
                      e.name)
        except _Conflict as exc:
            others = [n for n in exc.elements if n != e.name and
                      bg.etype(n).role in (Role.SOURCE, Role.STORAGE)]
            who = bg.element(others[0]) if others else None
            if who is not None and bg.etype(who.name).role is Role.STORAGE:
                why = (f"it is rigidly coupled to {who.type} '{who.name}', also marked "
                       "'state: true', and only one of them can carry the state")
            elif who is not None:
                what = "flow" if who.type == "Sf" else "effort"
                why = (f"{who.type} '{who.name}' imposes its {what}, which forces it into "
                       "derivative causality")
            else:
                why = f"it is forced into derivative causality ({exc})"  # pragma: no cover
            raise ModelError(f"'state: true' on {e.type} '{e.name}' cannot be honoured: "
                             f"{why}", source=e.source, element=e.name) from None


def _either(s, fixed, bond, element, why):
    try:
        s.attempt(bond, element, why, element)
    except _Conflict:
        fixed(bond, s.other(bond, element), why, element)


def source_fixed_storages(bg: BondGraph) -> tuple[str, ...]:
    """Storages in derivative causality in *every* mode, slaved to a source.

    Only the sources' own causality is propagated, and only as a common
    variable (the effort of a 0-junction, the flow of a 1-junction, through
    two-ports), never through a switched junction. A storage reached this way
    has the same constraint in every switch mode (its state is a function of
    the source and of the two-port moduli), so a switched model need not carry
    it as a state.

    Examples
    --------
    >>> from bondgraph.model import Model
    >>> from bondgraph.graph import build_graph
    >>> m = Model("drive"); m.parameters(w=1.0, J=1.0, b=1.0, k=1.0, L=1.0)
    >>> _ = m.Sf("w", "w"); _ = m.junction1("shaft"); _ = m.I("J", "J"); _ = m.R("b", "b")
    >>> _ = m.GY("k", "k"); _ = m.junction1("coil"); _ = m.I("L", "L")
    >>> m.bonds("w -> shaft", "shaft -> J", "shaft -> b", "shaft -> k", "k -> coil",
    ...         "coil -> L")
    >>> source_fixed_storages(build_graph(m.spec()))
    ('J',)
    """
    s = _Scap(bg, {})
    queue = []
    for e in bg.spec.elements:
        if bg.etype(e.name).role is Role.SOURCE:
            (b, _), = bg.bonds_of(e.name)
            recv = e.name if e.type == "Sf" else s.other(b, e.name)
            s.eff[b] = recv
            queue.extend(bg.bond_ends(b))
    while queue:
        name = queue.pop()
        el = bg.element(name)
        et = bg.etype(name)
        bonds = [b for b, _ in bg.bonds_of(name)]
        known = {b: s.eff[b] for b in bonds if s.eff[b] is not None}
        free = [b for b in bonds if s.eff[b] is None]
        if et.role is Role.JUNCTION and el.switch is None:
            inward = el.type == "0"
            chosen = [b for b, r in known.items() if (r == name) == inward]
            if len(chosen) != 1:
                continue                  # no common variable imposed (or a conflict)
            for b in free:
                s.eff[b] = s.other(b, name) if inward else name
                queue.extend(bg.bond_ends(b))
        elif et.role is Role.TWO_PORT and len(known) == 1 and free:
            (b0, r0), = known.items()
            recv_into = (r0 != name) if el.type in ("TF", "MTF") else (r0 == name)
            s.eff[free[0]] = name if recv_into else s.other(free[0], name)
            queue.extend(bg.bond_ends(free[0]))
    out = []
    for e in bg.spec.elements:
        if bg.etype(e.name).role is Role.STORAGE:
            (b, _), = bg.bonds_of(e.name)
            integral_recv = e.name if e.type == "I" else s.other(b, e.name)
            if s.eff[b] is not None and s.eff[b] != integral_recv:
                out.append(e.name)
    return tuple(out)
