"""Write a model as a model file (YAML) that loads back to the same model.

:func:`save` writes a :class:`~bondgraph.model.ModelSpec` (or a
:class:`~bondgraph.model.Model`, from the DSL) so that :func:`bondgraph.load` gives back
a spec with the same structure (:func:`~bondgraph.model.structure_key`) and the same
numbers, hence identical equations. The YAML is written by hand, with every text that is
not plainly a name or an expression quoted as a double-quoted (JSON) string, so nothing
the safe loader would read as a number, a boolean or null is left bare. The write is
atomic (a temporary sibling, then :func:`os.replace`): a failed save leaves no
half-written file.

What is written is the model's primitives: device shorthands (``type: diode``,
``type: mosfet``) were expanded when the file was loaded, and are written as the
elements, switches and bonds they stand for. Comments and line numbers are not kept.

Examples
--------
>>> from bondgraph.model import Model
>>> m = Model("rl"); m.parameters(V=1.0, R=2.0, L=0.1)
>>> _ = m.Se("V", "V"); _ = m.R("R", "R"); _ = m.I("L", "L", initial="L*0.5")
>>> _ = m.junction1("j"); m.bonds("V -> j", "j -> R", "j -> L")
>>> print(dumps(m.spec()))
bondgraph: 1
name: rl
parameters:
  V: 1.0
  R: 2.0
  L: 0.1
elements:
  V: {type: Se, value: V}
  R: {type: R, value: R}
  L: {type: I, value: L, initial: L*0.5}
  j: {type: "1"}
bonds:
  - V -> j
  - j -> R
  - j -> L
<BLANKLINE>
"""
from __future__ import annotations

import json
import math
import os
import re
import secrets

from .errors import ModelError
from .model import Model, ModelSpec

__all__ = ["save", "dumps"]

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
# what may stay a bare (plain) scalar inside a flow mapping: letters, digits and the
# operators of the expression grammar, never a YAML indicator (, : # [ ] { } & * ! | > ' " %
# @ `); it must start with a letter, '_' or '(' and have no white space at its ends
_PLAIN = re.compile(r"[A-Za-z_(][A-Za-z0-9_.*/^+\-()= ]*\Z")
_FIELDS = ("value", "law", "modulus", "initial", "switch")
# the words YAML 1.1 reads as booleans or null
_WORDS = {"y", "n", "yes", "no", "on", "off", "true", "false", "null", "~"}


def _text(s: str) -> str:
    """``s`` as a YAML scalar that the loader reads back as the string ``s``."""
    s = str(s)
    if _PLAIN.match(s) and s == s.strip() and "  " not in s and s.lower() not in _WORDS \
            and not _looks_numeric(s):
        return s
    return _quote(s)


def _quote(s: str) -> str:
    """A double-quoted scalar: JSON's escapes are YAML's; the characters YAML reads as line
    breaks (or a byte-order mark) inside quotes are escaped too."""
    q = json.dumps(s, ensure_ascii=False)
    for ch in ("\u0085", "\u2028", "\u2029", "\ufeff"):
        q = q.replace(ch, f"\\u{ord(ch):04x}")
    return q


def _looks_numeric(s: str) -> bool:
    try:
        float(s.replace("_", ""))
        return True
    except ValueError:
        return False


def _key(s: str) -> str:
    s = str(s)
    return s if _NAME.match(s) and s.lower() not in _WORDS else _quote(s)


def _number(v: float, what: str) -> str:
    v = float(v)
    if not math.isfinite(v):
        raise ModelError(f"{what} is not finite ({v!r}): a model file holds finite numbers")
    return repr(v)


def _value(v, what: str) -> str:
    """A quantity: a number (float) or an expression string."""
    if isinstance(v, bool):
        raise ModelError(f"{what}: {v!r} is not a number or an expression")
    if isinstance(v, (int, float)):
        return _number(v, what)
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_value(x, what) for x in v) + "]"
    return _text(v)


