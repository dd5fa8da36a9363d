"""The compiler: an explicit owner of every cache of compiled structure.

A :class:`Compiler` keeps, per model structure (everything but the numeric
parameter values, :func:`~bondgraph.model.structure_key`), the symbolic model
and the numeric runtime, in memory (bounded, least recently used first out)
and on disk (:class:`~bondgraph.cache.DiskCache`). What it hands out is
structure bound to the caller's own spec: a :class:`CompiledModel` reads its
numbers from that spec, never from the spec that filled the cache.

Examples
--------
>>> from bondgraph.model import Model
>>> m = Model("rc"); m.parameters(E=1.0, R=2.0, C=0.5)
>>> _ = m.Se("E", "E"); _ = m.R("R", "R"); _ = m.C("C", "C"); _ = m.junction1("j")
>>> m.bonds("E -> j", "j -> R", "j -> C")
>>> comp = Compiler(disk=False)
>>> a = comp.compile(m.spec())
>>> b = comp.compile(m.spec().with_parameters({"R": 4.0}))
>>> a.runtime is b.runtime, b.values()["R"]
(True, 4.0)
"""
from __future__ import annotations

import time
from collections import OrderedDict
from dataclasses import dataclass, replace

import numpy as np

from .cache import DiskCache
from .errors import ModelError
from .model import ModelSpec, numeric_values, structure_key
from .runtime import Runtime

__all__ = ["Compiler", "CompiledModel", "default_compiler", "compile_model"]


@dataclass(frozen=True)
class CompiledModel:
    """A spec with the compiled structure of its model.

    Attributes
    ----------
    spec : ModelSpec
        The numbers come from here.
    runtime : Runtime
    compile_seconds : float
        Time spent getting the runtime (0 when it was in memory).
    """

    spec: ModelSpec
    runtime: Runtime
    compiler: "Compiler"
    compile_seconds: float = 0.0

    def values(self, overrides=None) -> dict[str, float]:
        """This spec's numbers, then ``overrides``, then every derived parameter."""
        p = self.parameter_vector(overrides)
        return dict(zip(self.runtime.parameter_names, p.tolist()))

    def parameter_vector(self, overrides=None) -> np.ndarray:
        if overrides:
            self.spec.with_parameters(overrides)        # names and types checked there
        return self.runtime.parameter_vector({**numeric_values(self.spec),
                                              **dict(overrides or {})})

    @property
    def equations(self):
        """The equations of the (first) mode, with this spec's parameter values."""
        return self.compiler.equations(self.spec)


class Compiler:
    """Owns the caches of compiled model structure (see the module docstring).

    Parameters
    ----------
    capacity : int
        Structures kept in memory.
    cache_dir : str, optional
        Disk cache root (default ``$BONDGRAPH_CACHE`` or ``~/.cache/bondgraph-sim``).
    disk : bool
        Use the disk cache.
    """

    def __init__(self, capacity: int = 16, cache_dir: str | None = None, disk: bool = True):
        self.capacity = int(capacity)
        self.cache_dir = cache_dir
        self.disk = disk
        self._symbolic: OrderedDict = OrderedDict()
        self._runtimes: OrderedDict = OrderedDict()

    def _remember(self, table, key, value):
        table[key] = value
        table.move_to_end(key)
        while len(table) > self.capacity:
            table.popitem(last=False)
        return value

    def disk_cache(self, key: str) -> DiskCache:
        return DiskCache(key, root=self.cache_dir, enabled=self.disk)

    def symbolic(self, spec: ModelSpec):
        """The :class:`~bondgraph.symbolic.SymbolicModel` of ``spec``'s structure."""
        key = structure_key(spec)
        sm = self._symbolic.get(key)
        if sm is None:
            from .symbolic import SymbolicModel          # sympy: only to derive
            sm = SymbolicModel(spec)
        return self._remember(self._symbolic, key, sm)

    def runtime(self, spec: ModelSpec) -> Runtime:
        """The numeric runtime of ``spec``'s structure: from memory, else from disk (no
        sympy imported), else from the symbolic model. Modes not cached are derived
        on demand."""
        key = structure_key(spec)
        rt = self._runtimes.get(key)
        if rt is not None:
            self._runtimes.move_to_end(key)
            return rt
        disk = self.disk_cache(key)
        derive = _Deriver(self, spec)
        parts = disk.load_runtime()
        if parts is None:
            parts = self.symbolic(spec).runtime_parts()
            disk.store_runtime(*parts)
        return self._remember(self._runtimes, key, Runtime(*parts, key, disk, derive))

    def compile(self, spec: ModelSpec) -> CompiledModel:
        t0 = time.perf_counter()
        fresh = structure_key(spec) not in self._runtimes
        rt = self.runtime(spec)
        return CompiledModel(spec, rt, self, time.perf_counter() - t0 if fresh else 0.0)

    def equations(self, spec: ModelSpec, mode=None):
        """:class:`~bondgraph.equations.ModeEquations` of ``mode`` (a mapping of switch
        names to bools; default all on), with ``spec``'s own parameter values."""
        from .equations import _parameters
        sm = self.symbolic(spec)
        mode = dict(mode or {})
        try:
            eq = sm.equations(tuple(mode.get(n, True) for n in sm.switch_names))
        except ModelError as exc:
            raise _located(exc, spec) from None
        return replace(eq, parameters=_parameters(spec, sm.names))


class _Deriver:
    """``key -> (sources, meta)`` for a runtime: builds the symbolic model on first use."""

    def __init__(self, compiler: Compiler, spec: ModelSpec):
        self.compiler, self.spec = compiler, spec

    def __call__(self, key):
        try:
            return self.compiler.symbolic(self.spec).derive(key)
        except ModelError as exc:
            raise _located(exc, self.spec) from None


def _located(exc, spec):
    """``exc`` with the file and line of the element it names, when it has none."""
    for e in getattr(exc, "errors", None) or [exc]:
        if e.source is None and e.element is not None:
            e.source = spec.source_of(e.element)
            e.args = (str(e),)
    if getattr(exc, "errors", None):
        exc.args = (str(exc),)
    return exc


_DEFAULT: list = []


def default_compiler() -> Compiler:
    """The compiler :func:`bondgraph.simulate` uses when none is given."""
    if not _DEFAULT:
        _DEFAULT.append(Compiler())
    return _DEFAULT[0]


def compile_model(spec: ModelSpec, compiler: Compiler | None = None) -> CompiledModel:
    """``spec`` compiled by ``compiler`` (default :func:`default_compiler`)."""
    return (compiler or default_compiler()).compile(spec)
