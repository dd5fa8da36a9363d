"""Model-file text: a bounded read of a regular file, UTF-8 decoding, and YAML composed
into plain nodes without recursion.

The file is untrusted. :func:`read_bytes` reads only a regular file (never a directory,
a FIFO or a device such as ``/dev/zero``), and at most :data:`MAX_FILE_BYTES` of it;
:func:`decode` accepts UTF-8 text only; :func:`compose` turns PyYAML's *safe* parser
events into nodes, refusing anchors, aliases, tags, a second document and nesting
deeper than :data:`MAX_NESTING`. Nothing is ever constructed into an object. Every
error is a :class:`~bondgraph.errors.ModelError` located as ``file:line:column``.

Examples
--------
>>> root = compose("a: [1, b]\\n", file="m.yaml")
>>> [(k.value, [x.value for x in v.value]) for k, v in root.value]
[('a', ['1', 'b'])]
>>> compose("a: &x 1\\n", file="m.yaml")
Traceback (most recent call last):
...
bondgraph.errors.ModelError: m.yaml:1:4: YAML anchors ('&x') are not allowed in model files (nor aliases: write each value out)
"""
from __future__ import annotations

import codecs
import os
import re
import stat

import yaml

from .errors import ModelError, Source

__all__ = ["FORMAT_VERSION", "MAX_FILE_BYTES", "MAX_NESTING", "read_bytes", "decode", "text_of",
           "compose"]

#: The model-file format's version (``bondgraph: 1``).
FORMAT_VERSION = 1
#: A model file larger than this is refused before it is read (bytes).
MAX_FILE_BYTES = 5 * 1024 * 1024
#: Collections nested deeper than this are refused (the format needs 4).
MAX_NESTING = 16

# libyaml's parser when PyYAML has it (a 300-line model parses in a few ms instead of 40);
# both give the same events, with the same marks
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
# the characters YAML admits in a stream (PyYAML's Reader refuses the others)
_NON_PRINTABLE = re.compile("[^\x09\x0A\x0D\x20-\x7E\x85\xA0-\uD7FF\uE000-\uFFFD"
                            "\U00010000-\U0010FFFF]")
_FILE_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
               (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
               (stat.S_ISSOCK, "a socket"))