def _in_given_unit(p):
    """The value of parameter ``p`` in its own unit. A plain unit text: as it is. A unit
    that :func:`bondgraph.units.apply_units` has converted the value to SI for: converted
    back (to within a rounding), so that loading the file converts it once, not twice."""
    if not isinstance(p.value, float) or p.unit is None or type(p.unit) is str:
        return p.value
    try:
        from .units.convert import _SIUnit, to_si
    except ImportError:                                 # pragma: no cover
        return p.value
    if not isinstance(p.unit, _SIUnit):
        return p.value
    zero, one = to_si(0.0, str(p.unit))[0], to_si(1.0, str(p.unit))[0]
    return (p.value - zero) / (one - zero)


def _flow(pairs) -> str:
    return "{" + ", ".join(f"{k}: {v}" for k, v in pairs) + "}"


def dumps(spec: ModelSpec | Model) -> str:
    """The model-file text of ``spec`` (see :func:`save`)."""
    if isinstance(spec, Model):
        spec = spec.spec()
    if not isinstance(spec, ModelSpec):
        raise TypeError(f"expected a ModelSpec or a Model, not {type(spec).__name__}")
    out = ["bondgraph: 1", f"name: {_text(spec.name)}"]
    if spec.description:
        out.append(f"description: {_text(spec.description)}")
    if spec.parameters:
        out.append("parameters:")
        for p in spec.parameters:
            v = _value(_in_given_unit(p), f"parameter '{p.name}'")
            if p.unit is not None:
                v = _flow([("value", v), ("unit", _text(str(p.unit)))])
            out.append(f"  {_key(p.name)}: {v}")
    if spec.signals:
        out.append("signals:")
        for s in spec.signals:
            pairs = [("integral_of", _text(s.integral_of))]
            if s.initial is not None:
                pairs.append(("initial", _value(s.initial, f"signal '{s.name}': initial")))
            out.append(f"  {_key(s.name)}: {_flow(pairs)}")
    if spec.switches:
        out.append("switches:")
        for w in spec.switches:
            pairs = [("kind", _text(w.kind))]
            pairs += [(_key(k), _value(v, f"switch '{w.name}': {k}")) for k, v in w.options]
            out.append(f"  {_key(w.name)}: {_flow(pairs)}")
    if spec.efficiency is not None:
        eff = spec.efficiency
        pairs = [("stored_in", _text(eff.stored_in))]
        if eff.supplied_by is not None:
            pairs.append(("supplied_by", _text(eff.supplied_by)))
        if eff.through is not None:
            pairs.append(("through", _text(eff.through)))
        out.append(f"efficiency: {_flow(pairs)}")
    if spec.elements:
        out.append("elements:")
        for e in spec.elements:
            pairs = [("type", json.dumps(e.type) if e.type in ("0", "1") else _text(e.type))]
            for f in _FIELDS:
                v = getattr(e, f)
                if v is not None:
                    pairs.append((f, _value(v, f"element '{e.name}': {f}")))
            if e.state:
                pairs.append(("state", "true"))
            if getattr(e, "allow_negative", False):
                pairs.append(("allow_negative", "true"))
            out.append(f"  {_key(e.name)}: {_flow(pairs)}")
    if spec.bonds:
        out.append("bonds:")
        for i, b in enumerate(spec.bonds, start=1):
            if b.name == f"b{i}" and _NAME.match(b.tail) and _NAME.match(b.head):
                out.append(f"  - {b.tail} -> {b.head}")
            else:
                out.append("  - " + _flow([("name", _text(b.name)), ("from", _text(b.tail)),
                                           ("to", _text(b.head))]))
    return "\n".join(out) + "\n"


def save(spec: ModelSpec | Model, path: str | os.PathLike) -> str:
    """Write ``spec`` (a :class:`ModelSpec` or a DSL :class:`Model`) to the model file
    ``path``, atomically; ``bondgraph.load(path)`` gives it back with identical equations.

    Devices are written as the primitives they expanded to. Returns the path written.

    Raises
    ------
    ModelError
        If a number of the model is not finite (a model file cannot hold it).
    OSError
        If the file cannot be written (nothing is left behind).
    """
    path = os.fspath(path)
    text = dumps(spec)
    d = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(d, f".tmp-{secrets.token_hex(6)}-{os.path.basename(path)}")
    try:
        # created like any new file (the umask applies), unlike mkstemp's 0600
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0),
                     0o666)
        with os.fdopen(fd, "wb") as fh:
            fh.write(text.encode("utf-8"))
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path

