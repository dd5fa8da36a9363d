"""Units: parameters converted to SI (with pint), bond units inferred and checked.

A parameter may carry a unit (``{value: 1.6, unit: ohm}``, ``"3.2e-4 m/rad"``,
``"0.15 kg m^2"``). :func:`apply_units` converts its value to SI; a plain number
already is SI. :func:`infer_units` gives every bond an effort and a flow whose
product is power, inferred from the sources, storages and two-ports, and checks
them against every element law and modulus; :func:`check_units` raises on a
mismatch (exit 2), naming the element and both units.

A dimension is a vector of SI base exponents (kg, m, s, A, K, mol, cd). The radian
is dimensionless, as in SI, so ``N m s/rad`` is ``N m s``; for display, a flow of
``1/s`` on a bond whose effort is ``N m`` is shown as ``rad/s`` and its integral as
``rad`` (the checker cannot tell rad/s from Hz, the display can).

The common units (the SI units, prefixed ones such as ``mH``, ``uF``, ``kohm``, and
every unit of the shipped models) are read from a built-in table, so pint is
imported only for a unit outside it. Unit text is refused unless it is letters,
digits, spaces, ``* / ^ **`` and parentheses, and no text ever reaches ``eval``.
Expressions are read with the grammar of :mod:`bondgraph.expr` (same tokens, same
precedence) into dimensions directly, without sympy.

The package: :mod:`~bondgraph.units.dimension` (:class:`Dimension` and its names),
:mod:`~bondgraph.units.convert` (the table, pint, :func:`to_si`, :func:`apply_units`),
:mod:`~bondgraph.units.exprdim` (dimensions of expressions),
:mod:`~bondgraph.units.solve` (constraint propagation and blame),
:mod:`~bondgraph.units.infer` (:func:`infer_units`, :func:`check_units`) and
:mod:`~bondgraph.units.unitmap` (:class:`UnitMap`, the units for display).

Examples
--------
>>> to_si(470.0, "uF", what="parameter 'C1'")
(0.00047, Dimension('F'))
>>> from bondgraph.yamlio import loads
>>> spec = loads('''bondgraph: 1
... parameters: {V: {value: 12, unit: V}, R: {value: 2, unit: kohm}, L: {value: 1, unit: mH}}
... elements: {V: {type: Se, value: V}, j: {type: "1"},
...            R: {type: R, value: R}, L: {type: I, value: L}}
... bonds: [V -> j, j -> R, j -> L]''')
>>> apply_units(spec).parameter_values()["R"]
2000.0
>>> um = check_units(spec)
>>> um.signal_unit("L.f"), um.signal_unit("p_L"), um.signal_unit("L.E")
('A', 'V s', 'J')
"""
from __future__ import annotations

from .convert import apply_units, to_si
from .dimension import DIMENSIONLESS, Dimension
from .infer import check_units, infer_units
from .unitmap import UnitMap

__all__ = ["DIMENSIONLESS", "Dimension", "UnitMap", "apply_units", "check_units", "infer_units",
           "to_si"]
