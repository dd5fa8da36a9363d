"""The disk cache of generated code, and the one place generated code is executed.

A model structure's numeric runtime and its modes are stored as the Python
source :mod:`bondgraph.numcode` generated (plain numpy code) plus JSON
metadata, under ``$BONDGRAPH_CACHE`` (default ``~/.cache/bondgraph-sim``), in
a folder named by the structure hash, the cache format's version and a digest
of every module that writes or reads cached code and of the sympy and numpy
versions (an edit there, or an upgrade, starts afresh). Files are written
atomically, with each mode's compiled code object beside its source (marshal;
the Python version is in the key). They are our own generated code, never
model text, and they are executed only from a folder (and a cache root) owned
by the user and writable by nobody else, and each file names the structure it
belongs to: anything else is ignored (and derived again).

Examples
--------
>>> import tempfile
>>> c = DiskCache("abc", root=tempfile.mkdtemp())
>>> c.load_mode((True, False)) is None
True
"""
from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import marshal
import os
import stat
import sys

from .results import write_atomic

__all__ = ["DiskCache", "cache_root", "compile_source", "FORMAT"]

FORMAT = "4"
_RUNTIME = "runtime.json"
_NAMESPACE: dict = {}
# every module whose edit changes what is written to, or how it is read from, the cache
_CODE_MODULES = ("cache.py", "causality.py", "compiler.py", "elements.py", "equations.py",
                 "expr.py", "graph.py", "model.py", "numcode.py", "runtime.py", "symbolic.py")


def _numpy_names() -> dict:
    """numpy's public names, as ``from numpy import *`` would give, without loading
    numpy's lazy submodules (that alone took 0.17 s)."""
    if not _NAMESPACE:
        import types

        import numpy
        _NAMESPACE.update({k: v for k, v in vars(numpy).items()
                           if not k.startswith("_") and not isinstance(v, types.ModuleType)})
        _NAMESPACE.update(reduce=functools.reduce, numpy=numpy)
    return _NAMESPACE


def compile_source(source: str, filename: str = "<bondgraph generated>", code=None) -> dict:
    """Execute generated source (ours, never model text) in numpy's namespace; ``code``:
    its already compiled code object (from the cache)."""
    namespace = dict(_numpy_names())
    exec(code if code is not None else compile(source, filename, "exec"), namespace)
    return namespace


def _load_code(path: str):
    """The marshalled code object at ``path`` (written by this Python), or None."""
    try:
        with open(path, "rb") as fh:
            return marshal.loads(fh.read())
    except (OSError, ValueError, EOFError, TypeError):
        return None


def cache_root() -> str:
    return os.environ.get("BONDGRAPH_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "bondgraph-sim")


def _sympy_version() -> str:
    """sympy's version without importing sympy (nor importlib.metadata: 14 ms)."""
    spec = importlib.util.find_spec("sympy")
    try:
        with open(os.path.join(os.path.dirname(spec.origin), "release.py"),
                  encoding="utf-8") as fh:
            return fh.read().split('"')[1]
    except (AttributeError, OSError, IndexError, TypeError):   # pragma: no cover
        return "?"


@functools.lru_cache(maxsize=None)
def code_digest() -> str:
    """Digest of the modules that write and read cached code, and of sympy's and numpy's
    versions: an edit or an upgrade voids the cache."""
    h = hashlib.sha256()
    here = os.path.dirname(os.path.abspath(__file__))
    for name in _CODE_MODULES:
        with open(os.path.join(here, name), "rb") as fh:
            h.update(name.encode() + b"\0" + fh.read())
    import numpy
    h.update(f"sympy {_sympy_version()} numpy {numpy.__version__} "
             f"python {sys.version_info[:2]}".encode())
    return h.hexdigest()[:16]


def _bits(key) -> str:
    return "".join("1" if v else "0" for v in key) or "none"


def _private(path: str) -> bool:
    """Owned by this user and writable by nobody else (files we may execute)."""
    try:
        st = os.stat(path)
    except OSError:
        return False
    uid = getattr(os, "getuid", lambda: st.st_uid)()
    return st.st_uid == uid and not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)


_WARNED: set = set()


def _warn_untrusted(*dirs) -> None:
    """Say once per folder that an existing cache folder is not private (so never used)."""
    for d in dirs:
        if os.path.isdir(d) and not _private(d) and d not in _WARNED:
            _WARNED.add(d)
            print(f"bondgraph: not using the cache in {d}: it is not private to this user "
                  "(chmod 700 it, or remove it); deriving afresh", file=sys.stderr)


