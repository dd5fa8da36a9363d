"""Read model files (YAML), keeping the line of every item.

The file is untrusted. It is read with a bounded read (regular files only, at most
:data:`MAX_FILE_BYTES`), decoded as UTF-8, parsed by PyYAML's *safe* parser into events
and composed here into plain nodes, without recursion: no anchors, aliases or tags, at
most :data:`MAX_NESTING` levels, one document. Nothing is ever constructed into an
object, and quantities stay strings until :mod:`bondgraph.expr` parses them. Every key
is checked against the format (``docs/model-format.md``): an unknown key is an error
with a "did you mean", a duplicate key is an error.

Every error is located as ``file:line:column``: where the parser found it for the
file's text (encoding, YAML syntax, a duplicate key, an anchor, an alias, a tag, too deep
a nesting), at the item it concerns for its content (``file:line:column: element 'name':
...``, as every later stage reports it).

Format (version 1)::

    bondgraph: 1
    name: rl
    parameters: {V: 12.0, R: 1.6, L: 3.29e-4}
    elements:
      V:    {type: Se, value: V}
      R:    {type: R, value: R}
      L:    {type: I, value: L}
      loop: {type: "1"}
    bonds: [V -> loop, loop -> R, loop -> L]

Device shorthands (``type: diode``, ``type: mosfet``) are expanded here into the
primitives (switched 1-junctions, diode switches, resistors and their bonds); see
:func:`expand_diode` and :func:`expand_mosfet`.

Examples
--------
>>> spec = loads("bondgraph: 1\\nname: r\\nparameters: {R: 2}\\n"
...              "elements: {S: {type: Se, value: R}, R: {type: R, value: R}}\\n"
...              "bonds: [S -> R]\\n", file="r.yaml")
>>> spec.bonds[0].tail, spec.bonds[0].source.line
('S', 5)
>>> loads("bondgraph: 1\\nname: r\\nname: s\\n", file="r.yaml")
Traceback (most recent call last):
...
bondgraph.errors.ModelErrors: 1 problem in the model:
  r.yaml:3:1: duplicate key 'name' (first at line 2)
"""
from __future__ import annotations

import math
import os
import re

import yaml

from .devices import (GROUND, body_diode_name, diode_resistor_name, expand_diode,
                      expand_mosfet, mosfet_resistor_name, placed_bonds)
from .errors import ModelError, ModelErrors, Source
from .model import (BondSpec, EfficiencySpec, ElementSpec, ModelSpec, ParameterSpec, SignalSpec,
                    SwitchSpec, parse_bond_text)
from .modelfile_include import INCLUDED_KEYS, MAX_INCLUDES, IncludeReader
from .modelfile_text import (FORMAT_VERSION, MAX_FILE_BYTES, MAX_NESTING, compose, read_bytes,
                             text_of)


def _close_matches(word, choices, n=1, cutoff=0.6):
    """``difflib.get_close_matches`` (imported only when an error needs a suggestion)."""
    import difflib
    return difflib.get_close_matches(word, choices, n=n, cutoff=cutoff)

__all__ = ["load", "loads", "FORMAT_VERSION", "MAX_FILE_BYTES", "MAX_NESTING", "GROUND",
           "TOP_KEYS", "PARAMETER_KEYS", "SIGNAL_KEYS", "ELEMENT_KEYS", "SWITCH_KEYS",
           "EFFICIENCY_KEYS", "BOND_KEYS", "DEVICE_KEYS", "DEVICE_TYPES", "expand_diode",
           "expand_mosfet", "diode_resistor_name", "mosfet_resistor_name", "body_diode_name",
           "compose", "INCLUDED_KEYS", "MAX_INCLUDES"]


#: The limits of :mod:`bondgraph.expr` (``MAX_LENGTH``, ``MAX_DEPTH``), checked here before
#: any text reaches it, so that the message is short and located. (Not imported: expr
#: imports sympy, which the warm path never loads; a test keeps them equal.)
MAX_EXPRESSION_LENGTH = 10_000
MAX_EXPRESSION_DEPTH = 100
# -- the keys of the format, section by section (docs/model-format.md documents each one;
#    tests/test_loader.py checks that it does)
TOP_KEYS = ("bondgraph", "name", "description", "include", "parameters", "signals",
            "switches", "efficiency", "elements", "bonds")

