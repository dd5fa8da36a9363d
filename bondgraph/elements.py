"""The element library, as data.

Each element type declares its ports, what it accepts (a linear ``value``, a
nonlinear ``law``, a ``modulus``) and its role in causality. Nothing here is
symbolic; the compiler reads this table.

Conventions (power flows along the half-arrow of each bond):

- one-port R, C, I: element variables are oriented so that ``e*f`` is the
  power *into* the element;
- sources Se, Sf: oriented so that ``e*f`` is the power *delivered*;
- two-ports TF, GY, MTF, MGY: exactly one bond in (port 1) and one out
  (port 2). TF: ``e1 = m*e2, f2 = m*f1``. GY: ``e1 = r*f2, e2 = r*f1``;
- 0-junction: common effort, signed flows sum to zero; 1-junction: dual.

Examples
--------
>>> ELEMENT_TYPES["GY"].ports
2
>>> ELEMENT_TYPES["C"].law_targets
('e',)
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

__all__ = ["Role", "ElementType", "ELEMENT_TYPES", "SWITCH_KINDS"]


class Role(Enum):
    """What part an element plays in causality assignment (SCAP's order)."""

    SOURCE = "source"
    STORAGE = "storage"
    RESISTOR = "resistor"
    TWO_PORT = "two-port"
    JUNCTION = "junction"


@dataclass(frozen=True)
class ElementType:
    """One row of the element table.

    Attributes
    ----------
    name : str
        Type name as written in models (``"R"``, ``"0"``...).
    role : Role
    ports : int or None
        Number of bonds; None for junctions (two or more).
    value : bool
        Accepts a linear ``value`` (resistance, capacitance, inertance, or a
        source's value).
    law_targets : tuple of str
        Left-hand sides a nonlinear ``law`` may define (``"e = ..."``).
    law_variables : tuple of str
        Names a law's right-hand side may use besides parameters and signals.
    modulus : str or None
        ``"parameter"`` for TF/GY, ``"signal"`` for MTF/MGY, None otherwise.
    state : str or None
        Energy variable of a storage: ``"q"`` (C) or ``"p"`` (I).
    description : str
    """

    name: str
    role: Role
    ports: int | None
    value: bool = False
    law_targets: tuple[str, ...] = ()
    law_variables: tuple[str, ...] = ()
    modulus: str | None = None
    state: str | None = None
    description: str = ""


ELEMENT_TYPES: dict[str, ElementType] = {t.name: t for t in (
    ElementType("Se", Role.SOURCE, 1, value=True,
                description="effort source; value may depend on t"),
    ElementType("Sf", Role.SOURCE, 1, value=True,
                description="flow source; value may depend on t"),
    ElementType("R", Role.RESISTOR, 1, value=True, law_targets=("e", "f"),
                law_variables=("e", "f"),
                description="resistor: e = value*f, or law 'e = g(f)' / 'f = g(e)'"),
    ElementType("C", Role.STORAGE, 1, value=True, law_targets=("e",),
                law_variables=("q",), state="q",
                description="capacitor: e = q/value, or law 'e = g(q)'"),
    ElementType("I", Role.STORAGE, 1, value=True, law_targets=("f",),
                law_variables=("p",), state="p",
                description="inertia: f = p/value, or law 'f = g(p)'"),
    ElementType("TF", Role.TWO_PORT, 2, modulus="parameter",
                description="transformer: e1 = m*e2, f2 = m*f1"),
    ElementType("GY", Role.TWO_PORT, 2, modulus="parameter",
                description="gyrator: e1 = r*f2, e2 = r*f1"),
    ElementType("MTF", Role.TWO_PORT, 2, modulus="signal",
                description="modulated transformer; modulus may use signals"),
    ElementType("MGY", Role.TWO_PORT, 2, modulus="signal",
                description="modulated gyrator; modulus may use signals"),
    ElementType("0", Role.JUNCTION, None,
                description="0-junction: common effort, flows sum to zero"),
    ElementType("1", Role.JUNCTION, None,
                description="1-junction: common flow, efforts sum to zero"),
)}

#: Kinds of switch that may drive a switched junction.
SWITCH_KINDS = ("pwm", "table", "diode")
