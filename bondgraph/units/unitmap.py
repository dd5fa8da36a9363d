"""What inference found: :class:`UnitMap`, the units of bonds, parameters and signals.

It names them for display: a parameter's unit as given, a derived parameter's from the
parameters it names, a flow of 1/s beside an effort in ``N m`` as ``rad/s``, and an
integral (a state, a declared signal) as the flow's text times s where that reads back
as the same dimension (``rad/s`` -> ``rad``, ``V`` -> ``V s``).
"""
from __future__ import annotations

from ..elements import ELEMENT_TYPES, Role
from ..model import ModelSpec
from .convert import _from_table, _tokens, _UnitError
from .dimension import _NM, _S, _W, Dimension, _flow_text
from .exprdim import _TOKEN

__all__ = ["UnitMap"]


def _times_s(text: str, dim: Dimension) -> str:
    """``text`` times seconds, kept readable: ``rad/s`` -> ``rad``, ``V`` -> ``V s``."""
    cand = (text[:-2] or "1") if text.endswith("/s") else \
        text[:-4] + "/s" if text.endswith("/s^2") else "s" if text == "1" else f"{text} s"
    try:
        hit = _from_table(_tokens(cand))
    except _UnitError:
        hit = None
    return cand if hit is not None and hit[1] == dim else dim.pretty()


class UnitMap:
    """What :func:`infer_units` found: the units of bonds, parameters and signals.

    Attributes
    ----------
    bonds : dict
        Bond name -> ``(effort, flow)`` Dimensions (None where unknown).
    parameters : dict
        Parameter name -> its Dimension, where stated or inferred.
    errors : tuple of ModelError
        The mismatches (:func:`check_units` raises them).
    """

    def __init__(self, spec: ModelSpec, bonds: dict, parameters: dict, errors: tuple):
        self.spec, self.bonds, self.parameters, self.errors = spec, bonds, parameters, errors
        ports = {}
        for b in self.spec.bonds:
            if b.name in self.bonds:
                ports.setdefault(b.head, [[], []])[0].append(b.name)
                ports.setdefault(b.tail, [[], []])[1].append(b.name)
        self._ports = ports
        self._names = ({e.name: e.type for e in spec.elements},
                       {p.name: p for p in spec.parameters},
                       {s.name: s.integral_of for s in spec.signals})

    def _bond(self, element, port=0):
        ins, outs = self._ports.get(element, ([], []))
        both = ins + outs if port == 0 else ins if port == 1 else outs
        return both[0] if both else None

    def _lookup(self, name):
        """``(dimension, text)`` of a name, None where unknown."""
        kinds, params, signals = self._names
        if name == "t":
            return _S, "s"
        if name in params:
            d, p = self.parameters.get(name), params[name]
            if d is None or p.unit:
                return None if d is None else (d, str(p.unit))
            # a derived parameter shows the unit of the first parameter it names that has
            # its dimension (Jeq = Jk + ... is in kg m^2, alpha = alpha_o - theta_k in rad)
            names = [m.group() for m in _TOKEN.finditer(str(p.value)) if m.lastgroup == "name"]
            unit = next((params[n].unit for n in names if n in params and params[n].unit and
                         self.parameters.get(n) == d), None)
            return d, str(unit or d.pretty())
        if name in signals:
            return self._integral(self._bond(signals[name]), "f")
        for prefix, typ, key in (("p_", "I", "e"), ("q_", "C", "f")):
            if name.startswith(prefix) and kinds.get(name[2:]) == typ:
                return self._integral(self._bond(name[2:]), key)
        head, _, key = name.rpartition(".")
        if head in self.bonds and key in ("e", "f"):
            return self._show(head, key)
        et = ELEMENT_TYPES.get(kinds.get(head))
        if et is None:
            return None
        if key == "p" and et.role is not Role.JUNCTION:
            return _W, "W"
        if key == "E" and et.role is Role.STORAGE:
            return _NM, "J"
        if key in ("e", "f") and et.ports != 2:
            return self._show(self._bond(head), key)
        if key in ("e1", "f1", "e2", "f2") and et.ports == 2:
            return self._show(self._bond(head, int(key[1])), key[0])
        return None

    def _show(self, bond, key):
        e, f = self.bonds.get(bond, (None, None))
        d = e if key == "e" else f
        return None if d is None else (d, d.pretty() if key == "e" else _flow_text(f, e))

    def _integral(self, bond, key):
        shown = self._show(bond, key)
        if shown is None:
            return None
        d = shown[0] * _S
        return d, _times_s(shown[1], d)

    def dimension(self, name: str) -> Dimension | None:
        """The dimension of a parameter, signal, state or bond/element signal, or None."""
        hit = self._lookup(name)
        return None if hit is None else hit[0]

    def signal_unit(self, name: str) -> str | None:
        """The unit to print beside ``name``, None where it is not known.

        Names: ``t``, parameters (their unit as given), ``<bond>.e/.f``, ``<element>.e
        .f .p`` (``.p`` is W), two-ports' ``.e1 .f1 .e2 .f2``, ``<storage>.E`` (J),
        junctions' ``.e/.f``, states ``p_<I>`` (effort times s: ``V s``, ``N m s``) and
        ``q_<C>``, and declared signals (flow times s: ``A s``, ``rad``). A flow of 1/s
        beside an effort in N m is ``rad/s``; a dimensionless quantity is ``"1"``.
        """
        hit = self._lookup(name)
        return None if hit is None else hit[1]