PARAMETER_KEYS = ("value", "unit", "description")
SIGNAL_KEYS = ("integral_of", "initial", "description")
ELEMENT_KEYS = ("type", "value", "law", "modulus", "initial", "switch", "state",
                "allow_negative", "at", "between", "description")

SWITCH_KEYS = {
    "pwm": ("kind", "frequency", "duty", "phase", "description"),
    "table": ("kind", "times", "states", "description"),
    "diode": ("kind", "description"),
}
EFFICIENCY_KEYS = ("stored_in", "supplied_by", "through")
BOND_KEYS = ("name", "from", "to", "bond")
DEVICE_KEYS = {
    "diode": ("type", "anode", "cathode", "V_f", "R_d", "resistor", "description"),
    "mosfet": ("type", "drain", "source", "gate", "R_on", "V_f", "R_d", "resistor",
               "body_diode", "description"),
}
DEVICE_TYPES = tuple(DEVICE_KEYS)
_DEVICE_REQUIRED = {"diode": ("anode", "cathode", "V_f", "R_d"),
                    "mosfet": ("drain", "source", "gate", "R_on")}
_DEVICE_NAMES = ("anode", "cathode", "drain", "source", "gate", "resistor", "body_diode")
_QUANTITY_KEYS = ("value", "law", "modulus", "initial")

# "1.6 ohm": a number, white space, and a unit (a text that starts with a letter): never a
# valid expression (the grammar has no implicit product), so it is read as {value, unit}
_VALUE_UNIT = re.compile(r"\s*([-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?)\s+([A-Za-z].*?)\s*\Z",
                         re.DOTALL)
_SIGN_RUN = re.compile(r"(?:[-+]\s*){%d}" % (MAX_EXPRESSION_DEPTH + 1))


# == reading the file =========================================================================
def load(path: str | os.PathLike) -> ModelSpec:
    """Load a model file.

    Only a regular file is read (never a directory, a FIFO or a device such as
    ``/dev/zero``), and at most :data:`MAX_FILE_BYTES` of it; it must be UTF-8 text.

    Raises
    ------
    ModelError
        With file and line (and column, for a problem in the text), for an unreadable
        file, bad YAML or bad structure.
    """
    path = os.fspath(path)
    return loads(read_bytes(path), file=path)


def loads(text: str | bytes, file: str = "<string>") -> ModelSpec:
    """Parse model-file text (``str``, or UTF-8 ``bytes``); see :func:`load`."""
    root = compose(text_of(text, file), file)
    from .units import apply_units
    return apply_units(_Reader(file).model(root))     # numbers with a unit, in SI


# == nodes to a ModelSpec =======================================================================
def _shown(node) -> str:
    if isinstance(node, yaml.SequenceNode):
        return "a list"
    if isinstance(node, yaml.MappingNode):
        return "a mapping"
    v = node.value
    return f"'{v[:40]}...'" if len(v) > 40 else f"'{v}'"


def _suggest(key: str, allowed) -> str:
    close = _close_matches(key, list(allowed), n=1, cutoff=0.6)
    hint = f"did you mean '{close[0]}'? " if close else ""
    return f" ({hint}expected one of: {', '.join(allowed)})"


