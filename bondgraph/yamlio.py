"""Read and write model files (YAML), keeping the line of every item.

The file is untrusted: it is composed with PyYAML's *safe* loader into nodes
(never constructed into arbitrary objects), and quantities stay strings until
:mod:`bondgraph.expr` parses them.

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

Examples
--------
>>> spec = loads("bondgraph: 1\\nname: r\\nparameters: {R: 2}\\n"
...              "elements: {S: {type: Se, value: R}, R: {type: R, value: R}}\\n"
...              "bonds: [S -> R]\\n", file="r.yaml")
>>> spec.bonds[0].tail, spec.bonds[0].source.line
('S', 5)
"""
from __future__ import annotations

import os

import yaml

from .errors import ModelError, ModelErrors, Source
from .model import (BondSpec, EfficiencySpec, ElementSpec, ModelSpec, ParameterSpec, SignalSpec,
                    SwitchSpec, parse_bond_text)

__all__ = ["load", "loads", "FORMAT_VERSION"]

FORMAT_VERSION = 1
# libyaml's safe loader when PyYAML has it (a 300-line model composes in 4 ms instead of 45):
# both build plain nodes only, with the same marks
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_TOP = {"bondgraph", "name", "description", "parameters", "signals", "elements",
        "bonds", "switches", "efficiency"}
_ELEMENT_KEYS = {"type", "value", "law", "modulus", "initial", "switch", "description",
                 "state"}
_QUANTITY_KEYS = ("value", "law", "modulus", "initial")


def load(path: str | os.PathLike) -> ModelSpec:
    """Load a model file.

    Raises
    ------
    ModelError
        With file and line, for unreadable files, bad YAML or bad structure.
    """
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as exc:
        raise ModelError(f"cannot read model file: {exc.strerror}", source=Source(path)) from None
    return loads(text, file=path)


def loads(text: str, file: str = "<string>") -> ModelSpec:
    """Parse model-file text; see :func:`load`."""
    try:
        root = yaml.compose(text, Loader=_SAFE_LOADER)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(exc, "problem", None) or str(exc)
        raise ModelError(f"invalid YAML: {problem}", source=Source(file, line)) from None
    reader = _Reader(file)
    return reader.model(root)