def read_bytes(path: str, identity: tuple[int, int] | None = None) -> bytes:
    """The bytes of the model file ``path`` (see the module docstring). With
    ``identity`` (``(st_dev, st_ino)`` of the file a caller checked), the file opened
    must be that one: one swapped in after the check is refused."""
    try:
        kind = _special(os.stat(path).st_mode)
    except (OSError, ValueError) as exc:       # ValueError: a NUL in the name
        why = getattr(exc, "strerror", None) or "its name is not a valid path"
        raise ModelError(f"cannot read model file: {why}", source=Source(path)) from None
    if kind:
        raise ModelError(f"cannot read model file: it is {kind}, not a regular file",
                         source=Source(path))
    # non-blocking, and checked again on the open descriptor: a FIFO swapped in after the
    # stat still cannot block, and the read is bounded whatever the file turns out to be
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) | \
        getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise ModelError(f"cannot read model file: {exc.strerror}", source=Source(path)) from None
    try:
        st = os.fstat(fd)
        if identity is not None and (st.st_dev, st.st_ino) != tuple(identity):
            raise ModelError("cannot read model file: it changed after it was checked",
                             source=Source(path))
        kind = _special(st.st_mode)
        if kind:
            raise ModelError(f"cannot read model file: it is {kind}, not a regular file",
                             source=Source(path))
        if st.st_size > MAX_FILE_BYTES:
            raise _too_large(path, st.st_size)
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, min(1 << 20, MAX_FILE_BYTES + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > MAX_FILE_BYTES:
                raise _too_large(path, None)
        return b"".join(chunks)
    except OSError as exc:
        raise ModelError(f"cannot read model file: {exc.strerror}", source=Source(path)) from None
    finally:
        os.close(fd)


def _special(mode) -> str | None:
    for test, kind in _FILE_KINDS:
        if test(mode):
            return kind
    return None if stat.S_ISREG(mode) else "a special file"


def _too_large(file, size) -> ModelError:
    got = f"{size} bytes" if size is not None else "more than that"
    return ModelError(f"model file too large ({got}; the limit is {MAX_FILE_BYTES} bytes)",
                      source=Source(file))


def _where(data: bytes, offset: int) -> tuple[int, int]:
    """1-based line and column (in characters) of byte ``offset``."""
    start = data.rfind(b"\n", 0, offset) + 1
    line = data.count(b"\n", 0, offset) + 1
    return line, len(data[start:offset].decode("utf-8", "replace")) + 1


def decode(data: bytes, file: str) -> str:
    for boms, enc in (((codecs.BOM_UTF32_LE, codecs.BOM_UTF32_BE), "UTF-32"),
                      ((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE), "UTF-16")):
        if data.startswith(boms):
            raise ModelError(f"the file is {enc} text (it starts with a {enc} byte-order "
                             "mark); model files are UTF-8: save it as UTF-8",
                             source=Source(file, 1, 1))
    if data.startswith(codecs.BOM_UTF8):
        data = data[len(codecs.BOM_UTF8):]
    nul = data.find(b"\0")
    if nul >= 0:
        line, col = _where(data, nul)
        head = data[:4096]
        if len(head) >= 4 and (head[1::2].count(0) > 0.4 * len(head[1::2]) or
                               head[0::2].count(0) > 0.4 * len(head[0::2])):
            what = "looks like UTF-16 text (every other byte is NUL)"
        else:
            what = "is a binary file, not text"
        raise ModelError(f"the file {what}: a NUL byte at line {line}, column {col}; model "
                         "files are UTF-8 text", source=Source(file, line, col))
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line, col = _where(data, exc.start)
        byte = data[exc.start]
        hint = ""
        try:
            data.decode("cp1252")
            hint = " (Latin-1 or Windows-1252 text?)"
        except UnicodeDecodeError:
            pass
        raise ModelError(f"the file is not UTF-8: byte 0x{byte:02x} at line {line}, column "
                         f"{col} is not valid UTF-8{hint}; save the file as UTF-8",
                         source=Source(file, line, col)) from None


def text_of(text: str | bytes, file: str = "<string>") -> str:
    """Model-file text from ``str`` or UTF-8 ``bytes``, checked: within
    :data:`MAX_FILE_BYTES`, UTF-8, no control characters; a leading byte-order mark is
    dropped."""
    if not isinstance(text, (str, bytes, bytearray)):
        raise TypeError(f"model text must be str or bytes, not {type(text).__name__}")
    if isinstance(text, (bytes, bytearray)):
        if len(text) > MAX_FILE_BYTES:
            raise _too_large(file, len(text))
        text = decode(bytes(text), file)
    elif len(text) > MAX_FILE_BYTES:
        raise _too_large(file, None)
    if text.startswith("\ufeff"):
        text = text[1:]
    bad = _NON_PRINTABLE.search(text)
    if bad:
        line = text.count("\n", 0, bad.start()) + 1
        col = bad.start() - (text.rfind("\n", 0, bad.start()) + 1) + 1
        raise ModelError(f"control character U+{ord(bad.group()):04X} at line {line}, column "
                         f"{col}: the file is not plain text (a binary file?)",
                         source=Source(file, line, col))
    return text


def _mark(file, mark) -> Source:
    return Source(file, mark.line + 1, mark.column + 1)


def _tag_text(tag: str) -> str:
    return "!!" + tag[len("tag:yaml.org,2002:"):] if tag.startswith("tag:yaml.org,2002:") \
        else tag


def compose(text: str, file: str = "<string>"):
    """The root node of ``text`` (None for an empty file), composed from the parser's
    events without recursion.

    Refuses, with file, line and column: anchors and aliases (a model never needs them,
    and a kilobyte of aliases can expand to gigabytes), explicit tags (``!!python/object``
    and every other), collections nested deeper than :data:`MAX_NESTING`, a second
    document, and invalid YAML.
    """
    resolver = yaml.resolver.Resolver()
    stack: list = []            # open collections
    keys: list = []             # for each open mapping, its key awaiting a value
    root, documents = None, 0

    def fail(message, mark):
        return ModelError(message, source=_mark(file, mark))

    def add(node):
        nonlocal root
        if not stack:
            root = node
            return
        parent = stack[-1]
        if isinstance(parent, yaml.SequenceNode):
            parent.value.append(node)
        elif keys[-1] is None:
            keys[-1] = node
        else:
            parent.value.append((keys[-1], node))
            keys[-1] = None

    try:
        for ev in yaml.parse(text, Loader=_SAFE_LOADER):
            cls = type(ev)
            if cls is yaml.ScalarEvent or cls is yaml.SequenceStartEvent or \
                    cls is yaml.MappingStartEvent:
                if ev.anchor is not None:
                    raise fail(f"YAML anchors ('&{ev.anchor}') are not allowed in model "
                               "files (nor aliases: write each value out)", ev.start_mark)
                if ev.tag is not None and ev.tag != "!":
                    raise fail(f"YAML tags ('{_tag_text(ev.tag)}') are not allowed in model "
                               "files: values are plain numbers, names and expressions",
                               ev.start_mark)
                if cls is yaml.ScalarEvent:
                    add(yaml.ScalarNode(resolver.resolve(yaml.ScalarNode, ev.value, ev.implicit),
                                        ev.value, ev.start_mark, ev.end_mark, style=ev.style))
                    continue
                if len(stack) >= MAX_NESTING:
                    raise fail(f"YAML nested too deeply (more than {MAX_NESTING} levels)",
                               ev.start_mark)
                node_cls = yaml.SequenceNode if cls is yaml.SequenceStartEvent \
                    else yaml.MappingNode
                node = node_cls(resolver.resolve(node_cls, None, ev.implicit), [],
                                ev.start_mark, ev.end_mark, flow_style=ev.flow_style)
                add(node)
                stack.append(node)
                if node_cls is yaml.MappingNode:
                    keys.append(None)
            elif cls is yaml.SequenceEndEvent or cls is yaml.MappingEndEvent:
                node = stack.pop()
                node.end_mark = ev.end_mark
                if isinstance(node, yaml.MappingNode):
                    keys.pop()
            elif cls is yaml.AliasEvent:
                raise fail(f"YAML aliases ('*{ev.anchor}') are not allowed in model files "
                           "(nor anchors: write each value out)", ev.start_mark)
            elif cls is yaml.DocumentStartEvent:
                documents += 1
                if documents > 1:
                    raise fail("a model file holds one YAML document; this is a second one",
                               ev.start_mark)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = exc.problem or exc.context or "invalid YAML"
        # libyaml scans a flow collection ahead, and gives up at 1000 levels before the
        # events reach the check above
        message = f"YAML nested too deeply (more than {MAX_NESTING} levels)" \
            if "maximum nesting depth" in problem else f"invalid YAML: {problem}"
        raise ModelError(message,
                         source=_mark(file, mark) if mark is not None else Source(file)) from None
    except yaml.YAMLError as exc:            # the reader's errors carry no mark
        raise ModelError(f"invalid YAML: {exc}", source=Source(file)) from None
    return root
