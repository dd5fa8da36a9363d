"""Shorthands written out in the primitives: devices, and elements that place their bonds.

- A diode and a MOSFET (with or without its body diode) become switched 1-junctions,
  diode switches, resistors and their bonds (:func:`expand_diode`,
  :func:`expand_mosfet`).
- ``at`` and ``between`` on an element become its bonds (:func:`placed_bonds`).

The model-file reader (:mod:`bondgraph.yamlio`) and the DSL (:class:`bondgraph.Model`)
both use these functions; ``docs/model-format.md`` documents the result.
"""
from __future__ import annotations

import re

from .elements import ELEMENT_TYPES, Role
from .errors import Source
from .model import ElementSpec, SwitchSpec

__all__ = ["GROUND", "expand_diode", "expand_mosfet", "diode_resistor_name",
           "mosfet_resistor_name", "body_diode_name", "placed_bonds"]

#: A device terminal named ``ground`` is the circuit's reference: no bond is made to it.
GROUND = "ground"

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_UNSIGNED_NUMBER = re.compile(r"(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?\Z")


def placed_bonds(name: str, etype: str, at: str | None = None,
                 between: tuple[str, str] | None = None) -> list[tuple[str, str]]:
    """The bonds an element places itself, as ``(tail, head)`` pairs.

    ``at: J`` for a one-port: ``J -> name`` into R, C and I, ``name -> J`` out of a source.
    ``between: (a, b)`` for a two-port or a junction: ``a -> name``, ``name -> b``; a
    junction's end may be :data:`GROUND` (no bond). An unknown type places nothing (the
    graph reports it).

    Raises
    ------
    ValueError
        For a placement the format cannot mean (its message is the user's).

    >>> placed_bonds("R", "R", at="loop"), placed_bonds("V", "Se", at="loop")
    ([('loop', 'R')], [('V', 'loop')])
    >>> placed_bonds("k", "GY", between=("knee", "coil"))
    [('knee', 'k'), ('k', 'coil')]
    >>> placed_bonds("s", "1", between=("B", "ground"))
    [('B', 's')]
    """
    kind = ELEMENT_TYPES.get(etype)
    if kind is None or (at is None and between is None):
        return []
    if at is not None and between is not None:
        raise ValueError("give 'at' or 'between', not both")
    if kind.ports == 1:
        if at is None:
            raise ValueError(f"a one-port ({etype}) has one bond: place it with 'at: "
                             "<junction>', not 'between'")
        if at == GROUND:
            raise ValueError(f"'at: {GROUND}': a one-port is placed at a junction (on a "
                             "circuit node A, to the reference: 'at: A')")
        return [(name, at)] if kind.role is Role.SOURCE else [(at, name)]
    if between is None:
        what = "a two-port" if kind.ports == 2 else "a junction"
        raise ValueError(f"{what} ({etype}) is placed with 'between: [from, to]', not 'at'")
    if len(between) != 2:
        raise ValueError(f"'between' must be a list of two names, [from, to], got "
                         f"{len(between)} items")
    tail, head = between
    if kind.ports == 2 and GROUND in between:
        raise ValueError(f"a two-port ({etype}) has two bonds: '{GROUND}' is not a junction")
    if tail == head == GROUND:
        raise ValueError(f"both ends of 'between' are '{GROUND}'")
    return ([(tail, name)] if tail != GROUND else []) + \
        ([(name, head)] if head != GROUND else [])


def _wrap(text: str) -> str:
    """``text`` as a factor of a product: as it is when it is a name or a number."""
    return text if _IDENT.match(text) or _UNSIGNED_NUMBER.match(text) else f"({text})"


def diode_resistor_name(name: str) -> str:
    """The resistor of diode ``name``: ``Rd`` and the name without a leading ``D``
    (``D3`` -> ``Rd3``, ``DQ1`` -> ``RdQ1``, ``X`` -> ``RdX``)."""
    return "Rd" + (name[1:] if len(name) > 1 and name[0] == "D" else name)


