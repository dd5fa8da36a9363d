"""The numeric side of a switched model, without sympy.

A :class:`SwitchedRuntime` holds what a simulation needs: names, the
parameter vector (derived parameters as generated code), initial state,
inputs, the switch schedules and the modes. It is built from a
:class:`~bondgraph.switching.SwitchedModel` (the symbolic side) and saved in
the mode cache next to the modes, keyed by the model's structure. A second
run of a model with that structure loads it and its modes as generated numpy
code: no sympy, no networkx, no derivation. A mode that is not cached yet is
derived through the ``derive`` callable, which builds the symbolic model on
first use.

Examples
--------
>>> from bondgraph.model import Model
>>> from bondgraph.switching import SwitchedModel
>>> m = Model("rl"); m.parameters(E=1.0, R=1.0, L=1e-3, f=1e3, D=0.25)
>>> _ = m.Se("E", "E"); _ = m.junction1("loop", switch="S"); _ = m.R("R", "R")
>>> _ = m.I("L", "L"); _ = m.switch("S", "pwm", frequency="f", duty="D")
>>> m.bonds("E -> loop", "loop -> R", "loop -> L")
>>> rt = SwitchedModel(m.spec()).runtime
>>> p = rt.parameter_vector({"E": 1.0, "R": 1.0, "L": 1e-3, "f": 1e3, "D": 0.25})
>>> times, states = rt.schedule(p)(0.0, 2e-3)
>>> times.tolist(), states[:, 0].tolist()
([0.0, 0.00025, 0.001, 0.00125, 0.002], [True, False, True, False, True])
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .cache import ModeCache, compile_source
from .errors import ModelError, Source
from .results import write_atomic

__all__ = ["SwitchedRuntime", "ModeFunctions", "assemble_mode"]

_FILE = "runtime.json"


@dataclass(frozen=True)
class ModeFunctions:
    """Numeric functions of one mode, all of ``(t, x, u, p)`` over the global state."""

    key: tuple
    energy: Callable                 # (x, p) -> total stored energy
    rhs: Callable
    jac: Callable
    affine: Callable | None          # (u, p) -> (A, b)
    quadratic: Callable | None       # (u, p) -> (Q, L, c)
    guards: tuple                    # (switch index, direction, g(t,x,u,p), grad(u,p)|None, d(u,p))
    reset: Callable | None           # (x, u, p) -> x, or None when no storage is slaved
    reset_affine: Callable | None    # (u, p) -> (R, r)
    observed: Callable
    observed_names: tuple
    derive_seconds: float
    from_cache: bool = False


class SwitchedRuntime:
    """Numeric model of a switched bond graph (see the module docstring).

    Parameters
    ----------
    meta : dict
        Names and flags (JSON-able), as written by ``SwitchedModel``.
    sources : dict
        Generated source of ``derived_<i>``, ``initial``, ``inputs`` and the
        switch options ``sw<k>_<option>``.
    structure_key : str
    derive : callable ``key -> (sources, meta)`` for modes not cached yet
    """

    def __init__(self, meta: dict, sources: dict, structure_key: str, derive=None):
        self.meta, self.sources, self.structure_key = meta, sources, structure_key
        space = compile_source("\n".join(sources.values()))
        self.switch_names = tuple(meta["switch_names"])
        self.controlled = tuple(meta["controlled"])
        self.state_names = tuple(meta["state_names"])
        self.n = len(self.state_names)
        self.storage_names = tuple(meta["storage_names"])
        self.ledger = tuple((el, kind) for el, kind in meta["ledger"])
        self.parameter_names = tuple(meta["parameters"])
        self.n_inputs = int(meta["n_inputs"])
        self.time_varying = bool(meta["time_varying"])
        self._derived = [(name, space[f"derived_{i}"]) for i, name in enumerate(meta["derived"])]
        self._x0, self._u = space["initial"], space["inputs"]
        self._switches = [(sw, {opt: space[fn] for opt, fn in sw["options"].items()})
                          for sw in meta["switches"]]
        self.cache = ModeCache(structure_key)
        self.derive = derive
        self._modes: dict[tuple, ModeFunctions] = {}

    # -- persistence ------------------------------------------------------------
    def save(self) -> None:
        """Write this runtime into the mode cache (atomically; failures are ignored)."""
        if not self.cache.enabled:
            return
        doc = json.dumps({"key": self.structure_key, "meta": self.meta,
                          "sources": self.sources})
        try:
            os.makedirs(self.cache.dir, exist_ok=True)
            write_atomic(os.path.join(self.cache.dir, _FILE), lambda fh: fh.write(doc.encode()))
        except OSError:
            pass

    @classmethod
    def load(cls, structure_key: str, derive=None) -> "SwitchedRuntime | None":
        """The cached runtime of this structure, or None."""
        cache = ModeCache(structure_key)
        if not cache.enabled:
            return None
        try:
            with open(os.path.join(cache.dir, _FILE), encoding="utf-8") as fh:
                doc = json.load(fh)
            if doc.get("key") != structure_key:
                return None
            return cls(doc["meta"], doc["sources"], structure_key, derive)
        except (OSError, ValueError, KeyError, TypeError, SyntaxError):
            return None

    # -- numbers ----------------------------------------------------------------
    def parameter_vector(self, values=None) -> np.ndarray:
        """Numeric values (every non-derived parameter), then the derived ones in order."""
        values = dict(values or {})
        unknown = set(values) - set(self.parameter_names)
        if unknown:
            raise ModelError(f"no parameter named {', '.join(sorted(unknown))}")
        vals = {k: float(v) for k, v in values.items()}
        for name, fn in self._derived:
            if name not in values:
                vals[name] = float(fn([vals.get(n, np.nan) for n in self.parameter_names]))
        return np.array([vals.get(n, np.nan) for n in self.parameter_names], dtype=float)

    def inputs(self, t, p) -> np.ndarray:
        return np.asarray(self._u(t, p), dtype=float)[: self.n_inputs]

    def input_samples(self, t, p) -> list:
        """Every input at the sample times ``t`` (arrays of ``t``'s shape)."""
        if not self.n_inputs:
            return []
        return [np.broadcast_to(np.asarray(v, float), np.shape(t))
                for v in self._u(t, p)[: self.n_inputs]]

    def initial_state(self, p) -> np.ndarray:
        x = np.asarray(self._x0(p), dtype=float)[: self.n]
        return np.concatenate([x, np.zeros(len(self.ledger))])

    def schedule(self, p, where=None) -> Callable:
        """``schedule(t0, t1) -> (times, states)`` over the controlled switches.

        ``where`` maps a switch name to the :class:`Source` to name in errors.
        """
        parts = []
        for sw, fns in self._switches:
            src = (where or {}).get(sw["name"]) or Source(*sw["source"])
            if sw["kind"] == "pwm":
                f, duty, phase = (float(fns[k](p)) for k in ("frequency", "duty", "phase"))
                if not (f > 0 and 0.0 <= duty <= 1.0):
                    raise ModelError(f"pwm needs frequency > 0 and 0 <= duty <= 1 "
                                     f"(got {f:g}, {duty:g})", source=src, element=sw["name"])
                parts.append(("pwm", 1.0 / f, duty, phase))
            else:
                k = sw["n_rows"]
                times = [float(fns[f"times{i}"](p)) for i in range(k)]
                states = [bool(fns[f"states{i}"](p)) for i in range(k)]
                parts.append(("table", np.asarray(times), np.asarray(states)))
        return lambda t0, t1: _merge_schedules(parts, t0, t1)

    # -- modes ------------------------------------------------------------------
    def describe(self, key) -> str:
        return "{" + ", ".join(f"{n}={'on' if v else 'off'}"
                               for n, v in zip(self.switch_names, key)) + "}"

    def mode(self, key) -> ModeFunctions:
        key = tuple(bool(v) for v in key)
        hit = self._modes.get(key)
        if hit is None:
            hit = self._modes[key] = self._load_or_derive(key)
        return hit

    @property
    def modes_derived(self) -> int:
        return len(self._modes)

    def _load_or_derive(self, key) -> ModeFunctions:
        t0 = time.perf_counter()
        cached = self.cache.load(key)
        if cached is None:
            if self.derive is None:
                raise ModelError(f"mode {self.describe(key)} is not derived and no symbolic "
                                 "model is at hand")
            sources, meta = self.derive(key)
            self.cache.store(key, sources, meta)
            space = compile_source("\n".join(sources.values()))
            funcs = {name: space[name] for name in sources}
        else:
            funcs, meta = cached
        return assemble_mode(key, funcs, meta, time.perf_counter() - t0, cached is not None)


def assemble_mode(key, funcs, meta, seconds, from_cache) -> ModeFunctions:
    """Wrap a mode's raw functions into the :class:`ModeFunctions` the driver uses."""
    n, m = meta["n"], meta["m"]

    def arrays(f):
        return lambda uu, p: tuple(np.asarray(v, float) for v in f(uu, p))

    affine = arrays(funcs["affine"]) if meta["affine"] else None
    quadratic = None
    if meta["quadratic"]:
        q_f = funcs["quadratic"]

        def quadratic(uu, p):
            Q, L, c = q_f(uu, p)
            return (np.asarray(Q, float).reshape(m, n, n), np.asarray(L, float).reshape(m, n),
                    np.asarray(c, float).reshape(m))
    guards = tuple((i, direction, funcs[f"guard{k}"],
                    funcs.get(f"guard{k}_c") if aff else None,
                    funcs.get(f"guard{k}_d") if aff else None, name)
                   for k, (i, direction, name, aff) in enumerate(meta["guards"]))
    reset = reset_affine = None
    idx = meta["reset_idx"]
    if idx is not None:
        vals = funcs["reset"]

        def reset(xx, uu, p, t=0.0):
            out = np.array(xx, dtype=float, copy=True)
            out[idx] = np.asarray(vals(t, out[:n], uu, p), dtype=float)
            return out
        if "reset_rows" in funcs:
            rows, offs = funcs["reset_rows"], funcs["reset_offs"]

            def reset_affine(uu, p):
                R, r = np.eye(n), np.zeros(n)
                R[idx] = np.asarray(rows(uu, p), dtype=float).reshape(len(idx), n)
                r[idx] = np.asarray(offs(uu, p), dtype=float)
                return R, r
    return ModeFunctions(key, funcs["energy"], funcs["rhs"], funcs["jac"], affine, quadratic,
                         guards, reset, reset_affine, funcs["observed"],
                         tuple(meta["observed"]), seconds, from_cache)


def _edges(part, t0, t1):
    """Edge times of one controlled switch and the state from each edge on."""
    if part[0] == "table":
        _, times, states = part
        return np.asarray(times, float), np.asarray(states, bool)
    _, period, duty, phase = part
    if duty in (0.0, 1.0):
        return np.array([-np.inf]), np.array([duty == 1.0])
    k = np.arange(math.floor((t0 - phase * period) / period) - 1,
                  math.ceil((t1 - phase * period) / period) + 2, dtype=float)
    on = (phase + k) * period
    times = np.column_stack([on, on + duty * period]).ravel()
    return times, np.tile([True, False], k.size)


def _merge_schedules(parts, t0, t1):
    """Union of the edges of every controlled switch, with the joint state from each on."""
    if not parts:
        return np.array([t0]), np.zeros((1, 0), bool)
    per = [_edges(part, t0, t1) for part in parts]
    if len(parts) == 1 and parts[0][0] == "pwm":    # one PWM: edges already sorted, unique
        et, es = per[0]
        inside = (et > t0) & (et <= t1)
        i0 = int(np.searchsorted(et, t0, side="right")) - 1
        first = bool(es[i0]) if i0 >= 0 else False
        return (np.concatenate([[t0], et[inside]]),
                np.concatenate([[first], es[inside]]).reshape(-1, 1))
    edges = np.unique(np.concatenate([t for t, _ in per]))
    times = np.concatenate([[t0], edges[(edges > t0) & (edges <= t1)]])
    cols = []
    for et, es in per:
        i = np.searchsorted(et, times, side="right") - 1
        cols.append(np.where(i >= 0, es[np.maximum(i, 0)], False))
    return times, np.column_stack(cols)
