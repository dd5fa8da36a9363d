"""Included parameter files: the ``include`` section of a model file.

``include: tucker_fite/table1.yaml`` (or a list of such names) reads parameter files before
the model's own parameters. The files are untrusted as the model is: named relative to the
including file's folder and inside it (no absolute path, no ``..``, no symbolic link out of
it, no control character), the file opened must be the one checked, one level deep, at most
:data:`MAX_INCLUDES`. ``docs/model-format.md`` documents the section; :class:`IncludeReader`
is mixed into the model-file reader of :mod:`bondgraph.yamlio`.
"""
from __future__ import annotations

import os
import re

import yaml

from .errors import ModelError, ModelErrors, Source
from .modelfile_text import FORMAT_VERSION, compose, read_bytes, text_of

__all__ = ["IncludeReader", "INCLUDED_KEYS", "MAX_INCLUDES"]

#: What an included file may hold: parameters.
INCLUDED_KEYS = ("bondgraph", "description", "parameters")
#: At most this many files are included by one model.
MAX_INCLUDES = 16


class IncludeReader:
    """The ``include`` section, mixed into the model-file reader: it uses the reader's
    ``file``, ``errors``, ``params``, ``included_from``, ``fail``, ``src``, ``name``,
    ``text``, ``mapping`` and ``parameters``, and reads an included file with a reader of
    its own class."""

    def include(self, node) -> None:
        """``include: file`` (or a list of files): parameter files, read before the model's
        own parameters, which may not redefine theirs.

        An included file is a model file that holds ``bondgraph``, ``description`` and
        ``parameters`` only. It is named by a relative path, in the including file's
        folder or below it (no absolute path, no ``..``, no symbolic link out of the
        folder), ending in ``.yaml`` or ``.yml``; it is read as a model file is (a regular
        file, UTF-8, within :data:`MAX_FILE_BYTES`). It cannot include another.
        """
        items = node.value if isinstance(node, yaml.SequenceNode) else [node]
        if self.included_from is not None:
            self.fail(f"an included file cannot include another (this file is included "
                      f"at {self.included_from})", node)
            return
        if len(items) > MAX_INCLUDES:
            self.fail(f"too many included files ({len(items)}; the limit is {MAX_INCLUDES})",
                      node)
            return
        seen = {}
        for item in items:
            rel = self.name(item, "'include'")
            if rel is None:
                continue
            found = self.include_path(rel, item)
            if found is None:
                continue
            path, identity = found
            if path in seen:
                self.fail(f"{_shown_name(rel)} is already included (at line {seen[path]})",
                          item)
                continue
            seen[path] = item.start_mark.line + 1
            sub = type(self)(path, included_from=self.src(item))
            try:
                data = read_bytes(path, identity)
            except ModelError as exc:       # not a regular file, unreadable: at the include
                self.fail(f"include {_shown_name(rel)}: {exc.message}", item)
                continue
            try:
                root = compose(text_of(data, path), path)
                if root is None:
                    raise ModelError("empty included file", source=Source(path, 1, 1))
                sub.included(root)
            except ModelErrors as exc:
                self.errors += exc.errors
                continue
            except ModelError as exc:
                self.errors.append(exc)
                continue
            self.errors += sub.errors
            for p in sub.params.values():
                first = self.params.get(p.name)
                if first is not None:
                    self.errors.append(ModelError(
                        f"parameter '{p.name}' is defined in two included files (first at "
                        f"{first.source})", source=p.source, element=p.name))
                    continue
                self.params[p.name] = p

    def include_path(self, rel: str, node):
        """``(path, identity)`` of the file ``include: rel`` names, or None after an error
        (see :meth:`include`); ``identity`` is its ``(st_dev, st_ino)``, which the file
        opened must have (a file swapped in after this check is refused)."""
        shown = _shown_name(rel)
        if self.file.startswith("<"):
            self.fail("'include' needs the model to be read from a file (bondgraph.load), "
                      "which locates the included file", node)
            return None
        if _CONTROL.search(rel):
            self.fail(f"include {shown}: a file name has no control characters", node)
            return None
        parts = rel.replace("\\", "/").split("/")
        if os.path.isabs(rel) or rel.startswith(("~", "/", "\\")) or ":" in rel:
            self.fail(f"include {shown}: name the file by a path relative to this file's "
                      "folder", node)
            return None
        if ".." in parts or "\\" in rel:
            self.fail(f"include {shown}: the file must be in this file's folder or below it "
                      "(no '..', and '/' between folders)", node)
            return None
        if not rel.endswith((".yaml", ".yml")):
            self.fail(f"include {shown}: an included file is a model file, named "
                      "'<name>.yaml' or '<name>.yml'", node)
            return None
        folder = os.path.dirname(os.path.abspath(self.file))
        path = os.path.normpath(os.path.join(folder, rel))
        try:
            real, real_folder = os.path.realpath(path), os.path.realpath(folder)
            inside = os.path.commonpath([real, real_folder]) == real_folder
            st = os.stat(real) if inside and os.path.exists(real) else None
        except (OSError, ValueError):
            self.fail(f"include {shown}: not a file name this system can open", node)
            return None
        if not inside:
            self.fail(f"include {shown}: the file is outside this file's folder (through a "
                      "symbolic link)", node)
            return None
        if st is None:
            self.fail(f"include {shown}: no such file in this file's folder", node)
            return None
        return real, (st.st_dev, st.st_ino)

    def included(self, root) -> None:
        """An included file's content: its version and parameters (see :meth:`include`)."""
        top = self.mapping(root, "an included file")
        sections = {}
        for key, knode, vnode in top:
            if key == "include":
                self.fail(f"an included file cannot include another (this file is included "
                          f"at {self.included_from})", knode)
            elif key not in INCLUDED_KEYS:
                self.fail(f"'{key}' in an included file: it holds "
                          f"{', '.join(INCLUDED_KEYS)} only (the including model has the "
                          "rest)", knode)
            sections[key] = vnode
        version = sections.get("bondgraph")
        if version is None:
            self.fail(f"missing 'bondgraph: {FORMAT_VERSION}' format version", root)
        elif not isinstance(version, yaml.ScalarNode) or version.value != str(FORMAT_VERSION):
            self.fail(f"unsupported format version (this is version {FORMAT_VERSION})",
                      version)
        if "description" in sections:
            self.text(sections["description"], "'description'")
        self.parameters(sections.get("parameters"))



_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def _shown_name(rel: str) -> str:
    """A file name as an error shows it: quoted, escaped, at most 60 characters."""
    text = rel if len(rel) <= 60 else rel[:57] + "..."
    return repr(text) if _CONTROL.search(text) else f"'{text}'"