def mosfet_resistor_name(name: str) -> str:
    """The channel resistor of MOSFET ``name``: ``Ron`` and the name without a leading
    ``Q`` or ``M`` (``Q1`` -> ``Ron1``, ``HS`` -> ``RonHS``)."""
    return "Ron" + (name[1:] if len(name) > 1 and name[0] in "QM" else name)


def body_diode_name(name: str) -> str:
    """The body diode of MOSFET ``name``: ``D`` and the name (``Q1`` -> ``DQ1``; its
    resistor is then ``RdQ1``)."""
    return "D" + name


def expand_diode(name, anode, cathode, V_f, R_d, *, resistor=None, where=Source()):
    """The primitives of a diode: ``(elements, switches, bonds)``.

    A 1-junction ``name`` switched by a diode switch ``name`` (it conducts along its
    bonds' direction, anode to cathode), and a resistor (default
    :func:`diode_resistor_name`) with the law ``e = V_f + R_d*f``. Its bonds, in this
    order: ``anode -> name``, ``name -> cathode`` (none to a terminal that is
    :data:`GROUND`), ``name -> resistor``. Bonds are ``(tail, head)`` pairs.

    >>> els, sws, bonds = expand_diode("D3", "A", "rail", "V_f", "R_d")
    >>> [(e.name, e.type, e.switch, e.law) for e in els]
    [('D3', '1', 'D3', None), ('Rd3', 'R', None, 'e = V_f + R_d*f')]
    >>> [(w.name, w.kind) for w in sws], bonds
    ([('D3', 'diode')], [('A', 'D3'), ('D3', 'rail'), ('D3', 'Rd3')])
    """
    r = resistor or diode_resistor_name(name)
    elements = [ElementSpec(name, "1", switch=name, source=where),
                ElementSpec(r, "R", law=f"e = {_wrap(V_f)} + {_wrap(R_d)}*f", source=where)]
    bonds = ([(anode, name)] if anode != GROUND else []) + \
        ([(name, cathode)] if cathode != GROUND else []) + [(name, r)]
    return elements, [SwitchSpec(name, "diode", (), where)], bonds


def expand_mosfet(name, drain, source, gate, R_on, V_f=None, R_d=None, *, resistor=None,
                  body_diode=None, where=Source()):
    """The primitives of a MOSFET with (when ``V_f`` and ``R_d`` are given) its body diode.

    The channel: a 1-junction ``name`` switched by the switch ``gate`` (a pwm or table
    switch of the model), with a resistor of value ``R_on`` (default
    :func:`mosfet_resistor_name`); its bonds ``drain -> name``, ``name -> source``
    (none to :data:`GROUND`), ``name -> resistor``. Then the body diode, a diode (see
    :func:`expand_diode`) from source to drain named :func:`body_diode_name`.

    >>> els, sws, bonds = expand_mosfet("Q1", "A", "ground", "Q", "R_on", "V_f", "R_d")
    >>> [e.name for e in els], [w.name for w in sws]
    (['Q1', 'Ron1', 'DQ1', 'RdQ1'], ['DQ1'])
    >>> bonds
    [('A', 'Q1'), ('Q1', 'Ron1'), ('DQ1', 'A'), ('DQ1', 'RdQ1')]
    """
    r = resistor or mosfet_resistor_name(name)
    elements = [ElementSpec(name, "1", switch=gate, source=where),
                ElementSpec(r, "R", value=R_on, source=where)]
    bonds = ([(drain, name)] if drain != GROUND else []) + \
        ([(name, source)] if source != GROUND else []) + [(name, r)]
    switches = []
    if V_f is not None:
        d_els, switches, d_bonds = expand_diode(body_diode or body_diode_name(name),
                                                source, drain, V_f, R_d, where=where)
        elements += d_els
        bonds += d_bonds
    return elements, switches, bonds