class _Reader:
    def __init__(self, file: str):
        self.file = file
        self.errors: list[ModelError] = []

    def src(self, node) -> Source:
        return Source(self.file, node.start_mark.line + 1 if node is not None else None)

    def fail(self, msg, node, element=None):
        self.errors.append(ModelError(msg, source=self.src(node), element=element))

    def mapping(self, node, what):
        if not isinstance(node, yaml.MappingNode):
            self.fail(f"{what} must be a mapping", node)
            return []
        out = []
        for k, v in node.value:
            if not isinstance(k, yaml.ScalarNode):
                self.fail(f"{what}: keys must be plain names", k)
                continue
            out.append((k.value, k, v))
        return out

    def scalar(self, node, what, element=None):
        if not isinstance(node, yaml.ScalarNode):
            self.fail(f"{what} must be a number or an expression string", node, element)
            return None
        if node.tag.endswith(":bool") or node.tag.endswith(":null"):
            self.fail(f"{what}: '{node.value}' is not a number or expression", node, element)
            return None
        try:
            return float(node.value.replace("_", ""))
        except ValueError:
            return node.value

    def boolean(self, node, what, element=None):
        """A YAML boolean (``true``/``false``); anything else is an error."""
        if not (isinstance(node, yaml.ScalarNode) and node.tag.endswith(":bool")):
            shown = node.value if isinstance(node, yaml.ScalarNode) else "a collection"
            self.fail(f"{what} must be true or false, got '{shown}'", node, element)
            return None
        return yaml.constructor.SafeConstructor.bool_values[node.value.lower()]

    def model(self, root) -> ModelSpec:
        if root is None:
            raise ModelError("empty model file", source=Source(self.file, 1))
        top = self.mapping(root, "the model file")
        if self.errors:
            raise ModelErrors(self.errors)
        sections = {}
        for key, knode, vnode in top:
            if key not in _TOP:
                self.fail(f"unknown top-level key '{key}' (expected one of "
                          f"{', '.join(sorted(_TOP))})", knode)
            sections[key] = vnode
        version = sections.get("bondgraph")
        if version is None:
            self.fail(f"missing 'bondgraph: {FORMAT_VERSION}' format version", root)
        elif version.value != str(FORMAT_VERSION):
            self.fail(f"unsupported format version '{version.value}' "
                      f"(this is version {FORMAT_VERSION})", version)
        name = sections["name"].value if "name" in sections else os.path.basename(self.file)
        params = self.parameters(sections.get("parameters"))
        elements = self.elements(sections.get("elements"), params)
        bonds = self.bonds(sections.get("bonds"))
        signals = self.signals(sections.get("signals"), params)
        switches = self.switches(sections.get("switches"))
        if self.errors:
            raise ModelErrors(self.errors)
        desc = sections["description"].value if "description" in sections else ""
        efficiency = self.efficiency(sections.get("efficiency"))
        if self.errors:
            raise ModelErrors(self.errors)
        return ModelSpec(str(name), tuple(params.values()), tuple(elements), tuple(bonds),
                         tuple(signals), tuple(switches), file=self.file, description=str(desc),
                         efficiency=efficiency)

    def efficiency(self, node):
        if node is None:
            return None
        f = {k: v.value for k, _, v in self.mapping(node, "efficiency")
             if isinstance(v, yaml.ScalarNode)}
        keys = set(f)
        if "stored_in" not in keys or len(keys & {"supplied_by", "through"}) != 1 or \
                keys - {"stored_in", "supplied_by", "through"}:
            self.fail("efficiency needs 'stored_in: <storage>' and one of "
                      "'supplied_by: <source>' or 'through: <two-port>'", node)
            return None
        return EfficiencySpec(f["stored_in"], f.get("supplied_by"), f.get("through"),
                              self.src(node))

    def parameters(self, node) -> dict:
        out = {}
        if node is None:
            return out
        for name, knode, vnode in self.mapping(node, "parameters"):
            unit = None
            if isinstance(vnode, yaml.MappingNode):
                fields = {k: v for k, _, v in self.mapping(vnode, f"parameter '{name}'")}
                unit = fields["unit"].value if "unit" in fields else None
                vnode = fields.get("value")
                if vnode is None:
                    self.fail(f"parameter '{name}' has no value", knode)
                    continue
            value = self.scalar(vnode, f"parameter '{name}'")
            if value is None:
                continue
            if name in out:
                self.fail(f"duplicate parameter '{name}'", knode)
            out[name] = ParameterSpec(name, value, self.src(knode), unit)
        return out

    def _quantity(self, params, owner, key, vnode):
        v = self.scalar(vnode, f"'{key}'", owner)
        if isinstance(v, float):
            pname = f"{owner}_{key}"
            if pname in params:
                self.fail(f"'{key}: {v:g}' would become parameter '{pname}', which the model "
                          "already has; name the number as a parameter", vnode, owner)
            params[pname] = ParameterSpec(pname, v, self.src(vnode))
            return pname
        return v

    def elements(self, node, params) -> list:
        out = []
        if node is None:
            return out
        seen = {}
        for name, knode, vnode in self.mapping(node, "elements"):
            src = self.src(knode)
            if name in seen:
                self.errors.append(ModelError(f"duplicate name (first defined at line "
                                              f"{seen[name]})", source=src, element=name))
            seen.setdefault(name, src.line)
            if isinstance(vnode, yaml.ScalarNode):   # shorthand "j1: '1'"
                out.append(ElementSpec(name, vnode.value, source=src))
                continue
            fields = {}
            for key, fk, fv in self.mapping(vnode, f"element '{name}'"):
                if key not in _ELEMENT_KEYS:
                    self.fail(f"unknown field '{key}' (expected one of "
                              f"{', '.join(sorted(_ELEMENT_KEYS))})", fk, name)
                    continue
                if key in _QUANTITY_KEYS:
                    fields[key] = self._quantity(params, name, key, fv)
                elif key == "type" or key == "switch":
                    fields[key] = fv.value if isinstance(fv, yaml.ScalarNode) else None
                elif key == "state":
                    state = self.boolean(fv, "'state'", name)
                    if state is not None:
                        fields[key] = state
            if "type" not in fields or fields["type"] is None:
                self.fail("missing 'type'", knode, name)
                continue
            fields.pop("description", None)
            out.append(ElementSpec(name, str(fields.pop("type")), source=src, **fields))
        return out

    def bonds(self, node) -> list:
        out = []
        if node is None:
            return out
        if not isinstance(node, yaml.SequenceNode):
            self.fail("bonds must be a list of 'tail -> head' entries", node)
            return out
        for i, item in enumerate(node.value, start=1):
            src = self.src(item)
            name = f"b{i}"
            try:
                if isinstance(item, yaml.ScalarNode):
                    tail, head = parse_bond_text(item.value, src)
                elif isinstance(item, yaml.MappingNode):
                    f = {k: v.value for k, _, v in self.mapping(item, "bond")
                         if isinstance(v, yaml.ScalarNode)}
                    name = f.get("name", name)
                    if "from" in f and "to" in f:
                        tail, head = f["from"], f["to"]
                    elif "bond" in f:
                        tail, head = parse_bond_text(f["bond"], src)
                    else:
                        raise ModelError("bond needs 'from' and 'to'", source=src)
                else:
                    raise ModelError("bond must be 'tail -> head'", source=src)
            except ModelError as exc:
                self.errors.append(exc)
                continue
            out.append(BondSpec(str(name), tail, head, src))
        return out

    def signals(self, node, params) -> list:
        out = []
        if node is None:
            return out
        for name, knode, vnode in self.mapping(node, "signals"):
            fields = {k: v for k, _, v in self.mapping(vnode, f"signal '{name}'")}
            if "integral_of" not in fields:
                self.fail("signal needs 'integral_of: <junction or element>'", knode, name)
                continue
            initial = (self._quantity(params, name, "initial", fields["initial"])
                       if "initial" in fields else None)
            out.append(SignalSpec(name, fields["integral_of"].value, initial, self.src(knode)))
        return out

    def switches(self, node) -> list:
        out = []
        if node is None:
            return out
        for name, knode, vnode in self.mapping(node, "switches"):
            opts = {}
            for k, _, v in self.mapping(vnode, f"switch '{name}'"):
                if isinstance(v, yaml.SequenceNode):
                    opts[k] = tuple(self.scalar(x, k, name) for x in v.value)
                else:
                    opts[k] = self.scalar(v, k, name)
            kind = opts.pop("kind", None)
            if kind is None:
                self.fail("switch needs 'kind' (pwm, table or diode)", knode, name)
                continue
            out.append(SwitchSpec(name, str(kind), tuple(sorted(opts.items())),
                                  self.src(knode)))
        return out

