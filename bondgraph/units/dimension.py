"""Dimensions: vectors of SI base exponents, and their conventional names.

The radian is dimensionless, as in SI; :func:`_flow_text` is where the display tells
``rad/s`` from ``1/s`` (a flow beside an effort in ``N m``), which the dimension cannot.

Examples
--------
>>> (_V / _A).pretty(), _flow_text(_HZ, _NM), _flow_text(_HZ, None)
('ohm', 'rad/s', '1/s')
"""
from __future__ import annotations

from fractions import Fraction

__all__ = ["DIMENSIONLESS", "Dimension"]

_BASE = ("kg", "m", "s", "A", "K", "mol", "cd")


def _frac(x) -> int | Fraction:
    """An exact exponent: an int where it is whole (fast), else a Fraction."""
    if type(x) is int:
        return x
    x = Fraction(x).limit_denominator(1000) if isinstance(x, float) else Fraction(x)
    return int(x) if x.denominator == 1 else x


class Dimension:
    """An immutable vector of SI base exponents (kg, m, s, A, K, mol, cd).

    ``*`` and ``/`` add and subtract exponents, ``**`` scales them.

    Examples
    --------
    >>> V = Dimension(kg=1, m=2, s=-3, A=-1)
    >>> V / Dimension(A=1)
    Dimension('ohm')
    >>> (V * Dimension(A=1)).pretty(), (Dimension(m=1) ** 2).pretty()
    ('W', 'm^2')
    >>> Dimension(kg=1, m=2, s=-3, A=-1, K=-1).pretty()
    'kg m^2 s^-3 A^-1 K^-1'
    """

    __slots__ = ("exponents",)

    def __init__(self, kg=0, m=0, s=0, A=0, K=0, mol=0, cd=0):
        object.__setattr__(self, "exponents", tuple(map(_frac, (kg, m, s, A, K, mol, cd))))

    @classmethod
    def _of(cls, exps) -> Dimension:
        d = object.__new__(cls)
        object.__setattr__(d, "exponents", tuple(map(_frac, exps)))
        return d

    def __setattr__(self, key, value):
        raise AttributeError("Dimension is immutable")

    def __mul__(self, other: Dimension) -> Dimension:
        return Dimension._of(a + b for a, b in zip(self.exponents, other.exponents))

    def __truediv__(self, other: Dimension) -> Dimension:
        return Dimension._of(a - b for a, b in zip(self.exponents, other.exponents))

    def __pow__(self, n) -> Dimension:
        n = _frac(n)
        return Dimension._of(a * n for a in self.exponents)

    def __eq__(self, other):
        return isinstance(other, Dimension) and self.exponents == other.exponents

    def __hash__(self):
        return hash(self.exponents)

    def __repr__(self):
        return f"Dimension({self.pretty()!r})"

    @property
    def dimensionless(self) -> bool:
        return not any(self.exponents)

    def base(self) -> str:
        """In base units: ``kg m/s^2``; one denominator after ``/``, more as ``^-n``."""
        def fmt(sym, e):
            return sym if e == 1 else f"{sym}^{e}" if e.denominator == 1 else f"{sym}^({e})"
        num = [fmt(b, e) for b, e in zip(_BASE, self.exponents) if e > 0]
        den = [(b, e) for b, e in zip(_BASE, self.exponents) if e < 0]
        if len(den) == 1:
            return f"{' '.join(num) or '1'}/{fmt(den[0][0], -den[0][1])}"
        return " ".join(num + [fmt(b, e) for b, e in den]) or "1"

    def pretty(self) -> str:
        """The conventional name (V, A, ohm, H, F, W, N, N m, kg m^2...), else :meth:`base`.

        One name per dimension: ``N m`` (not J), ``V s`` (not Wb or N m/A), ``A s``."""
        return _NAMES.get(self) or self.base()


DIMENSIONLESS = Dimension()
_KG, _M, _S, _A = Dimension(kg=1), Dimension(m=1), Dimension(s=1), Dimension(A=1)
_N = _KG * _M / _S ** 2
_NM = _N * _M           # torque, and energy
_W = _NM / _S
_V = _W / _A
_HZ = _S ** -1          # also rad/s: the radian is 1
#: conventional names, the first for a dimension wins (``N m`` before ``J``)
_NAMES = {}
for _name, _dim in (("1", DIMENSIONLESS), ("V", _V), ("A", _A), ("ohm", _V / _A),
                    ("H", _V * _S / _A), ("F", _A * _S / _V), ("W", _W), ("N", _N),
                    ("N m", _NM), ("kg m^2", _KG * _M ** 2), ("N m s", _NM * _S),
                    ("N s", _N * _S), ("kg/s", _KG / _S), ("N/m", _N / _M),
                    ("V s", _V * _S), ("A s", _A * _S),
                    ("Pa", _N / _M ** 2), ("1/s", _HZ)):
    _NAMES.setdefault(_dim, _name)


def _flow_text(flow: Dimension, effort: Dimension | None) -> str:
    """A flow's name: ``rad/s`` for 1/s beside an effort in ``N m``, else its pretty name."""
    return "rad/s" if flow == _HZ and effort == _NM else flow.pretty()


def _say(d: Dimension) -> str:
    """A dimension for a message: ``1 (dimensionless)`` rather than a bare ``1``."""
    return "1 (dimensionless)" if d.dimensionless else d.pretty()
