"""Unit text to SI: the built-in table, the pint fallback, :func:`to_si`, :func:`apply_units`.

The common units (the SI units, prefixed ones such as ``mH``, ``uF``, ``kohm``, and
every unit of the shipped models) are read from :data:`_TABLE`, so pint is imported
only for a unit outside it. Unit text is refused unless it is letters, digits, spaces,
``* / ^ **`` and parentheses (:func:`_tokens`), and no text ever reaches ``eval``.
"""
from __future__ import annotations

import math
import re
from dataclasses import replace
from fractions import Fraction
from functools import lru_cache

from ..errors import ModelError, ModelErrors, Source
from ..model import ModelSpec
from .dimension import (_A, _HZ, _KG, _M, _N, _NM, _S, _V, _W, DIMENSIONLESS, Dimension,
                        _frac)

__all__ = ["apply_units", "to_si"]

_PINT_DIMS = ("[mass]", "[length]", "[time]", "[current]", "[temperature]", "[substance]",
              "[luminosity]")
_PINT_BASE = ("kilogram", "meter", "second", "ampere", "kelvin", "mole", "candela")

# -- the built-in table: symbol -> (factor to SI, dimension) ------------------------------
_ONE = Fraction(1)
_TABLE = {**{sym: (_ONE, dim) for sym, dim in (
    ("kg", _KG), ("m", _M), ("s", _S), ("A", _A), ("K", Dimension(K=1)),
    ("mol", Dimension(mol=1)), ("cd", Dimension(cd=1)), ("rad", DIMENSIONLESS), ("Hz", _HZ),
    ("N", _N), ("J", _NM), ("W", _W), ("V", _V), ("ohm", _V / _A), ("H", _V * _S / _A),
    ("F", _A * _S / _V), ("C", _A * _S), ("Wb", _V * _S), ("T", _V * _S / _M ** 2),
    ("Pa", _N / _M ** 2), ("S", _A / _V))},
    "g": (Fraction(1, 1000), _KG), "deg": (math.pi / 180, DIMENSIONLESS),
    "min": (Fraction(60), _S), "h": (Fraction(3600), _S), "rpm": (2 * math.pi / 60, _HZ)}
"""Unit symbol -> (factor to SI, exact where it can be, and dimension); a test checks
every entry against pint."""
for _sym in ("V", "A", "ohm", "H", "F", "W", "J", "N", "Hz", "C", "s", "m", "g", "Pa", "Wb"):
    for _p, _n in zip("GMkmunp", (9, 6, 3, -3, -6, -9, -12)):
        _TABLE.setdefault(_p + _sym, (Fraction(10) ** _n * _TABLE[_sym][0], _TABLE[_sym][1]))

_UNIT_TOKEN = re.compile(r"(?P<ws>\s+)|(?P<name>[A-Za-z][A-Za-z0-9_]*)"
                         r"|(?P<num>\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)|(?P<op>\*\*|[*/^()])"
                         r"|(?P<neg>-(?=\d))", re.ASCII)
_MAX_UNIT = 100


class _UnitError(Exception):
    pass


def _tokens(unit: str) -> list:
    """The tokens of a unit text, or :class:`_UnitError` if it is not plainly a unit."""
    if not isinstance(unit, str) or not unit.strip():
        raise _UnitError(f"unit {unit!r} must be non-empty text")
    if len(unit) > _MAX_UNIT:
        raise _UnitError(f"unit text too long ({len(unit)} characters, limit {_MAX_UNIT})")
    toks, pos = [], 0
    while pos < len(unit):
        m = _UNIT_TOKEN.match(unit, pos)
        if m is None:
            raise _UnitError(f"unit '{unit}': unexpected character {unit[pos]!r} (a unit is "
                             "letters, digits, spaces, * / ^ ** and parentheses)")
        if m.lastgroup != "ws":
            if m.group() == "(" and toks and toks[-1][0] == "name":
                raise _UnitError(f"unit '{unit}': '{toks[-1][1]}(' looks like a call, not "
                                 "a unit")
            toks.append((m.lastgroup, m.group()))
        pos = m.end()
    return toks


def _from_table(toks) -> tuple[float, Dimension] | None:
    """Products of table symbols with integer exponents, pint's precedence: ``a/b c``
    is ``(a/b)*c``. None when the text needs more (pint then reads it)."""
    factor, dim, i, sign = _ONE, DIMENSIONLESS, 0, 1
    while i < len(toks):
        kind, text = toks[i]
        if kind == "name" and text in _TABLE:
            f, d = _TABLE[text]
        elif kind == "num" and text == "1":
            f, d = _ONE, DIMENSIONLESS
        else:
            return None
        i, n = i + 1, 1
        if i < len(toks) and toks[i][1] in ("^", "**"):
            neg = i + 1 < len(toks) and toks[i + 1][0] == "neg"
            j = i + 1 + neg
            if j >= len(toks) or not toks[j][1].isdigit():
                return None
            n, i = (-1 if neg else 1) * int(toks[j][1]), j + 1
        factor, dim = factor * f ** (sign * n), dim * d ** (sign * n)
        sign = 1
        if i < len(toks):
            if toks[i][1] not in ("*", "/"):
                if toks[i][0] != "name" and toks[i][1] != "1":
                    return None
            else:
                sign = -1 if toks[i][1] == "/" else 1
                i += 1
                if i == len(toks):
                    return None
    return factor, dim


_REGISTRY = None