class DiskCache:
    """Generated code of one model structure on disk.

    Parameters
    ----------
    structure_key : str
    root : str, optional
        Default :func:`cache_root`.
    enabled : bool
        False: every load misses and nothing is written.
    """

    def __init__(self, structure_key: str, root: str | None = None, enabled: bool = True):
        self.root = root or cache_root()
        self.dir = os.path.join(self.root, f"{structure_key[:32]}-v{FORMAT}-{code_digest()}")
        self.key = structure_key
        self.enabled = enabled and os.environ.get("BONDGRAPH_NO_CACHE") is None

    def _trusted(self, *paths) -> bool:
        ok = all(_private(p) for p in (self.root, self.dir, *paths))
        if not ok:
            _warn_untrusted(self.root, self.dir)
        return ok

    def _makedirs(self) -> None:
        os.makedirs(self.root, mode=0o700, exist_ok=True)
        os.makedirs(self.dir, mode=0o700, exist_ok=True)

    # -- the runtime ----------------------------------------------------------------
    def load_runtime(self):
        """``(meta, sources)`` of the cached runtime, or None."""
        if not self.enabled:
            return None
        path = os.path.join(self.dir, _RUNTIME)
        try:
            if not self._trusted(path):
                return None
            with open(path, encoding="utf-8") as fh:
                doc = json.load(fh)
            if doc.get("key") != self.key:
                return None
            return doc["meta"], doc["sources"]
        except (OSError, ValueError, KeyError, TypeError):
            return None

    def store_runtime(self, meta: dict, sources: dict) -> None:
        if not self.enabled:
            return
        doc = json.dumps({"key": self.key, "meta": meta, "sources": sources})
        try:
            self._makedirs()
            write_atomic(os.path.join(self.dir, _RUNTIME), lambda fh: fh.write(doc.encode()))
        except OSError as exc:            # a read-only home must not stop a simulation
            print(f"bondgraph: cache not written ({exc})", file=sys.stderr)

    # -- modes ------------------------------------------------------------------------
    def load_mode(self, key):
        """``(functions, meta)`` of a cached mode, or None."""
        if not self.enabled:
            return None
        base = os.path.join(self.dir, _bits(key))
        try:
            if not self._trusted(base + ".json", base + ".py"):
                return None
            with open(base + ".json", encoding="utf-8") as fh:
                meta = json.load(fh)
            if meta.get("key") != list(key) or meta.get("structure") != self.key:
                return None
            code = _load_code(base + ".code") if self._trusted(base + ".code") else None
            if code is not None:
                space = compile_source("", base + ".py", code)
            else:
                with open(base + ".py", encoding="utf-8") as fh:
                    space = compile_source(fh.read(), base + ".py")
            return {name: space[name] for name in meta["functions"]}, meta
        except (OSError, ValueError, SyntaxError, KeyError, TypeError):
            return None

    def mode_source(self, key) -> str | None:
        """The generated source of a cached mode (our own code, from a trusted file), or
        None."""
        base = os.path.join(self.dir, _bits(key))
        try:
            if not (self.enabled and self._trusted(base + ".py")):
                return None
            with open(base + ".py", encoding="utf-8") as fh:
                return fh.read()
        except OSError:
            return None

    def store_mode(self, key, sources: dict, meta: dict) -> None:
        """Write a mode's generated sources (name -> ``def`` text) and metadata."""
        if not self.enabled:
            return
        try:
            self._makedirs()
            parts = ["# generated by bondgraph: mode functions (numpy names are provided by "
                     "bondgraph.cache.compile_source)", *sources.values()]
            base = os.path.join(self.dir, _bits(key))
            text = "\n".join(parts)
            write_atomic(base + ".py", lambda fh: fh.write(text.encode()))
            # the compiled code too (compiling a mode's source took ~5 ms; the cache key
            # includes the Python version, so the marshal format matches)
            code = marshal.dumps(compile(text, base + ".py", "exec"))
            write_atomic(base + ".code", lambda fh: fh.write(code))
            meta = {**meta, "key": list(key), "structure": self.key,
                    "functions": list(sources)}
            write_atomic(base + ".json", lambda fh: fh.write(json.dumps(meta).encode()))
        except (OSError, TypeError) as exc:
            print(f"bondgraph: cache not written ({exc})", file=sys.stderr)