class _Reader(IncludeReader):
    def __init__(self, file: str, included_from: Source | None = None):
        self.file = file
        #: where the model that includes this file names it (None: not an included file)
        self.included_from = included_from
        self.errors: list[ModelError] = []
        self.params: dict[str, ParameterSpec] = {}
        self.device_switches: list[SwitchSpec] = []
        #: device name -> the bonds it makes, as (tail, head, source); a MOSFET's body
        #: diode is a device of its own
        self.device_bonds: dict[str, list[tuple[str, str, Source]]] = {}
        #: MOSFET -> its body diode, whose bonds follow its own unless the list names it
        self.body_diodes: dict[str, str] = {}

    # -- locating ---------------------------------------------------------------------------
    def src(self, node) -> Source:
        """An item's location as every stage reports it: file, line and column."""
        if node is None:
            return Source(self.file)
        return Source(self.file, node.start_mark.line + 1, node.start_mark.column + 1)

    def at(self, node) -> Source:
        """A place in the text: file, line and column."""
        return self.src(node)

    def fail(self, msg, node, element=None):
        self.errors.append(ModelError(msg, source=self.src(node), element=element))

    # -- generic readers --------------------------------------------------------------------
    def mapping(self, node, what, allowed=None, element=None, duplicate=None):
        """The ``(key, key node, value node)`` of a mapping. A key that is not a plain
        scalar, a duplicate and (with ``allowed``) an unknown key are errors; a duplicate
        is dropped, the first kept."""
        if not isinstance(node, yaml.MappingNode):
            got = "empty" if _null(node) else f"{_shown(node)}"
            self.fail(f"{what} must be a mapping ({{key: value, ...}}), got {got}", node,
                      element)
            return []
        out, seen = [], {}
        for k, v in node.value:
            if not isinstance(k, yaml.ScalarNode):
                self.errors.append(ModelError(f"{what}: a key must be a plain name, not "
                                              f"{_shown(k)}", source=self.at(k),
                                              element=element))
                continue
            if k.value in seen:
                if duplicate is not None:
                    self.errors.append(duplicate(k, seen[k.value]))
                else:
                    first = seen[k.value].start_mark
                    where = f"line {first.line + 1}" if first.line != k.start_mark.line \
                        else f"column {first.column + 1}"
                    inside = f" in {what}" if element is None and what != "the model file" \
                        else ""
                    self.errors.append(ModelError(
                        f"duplicate key '{k.value}'{inside} (first at {where})",
                        source=self.at(k), element=element))
                continue
            seen[k.value] = k
            if allowed is not None and k.value not in allowed:
                self.fail(f"unknown field '{k.value}'{_suggest(k.value, allowed)}", k, element)
                continue
            out.append((k.value, k, v))
        return out

    def name(self, node, what, element=None) -> str | None:
        """A name (of an element, a switch, a bond end...): a non-empty scalar."""
        if not isinstance(node, yaml.ScalarNode):
            self.fail(f"{what} must be a name, got {_shown(node)}", node, element)
            return None
        if _null(node) or not node.value.strip():
            self.fail(f"{what} is empty: it must be a name", node, element)
            return None
        return node.value

    def text(self, node, what, element=None) -> str | None:
        """Free text (a description, a unit): a scalar."""
        if not isinstance(node, yaml.ScalarNode):
            self.fail(f"{what} must be text, got {_shown(node)}", node, element)
            return None
        return "" if _null(node) else node.value

    def scalar(self, node, what, element=None):
        """A number (float) or an expression (str), or None after an error."""
        if not isinstance(node, yaml.ScalarNode):
            self.fail(f"{what} must be a number or an expression string", node, element)
            return None
        if node.tag.endswith(":bool") or node.tag.endswith(":null"):
            self.fail(f"{what}: '{node.value}' is not a number or expression", node, element)
            return None
        if node.tag.endswith(":float") and node.value.lower().lstrip("+-") in (".inf", ".nan"):
            self.fail(f"{what}: '{node.value}' is not a finite number", node, element)
            return None
        try:
            v = float(node.value.replace("_", ""))
        except ValueError:
            return self.expression(node.value, node, what, element)
        if not math.isfinite(v):
            self.fail(f"{what}: '{node.value}' is not a finite number", node, element)
            return None
        return v

    def expression(self, text, node, what, element):
        """Expression text, refused (located and short) beyond :mod:`bondgraph.expr`'s
        limits so that no text deeper or longer than those ever reaches it."""
        if len(text) > MAX_EXPRESSION_LENGTH:
            self.fail(f"{what}: expression too long ({len(text)} characters, limit "
                      f"{MAX_EXPRESSION_LENGTH})", node, element)
            return None
        if text.count("(") > MAX_EXPRESSION_DEPTH:
            depth = 0
            for col, ch in enumerate(text, start=1):
                depth += (ch == "(") - (ch == ")")
                if depth > MAX_EXPRESSION_DEPTH:
                    self.fail(f"{what}: expression nested too deeply (more than "
                              f"{MAX_EXPRESSION_DEPTH} parentheses, at column {col} of "
                              f"'{text[:20]}...')", node, element)
                    return None
        run = _SIGN_RUN.search(text)
        if run:
            self.fail(f"{what}: expression nested too deeply (more than "
                      f"{MAX_EXPRESSION_DEPTH} signs in a row, at column {run.start() + 1})",
                      node, element)
            return None
        return text

    def boolean(self, node, what, element=None):
        """A YAML boolean (``true``/``false``); anything else is an error."""
        if not (isinstance(node, yaml.ScalarNode) and node.tag.endswith(":bool")):
            shown = node.value if isinstance(node, yaml.ScalarNode) else "a collection"
            self.fail(f"{what} must be true or false, got '{shown}'", node, element)
            return None
        return yaml.constructor.SafeConstructor.bool_values[node.value.lower()]

    def quantity(self, owner, key, vnode):
        """An element field: an expression, or a bare number that becomes the parameter
        ``<owner>_<key>``."""
        v = self.scalar(vnode, f"'{key}'", owner)
        if isinstance(v, float):
            pname = f"{owner}_{key}"
            if pname in self.params:
                self.fail(f"'{key}: {v:g}' would become parameter '{pname}', which the model "
                          "already has; name the number as a parameter", vnode, owner)
            self.params[pname] = ParameterSpec(pname, v, self.src(vnode))
            return pname
        return v

    # -- sections ---------------------------------------------------------------------------
    def model(self, root) -> ModelSpec:
        if root is None:
            raise ModelError("empty model file", source=Source(self.file, 1, 1))
        top = self.mapping(root, "the model file")
        if self.errors:
            raise ModelErrors(self.errors)
        sections = {}
        for key, knode, vnode in top:
            if key not in TOP_KEYS:
                close = _close_matches(key, TOP_KEYS, n=1, cutoff=0.6)
                hint = f"did you mean '{close[0]}'? " if close else ""
                self.fail(f"unknown top-level key '{key}' ({hint}expected one of "
                          f"{', '.join(sorted(TOP_KEYS))})", knode)
            sections[key] = vnode
        version = sections.get("bondgraph")
        if version is None:
            self.fail(f"missing 'bondgraph: {FORMAT_VERSION}' format version", root)
        elif not isinstance(version, yaml.ScalarNode) or version.value != str(FORMAT_VERSION):
            shown = version.value if isinstance(version, yaml.ScalarNode) else _shown(version)
            self.fail(f"unsupported format version '{shown}' "
                      f"(this is version {FORMAT_VERSION})", version)
        name = (self.name(sections["name"], "'name'") if "name" in sections else None) \
            or os.path.basename(self.file)
        desc = self.text(sections["description"], "'description'") \
            if "description" in sections else ""
        if "include" in sections:
            self.include(sections["include"])
        self.parameters(sections.get("parameters"))
        elements = self.elements(sections.get("elements"))
        bonds = self.bonds(sections.get("bonds"))
        signals = self.signals(sections.get("signals"))
        switches = self.switches(sections.get("switches"))
        efficiency = self.efficiency(sections.get("efficiency"))
        if self.errors:
            raise ModelErrors(self.errors)
        return ModelSpec(str(name), tuple(self.params.values()), tuple(elements), tuple(bonds),
                         tuple(signals), tuple(switches), file=self.file,
                         description=desc or "", efficiency=efficiency)

    def efficiency(self, node):
        if node is None:
            return None
        f = {}
        for k, _, v in self.mapping(node, "efficiency", EFFICIENCY_KEYS):
            value = self.name(v, f"efficiency: '{k}'")
            if value is not None:
                f[k] = value
        if self.errors:
            return None
        if "stored_in" not in f or len(set(f) & {"supplied_by", "through"}) != 1:
            self.fail("efficiency needs 'stored_in: <storage>' and one of "
                      "'supplied_by: <source>' or 'through: <two-port>'", node)
            return None
        return EfficiencySpec(f["stored_in"], f.get("supplied_by"), f.get("through"),
                              self.src(node))

    def parameters(self, node) -> None:
        if node is None:
            return
        for name, knode, vnode in self.mapping(node, "parameters"):
            unit = None
            what = f"parameter '{name}'"
            first = self.params.get(name)
            if first is not None:
                self.fail(f"{what} is already defined in {first.source} (an included file); "
                          "a model cannot redefine it: give it another name, or change its "
                          "value with --set", knode, name)
                continue
            if isinstance(vnode, yaml.MappingNode):
                fields = {k: v for k, _, v in self.mapping(vnode, what, PARAMETER_KEYS,
                                                             element=name)}
                if "unit" in fields:
                    unit = self.text(fields["unit"], f"{what}: 'unit'", name) or None
                vnode = fields.get("value")
                if vnode is None:
                    self.fail(f"{what} has no value", knode, name)
                    continue
            elif isinstance(vnode, yaml.ScalarNode) and vnode.tag.endswith(":str") and \
                    (m := _VALUE_UNIT.match(vnode.value)):
                # "1.6 ohm": a number and its unit
                self.params[name] = ParameterSpec(name, float(m.group(1)), self.src(knode),
                                                  m.group(2))
                continue
            value = self.scalar(vnode, what, name)
            if value is None:
                continue
            self.params[name] = ParameterSpec(name, value, self.src(knode), unit)

    def elements(self, node) -> list:
        out = []
        if node is None:
            return out

        def duplicate(k, first):
            return ModelError(f"duplicate name (first defined at line "
                              f"{first.start_mark.line + 1})", source=self.src(k),
                              element=k.value)

        for name, knode, vnode in self.mapping(node, "elements", duplicate=duplicate):
            src = self.src(knode)
            if isinstance(vnode, yaml.ScalarNode) and not _null(vnode):   # "j1: '1'"
                out.append(ElementSpec(name, vnode.value, source=src))
                continue
            if _null(vnode):
                self.fail("missing 'type'", knode, name)
                continue
            items = self.mapping(vnode, f"element '{name}'", element=name)
            if not isinstance(vnode, yaml.MappingNode):
                continue
            tnode = next((v for k, _, v in items if k == "type"), None)
            etype = self.name(tnode, "'type'", name) if tnode is not None else None
            if tnode is None:
                self.fail("missing 'type'", knode, name)
            if etype in DEVICE_KEYS:
                out += self.device(name, etype, items, src, knode)
                continue
            fields = {}
            for key, fk, fv in items:
                if key not in ELEMENT_KEYS:
                    self.fail(f"unknown field '{key}'{_suggest(key, ELEMENT_KEYS)}", fk, name)
                    continue
                if key in _QUANTITY_KEYS:
                    fields[key] = self.quantity(name, key, fv)
                elif key == "switch":
                    fields[key] = self.name(fv, "'switch'", name)
                elif key in ("state", "allow_negative"):
                    flag = self.boolean(fv, f"'{key}'", name)
                    if flag is not None:
                        fields[key] = flag
                elif key == "at":
                    fields[key] = (self.name(fv, "'at'", name), fv)
                elif key == "between":
                    fields[key] = (self.pair(fv, name), fv)
                elif key == "description":
                    self.text(fv, "'description'", name)
            if etype is None:
                continue
            placed = {k: fields.pop(k) for k in ("at", "between") if k in fields}
            if placed:
                self.placement(name, str(etype), placed, src)
            out.append(ElementSpec(name, str(etype), source=src,
                                   **{k: v for k, v in fields.items() if k != "type"}))
        return out

    def pair(self, node, element):
        """``between``: a list of two names, ``[from, to]``."""
        if not isinstance(node, yaml.SequenceNode) or len(node.value) != 2:
            got = f"{len(node.value)} items" if isinstance(node, yaml.SequenceNode) \
                else _shown(node)
            self.fail(f"'between' must be a list of two names, [from, to], got {got}", node,
                      element)
            return None
        ends = tuple(self.name(x, "'between'", element) for x in node.value)
        return None if None in ends else ends

    def placement(self, name, etype, placed, src) -> None:
        """The bonds the element places with ``at`` or ``between``
        (:func:`~bondgraph.devices.placed_bonds`); they stand in the bond list as a
        device's do."""
        if len(placed) == 2:
            self.fail("give 'at' or 'between', not both", placed["between"][1], name)
            return
        (key, (value, node)), = placed.items()
        if value is None:
            return                      # reported by the readers
        try:
            bonds = placed_bonds(name, etype, **{key: value})
        except ValueError as exc:
            self.fail(str(exc), node, name)
            return
        if bonds:
            self.device_bonds[name] = [(t, h, src) for t, h in bonds]

    def device(self, name, kind, items, src, knode) -> list:
        """Expand a device shorthand (``type: diode`` or ``type: mosfet``) in place."""
        allowed = DEVICE_KEYS[kind]
        f = {}
        n_err = len(self.errors)
        for key, fk, fv in items:
            if key not in allowed:
                self.fail(f"unknown field '{key}' of a {kind}{_suggest(key, allowed)}", fk, name)
            elif key in _DEVICE_NAMES:
                f[key] = self.name(fv, f"'{key}'", name)
            elif key in ("V_f", "R_d", "R_on"):
                f[key] = self.quantity(name, key, fv)
            elif key == "description":
                self.text(fv, "'description'", name)
        if len(self.errors) > n_err:      # e.g. 'Vf' for 'V_f': not also "needs 'V_f'"
            return []
        missing = [k for k in _DEVICE_REQUIRED[kind] if k not in f]
        if missing:
            self.fail(f"a {kind} needs {', '.join(repr(k) for k in missing)}", knode, name)
            return []
        if any(v is None for v in f.values()):      # reported by the readers above
            return []
        terminals = ("anode", "cathode") if kind == "diode" else ("drain", "source")
        if all(f[t] == GROUND for t in terminals):
            self.fail(f"both terminals of the {kind} ({' and '.join(terminals)}) are "
                      f"'{GROUND}'", knode, name)
            return []
        if f.get("gate") == GROUND:
            self.fail(f"'gate' names a switch (pwm or table), not '{GROUND}'", knode, name)
            return []
        if kind == "diode":
            elements, switches, bonds = expand_diode(name, f["anode"], f["cathode"], f["V_f"],
                                                     f["R_d"], resistor=f.get("resistor"),
                                                     where=src)
        else:
            if ("V_f" in f) != ("R_d" in f):
                self.fail("a mosfet's body diode needs both 'V_f' and 'R_d' (give neither "
                          "for a MOSFET without one)", knode, name)
                return []
            if "body_diode" in f and "V_f" not in f:
                self.fail("'body_diode' names the body diode: give its 'V_f' and 'R_d' too",
                          knode, name)
                return []
            elements, switches, bonds = expand_mosfet(
                name, f["drain"], f["source"], f["gate"], f["R_on"], f.get("V_f"),
                f.get("R_d"), resistor=f.get("resistor"), body_diode=f.get("body_diode"),
                where=src)
        self.device_switches += switches
        bonds = [(tail, head, src) for tail, head in bonds]
        body = switches[0].name if kind == "mosfet" and switches else None
        if body is not None and body not in self.device_bonds and body != name:
            # the channel's bonds, then the body diode's: a device of its own in the list
            n = sum(1 for b in bonds if body not in b[:2])
            self.device_bonds[name], self.device_bonds[body] = bonds[:n], bonds[n:]
            self.body_diodes[name] = body
        else:
            self.device_bonds[name] = bonds
        return elements

    def bonds(self, node) -> list:
        """The bonds: ``tail -> head`` text, ``{from:, to:, name:}``, or the name of a device
        or of an element placed with ``at`` or ``between``, which stands for the bonds it
        makes. A MOSFET's body diode is a device of its own: its bonds follow the MOSFET's
        unless the list names it. The bonds of the elements and devices the list does not
        name follow the list, in the order of the elements. Unnamed bonds are
        ``b<position>``."""
        out = []
        items = []
        if node is not None:
            if not isinstance(node, yaml.SequenceNode):
                self.fail("bonds must be a list of 'tail -> head' entries", node)
            else:
                items = node.value
        placed = {}
        named = {item.value.strip() for item in items if isinstance(item, yaml.ScalarNode)}

        def add(tail, head, src, name=None):
            out.append(BondSpec(str(name or f"b{len(out) + 1}"), tail, head, src))

        def place(device, line):
            placed[device] = line
            for tail, head, dsrc in self.device_bonds[device]:
                add(tail, head, dsrc)
            body = self.body_diodes.get(device)
            if body is not None and body not in named and body not in placed:
                place(body, line)          # a MOSFET's body diode follows it, unless named

        for item in items:
            src = self.src(item)
            name = None
            try:
                if isinstance(item, yaml.ScalarNode) and item.value.strip() in self.device_bonds:
                    device = item.value.strip()
                    if device in placed:
                        raise ModelError(f"the bonds of '{device}' are already placed "
                                         f"(at {placed[device]})", source=src,
                                         element=device)
                    place(device, f"line {src.line}, column {src.column}")
                    continue
                if isinstance(item, yaml.ScalarNode):
                    tail, head = parse_bond_text(item.value, src)
                elif isinstance(item, yaml.MappingNode):
                    n_err = len(self.errors)
                    f = {k: self.name(v, f"bond: '{k}'") for k, _, v in
                         self.mapping(item, "bond", BOND_KEYS)}
                    if len(self.errors) > n_err:
                        out.append(None)
                        continue
                    name = f.get("name")
                    if "from" in f and "to" in f and "bond" not in f:
                        tail, head = f["from"], f["to"]
                    elif "bond" in f and "from" not in f and "to" not in f:
                        tail, head = parse_bond_text(f["bond"], src)
                    else:
                        raise ModelError("bond needs 'from' and 'to' (or 'bond: tail -> "
                                         "head')", source=src)
                else:
                    raise ModelError(f"bond must be 'tail -> head', got {_shown(item)}",
                                     source=src)
            except ModelError as exc:
                self.errors.append(exc)
                out.append(None)            # keeps the positions (and names) of the others
                continue
            add(tail, head, src, name)
        for device in self.device_bonds:
            if device not in placed:
                place(device, None)
        return [b for b in out if b is not None]

    def signals(self, node) -> list:
        out = []
        if node is None:
            return out
        for name, knode, vnode in self.mapping(node, "signals"):
            n_err = len(self.errors)
            fields = {k: v for k, _, v in self.mapping(vnode, f"signal '{name}'", SIGNAL_KEYS,
                                                       element=name)}
            if not isinstance(vnode, yaml.MappingNode) or len(self.errors) > n_err:
                continue
            if "integral_of" not in fields:
                self.fail("signal needs 'integral_of: <junction or element>'", knode, name)
                continue
            target = self.name(fields["integral_of"], "'integral_of'", name)
            initial = (self.quantity(name, "initial", fields["initial"])
                       if "initial" in fields else None)
            if "description" in fields:
                self.text(fields["description"], "'description'", name)
            if target is not None:
                out.append(SignalSpec(name, target, initial, self.src(knode)))
        return out

    def switches(self, node) -> list:
        out = []
        for name, knode, vnode in (self.mapping(node, "switches") if node is not None else []):
            items = self.mapping(vnode, f"switch '{name}'", element=name)
            if not isinstance(vnode, yaml.MappingNode):
                continue
            knd = next((v for k, _, v in items if k == "kind"), None)
            if knd is None:
                self.fail("switch needs 'kind' (pwm, table or diode)", knode, name)
                continue
            kind = self.name(knd, "'kind'", name)
            if kind is None:
                continue
            if kind not in SWITCH_KEYS:
                close = _close_matches(kind, list(SWITCH_KEYS), n=1, cutoff=0.6)
                hint = f"did you mean '{close[0]}'? " if close else ""
                self.fail(f"unknown switch kind '{kind}' ({hint}known: "
                          f"{', '.join(SWITCH_KEYS)})", knd, name)
                continue
            allowed = SWITCH_KEYS[kind]
            opts = {}
            for k, fk, v in items:
                if k not in allowed:
                    self.fail(f"unknown field '{k}' of a {kind} switch{_suggest(k, allowed)}",
                              fk, name)
                elif k in ("times", "states"):
                    if not isinstance(v, yaml.SequenceNode):
                        self.fail(f"'{k}' must be a list of numbers or expressions, got "
                                  f"{_shown(v)}", v, name)
                        continue
                    opts[k] = tuple(self.scalar(x, f"'{k}'", name) for x in v.value)
                elif k in ("frequency", "duty", "phase"):
                    opts[k] = self.scalar(v, f"'{k}'", name)
                elif k == "description":
                    self.text(v, "'description'", name)
            if kind == "pwm" and "frequency" not in opts:
                self.fail("pwm switch needs 'frequency'", knode, name)
            if kind == "table":
                if "times" not in opts or "states" not in opts:
                    self.fail("table switch needs 'times' and 'states'", knode, name)
                elif len(opts["times"]) != len(opts["states"]):
                    self.fail(f"table switch needs 'times' and 'states' of equal length "
                              f"(got {len(opts['times'])} and {len(opts['states'])})",
                              knode, name)
            out.append(SwitchSpec(name, kind, tuple(sorted(opts.items())), self.src(knode)))
        # the diode switches of the devices follow, in the order of the devices
        names = {w.name: w for w in out}
        for w in self.device_switches:
            if w.name in names:
                self.errors.append(ModelError(
                    f"the diode switch '{w.name}' of a device clashes with switch '{w.name}' "
                    f"(at {names[w.name].source})", source=w.source, element=w.name))
                continue
            names[w.name] = w
            out.append(w)
        return out


def _null(node) -> bool:
    return node is None or (isinstance(node, yaml.ScalarNode) and node.tag.endswith(":null"))