def _registry():
    """pint's registry, created on first use (importing pint and building its registry
    cost ~0.25 s each here)."""
    global _REGISTRY
    if _REGISTRY is None:
        import pint
        _REGISTRY = pint.UnitRegistry()
    return _REGISTRY


@lru_cache(maxsize=1024)
def _convert(unit: str) -> tuple[float | Fraction, float, Dimension]:
    """``(factor, offset, dimension)``: SI value = value*factor + offset; an exact
    (Fraction) factor is applied as ``value*num/den``, so 0.329 mH is 0.000329 H."""
    toks = _tokens(unit)
    hit = _from_table(toks)
    if hit is not None:
        return hit[0], 0.0, hit[1]
    try:
        ureg = _registry()
        dims = ureg.Quantity(1.0, unit).dimensionality
        bad = sorted(set(dims) - set(_PINT_DIMS))
        if bad:
            raise _UnitError(f"unit '{unit}' has the dimension {', '.join(bad)}, which is not "
                             "an SI base dimension")
        exps = [_frac(float(dims.get(d, 0))) for d in _PINT_DIMS]
        target = " * ".join(f"{b} ** {float(e)!r}" for b, e in zip(_PINT_BASE, exps) if e) \
            or "dimensionless"
        v0 = float(ureg.Quantity(0.0, unit).to(target).magnitude)
        v1 = float(ureg.Quantity(1.0, unit).to(target).magnitude)
    except _UnitError:
        raise
    except Exception as exc:  # every pint error (undefined unit, syntax, offset units...)
        raise _UnitError(f"unit '{unit}' is not understood "
                         f"({type(exc).__name__}: {exc})") from None
    if not (math.isfinite(v0) and math.isfinite(v1) and v1 != v0):
        raise _UnitError(f"unit '{unit}' has no finite conversion to SI")
    return v1 - v0, v0, Dimension._of(exps)


def to_si(value: float, unit: str, *, what: str = "a value", source: Source | None = None,
          element: str | None = None) -> tuple[float, Dimension]:
    """Convert ``value`` in ``unit`` to SI base units; return the value and its dimension.

    Parameters
    ----------
    value : float
    unit : str
        E.g. ``"ohm"``, ``"N m s/rad"``, ``"kg m^2"``, ``"rpm"``. ``rad`` is dimensionless.
    what, source, element
        Named in the error: ``what`` is e.g. ``"parameter 'Rm'"``.

    Raises
    ------
    ModelError
        For unit text that is not plainly a unit, or that pint does not know.

    Examples
    --------
    >>> to_si(3.2e-4, "m/rad")
    (0.00032, Dimension('m'))
    >>> v, d = to_si(60.0, "rpm"); round(v, 9), d.pretty()
    (6.283185307, '1/s')
    >>> try:
    ...     to_si(1.0, "__import__('os')", what="parameter 'x'")
    ... except ModelError as exc:
    ...     print(exc.message[:50])
    parameter 'x': unit '__import__('os')': unexpected
    """
    try:
        if not isinstance(unit, str):
            raise _UnitError(f"unit must be text, got {unit!r}")
        factor, offset, dim = _convert(unit)
    except _UnitError as exc:
        raise ModelError(f"{what}: {exc}", source=source, element=element) from None
    if isinstance(factor, Fraction):
        return float(value) * factor.numerator / factor.denominator + offset, dim
    return float(value) * factor + offset, dim


class _SIUnit(str):
    """The unit of a parameter whose value :func:`apply_units` has already converted to
    SI. It is equal to, and displays as, the text given; it keeps apply_units idempotent
    (``with_parameters`` keeps it, so ``--set`` numbers, which are SI, stay as they are)."""

    __slots__ = ()


def apply_units(spec: ModelSpec) -> ModelSpec:
    """Return ``spec`` with every numeric parameter that has a unit converted to SI.

    The ``unit`` is kept as given, for display. An expression parameter with a unit keeps
    its expression (it is computed from SI values, so its unit must be an SI unit: ``N
    m/A`` or ``rad/s``, not ``mH`` or ``rpm``); :func:`check_units` checks its dimension.

    Raises
    ------
    ModelErrors
        Every unit that is refused or unknown, naming the parameter, file and line.

    Examples
    --------
    >>> from bondgraph.model import Model
    >>> m = Model("x"); _ = m.parameter("Jk", 0.15, unit="kg m^2")
    >>> _ = m.parameter("w", 60.0, unit="rpm")
    >>> [round(p.value, 6) for p in apply_units(m.spec()).parameters]
    [0.15, 6.283185]
    """
    errors, params = [], []
    for p in spec.parameters:
        if p.unit is None or isinstance(p.unit, _SIUnit):
            params.append(p)
            continue
        what = f"parameter '{p.name}'"
        try:        # to_si refuses a unit that is not text, naming the parameter
            value = p.value
            if isinstance(value, str):
                v, _ = to_si(1.0, p.unit, what=what, source=p.source, element=p.name)
                if abs(v - 1.0) > 1e-12 or to_si(0.0, p.unit)[0] != 0.0:
                    raise ModelError(f"{what}: an expression is computed in SI, so its unit "
                                     f"must be an SI unit, not '{p.unit}' (1 {p.unit} = {v:g} "
                                     "SI)", source=p.source, element=p.name)
            else:
                value, _ = to_si(value, p.unit, what=what, source=p.source, element=p.name)
            params.append(replace(p, value=value, unit=_SIUnit(p.unit)))
        except ModelError as exc:
            errors.append(exc)
            params.append(p)
    if errors:
        raise ModelErrors(errors)
    return replace(spec, parameters=tuple(params))
