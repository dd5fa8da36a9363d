"""The numeric side of a model, without sympy.

A :class:`Runtime` holds what a simulation needs, as generated code: names,
the chain of derived parameters, the initial state, the inputs, the switch
settings and the modes. It holds no numbers: every call brings the run's
parameter vector. It is built from a :class:`~bondgraph.symbolic.SymbolicModel`
and kept in the disk cache (:mod:`bondgraph.cache`) beside its modes, so a
second run of a model with the same structure needs no sympy, no networkx and
no derivation. A mode not cached yet is derived through the ``derive``
callable, which builds the symbolic model on first use.

Examples
--------
>>> from bondgraph.model import Model
>>> from bondgraph.symbolic import SymbolicModel
>>> m = Model("rl"); m.parameters(E=1.0, R=1.0, L=1e-3, f=1e3, D=0.25)
>>> _ = m.Se("E", "E"); _ = m.junction1("loop", switch="S"); _ = m.R("R", "R")
>>> _ = m.I("L", "L"); _ = m.switch("S", "pwm", frequency="f", duty="D")
>>> m.bonds("E -> loop", "loop -> R", "loop -> L")
>>> rt = Runtime(*SymbolicModel(m.spec()).runtime_parts(), "key")
>>> p = rt.parameter_vector({"E": 1.0, "R": 1.0, "L": 1e-3, "f": 1e3, "D": 0.25})
>>> rt.switch_settings(p)
[{'name': 'S', 'kind': 'pwm', 'frequency': 1000.0, 'duty': 0.25, 'phase': 0.0}]
>>> times, states = schedule_of(rt.switch_settings(p))(0.0, 2e-3)
>>> times.tolist(), states[:, 0].tolist()
([0.0, 0.00025, 0.001, 0.00125, 0.002], [True, False, True, False, True])
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .cache import compile_source
from .errors import DerivationError, ModelError, ModelErrors

__all__ = ["Runtime", "ModeFunctions", "schedule_of", "LawInversionWarning"]


@dataclass(frozen=True)
class ModeFunctions:
    """Numeric functions of one mode, all of ``(t, x, u, p)`` over the global state.

    ``forms(u, p)`` gives the coefficient rows over ``vech(y y^T)``, ``y = [x, 1]``,
    of the observed signals ``form_index`` (those that are quadratic forms);
    ``checks`` are ``(kind, element, what, fn(u, p))``.
    """

    key: tuple
    energy: Callable                 # (x, u, p) -> total stored energy
    rhs: Callable
    jac: Callable
    affine: Callable | None          # (u, p) -> (A, b)
    quadratic: Callable | None       # (u, p) -> (Q, L, c)
    guards: tuple                    # (switch index, direction, g(t,x,u,p), grad(u,p)|None, d(u,p))
    reset: Callable | None           # (x, u, p) -> x, or None when no storage is slaved
    reset_affine: Callable | None    # (u, p) -> (R, r)
    observed: Callable
    observed_names: tuple
    forms: Callable | None
    form_index: tuple
    checks: tuple
    derive_seconds: float
    from_cache: bool = False


class Runtime:
    """Numeric model of a bond graph (see the module docstring).

    Parameters
    ----------
    meta : dict
        Names and flags (JSON-able), as written by ``SymbolicModel.runtime_parts``.
    sources : dict
        Generated source of ``derived_<i>``, ``initial``, ``inputs`` and the
        switch options ``sw<k>_<option>``.
    structure_key : str
    disk : DiskCache or None
        Where modes are loaded from and stored.
    derive : callable ``key -> (sources, meta)`` for modes not cached yet
    """

    def __init__(self, meta: dict, sources: dict, structure_key: str, disk=None, derive=None):
        self.meta, self.sources, self.structure_key = meta, sources, structure_key
        space = compile_source("\n".join(sources.values()))
        self.switch_names = tuple(meta["switch_names"])
        self.controlled = tuple(meta["controlled"])
        self.state_names = tuple(meta["state_names"])
        self.n = len(self.state_names)
        self.storage_names = tuple(meta["storage_names"])
        self.ledger = tuple((el, kind) for el, kind in meta["ledger"])
        self.parameter_names = tuple(meta["parameters"])
        self.signal_names = tuple(meta["signals"])       # observed, as every mode gives them
        self.n_inputs = int(meta["n_inputs"])
        self.time_varying = bool(meta["time_varying"])
        self._derived = [(name, space[f"derived_{i}"]) for i, name in enumerate(meta["derived"])]
        self._x0, self._u = space["initial"], space["inputs"]
        self._switches = [(sw, {opt: space[fn] for opt, fn in sw["options"].items()})
                          for sw in meta["switches"]]
        self.disk = disk
        self.derive = derive
        self._modes: dict[tuple, ModeFunctions] = {}
        self._sources: dict[tuple, str] = {}    # generated source of modes derived here
        self.n_derived = self.n_loaded = 0       # modes derived (sympy) / loaded from disk

    # -- numbers ----------------------------------------------------------------
    def parameter_vector(self, values) -> np.ndarray:
        """The run's numbers (every non-derived parameter), then the derived ones in order.

        A derived parameter that cannot be evaluated (``1/0``, ``log(0)``) is NaN here;
        :func:`bondgraph.validate.validate` reports it by name.
        """
        values = dict(values)
        unknown = set(values) - set(self.parameter_names)
        if unknown:
            raise ModelError(f"no parameter named {', '.join(sorted(unknown))}")
        vals = {k: float(v) for k, v in values.items()}
        with np.errstate(all="ignore"):
            for name, fn in self._derived:
                if name not in values:
                    try:
                        vals[name] = float(fn([vals.get(n, np.nan)
                                               for n in self.parameter_names]))
                    except (ArithmeticError, ValueError, TypeError):
                        vals[name] = math.nan
        return np.array([vals.get(n, np.nan) for n in self.parameter_names], dtype=float)

    def inputs(self, t, p) -> np.ndarray:
        with np.errstate(all="ignore"):
            return np.asarray(self._u(t, p), dtype=float)[: self.n_inputs]

    def input_samples(self, t, p) -> list:
        """Every input at the sample times ``t`` (arrays of ``t``'s shape)."""
        if not self.n_inputs:
            return []
        return [np.broadcast_to(np.asarray(v, float), np.shape(t))
                for v in self._u(t, p)[: self.n_inputs]]

    def initial_state(self, p) -> np.ndarray:
        with np.errstate(all="ignore"):
            x = np.asarray(self._x0(p), dtype=float)[: self.n]
        return np.concatenate([x, np.zeros(len(self.ledger))])

    def switch_settings(self, p) -> list[dict]:
        """The controlled switches' numbers: PWM frequency, duty and phase, or the table's
        times and states (validated by :func:`bondgraph.validate.validate`)."""
        out = []
        with np.errstate(all="ignore"):
            for sw, fns in self._switches:
                d = {"name": sw["name"], "kind": sw["kind"]}
                if sw["kind"] == "pwm":
                    d.update({k: float(fns[k](p)) for k in ("frequency", "duty", "phase")})
                else:
                    k = sw["n_rows"]
                    d["times"] = [float(fns[f"times{i}"](p)) for i in range(k)]
                    d["states"] = [float(fns[f"states{i}"](p)) for i in range(k)]
                out.append(d)
        return out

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

    def _load_or_derive(self, key) -> ModeFunctions:
        t0 = time.perf_counter()
        cached = self.disk.load_mode(key) if self.disk is not None else None
        if cached is None:
            if self.derive is None:
                raise DerivationError(f"mode {self.describe(key)} is not derived and no "
                                      "symbolic model is at hand")
            sources, meta = self.derive(key)
            self.n_derived += 1
            if self.disk is not None:
                self.disk.store_mode(key, sources, meta)
            self._sources[key] = "\n".join(sources.values())
            space = compile_source(self._sources[key])
            funcs = {name: space[name] for name in sources}
        else:
            funcs, meta = cached
            self.n_loaded += 1
        return assemble_mode(key, funcs, meta, time.perf_counter() - t0, cached is not None)

    def mode_source(self, key) -> str | None:
        """The generated source of a mode's functions (for :mod:`bondgraph.tape`), or None
        when it is not at hand."""
        key = tuple(bool(v) for v in key)
        self.mode(key)
        text = self._sources.get(key)
        if text is None and self.disk is not None:
            text = self._sources[key] = self.disk.mode_source(key)
        return text

    def check_mode(self, mf: ModeFunctions, u, p, where=None) -> None:
        """Re-check the mode's symbolic decisions at the run's numbers ``(u, p)``.

        Raises
        ------
        ModelErrors
            Naming the element whose divisor is zero, whose algebraic loop is singular,
            whose law's inverse branch does not hold at these numbers, whose law the
            causality inverts is not monotone (its slope changes sign at the probes), or
            whose inverse has no real solution at its argument (where that is constant;
            not repeated for a law already reported as not monotone).
        """
        errors, not_monotone, valued = [], set(), set()
        for kind, element, what, fn in sorted(mf.checks, key=lambda c: c[0] == "solution"):
            with np.errstate(all="ignore"):
                try:
                    v = np.asarray(fn(u, p), dtype=float)
                except (ArithmeticError, ValueError, TypeError):
                    v = np.array([np.nan])
            failed = getattr(fn, "__globals__", {}).get("_bg_inverse_failed")
            if failed:
                del failed[:]                 # reported here, by the check, not warned
            bad = _check_failure(kind, v)
            if bad and kind in ("nonzero", "positive", "nonnegative"):
                if element in valued:
                    continue                  # one message per element's value
                valued.add(element)
            if bad and kind == "solution" and element in not_monotone:
                continue                      # said already: its law is not monotone
            if bad and kind == "monotone":
                not_monotone.add(element)
            if bad:
                errors.append(ModelError(
                    f"in mode {self.describe(mf.key)}: {what} {bad} at these parameter values",
                    source=(where or {}).get(element), element=element))
        if errors:
            raise ModelErrors(errors)


# efforts (or flows) at which a law's inverse branch is re-checked, over twelve decades:
# a law's range at the run's numbers may exclude some (then skipped), never all that fit
INVERSE_PROBES = tuple(s * v for s in (1e-6, 1e-3, 1.0, 1e3) for v in (0.1, 0.37, -0.23))


def _check_failure(kind, v) -> str | None:
    if kind == "monotone":
        # the law's slope at INVERSE_PROBES (as values of its own variable): a sign change
        # means two solutions for some efforts (or flows), an ambiguous inverse
        x = np.asarray(INVERSE_PROBES)
        if v.shape != x.shape:
            return None
        ok = np.isfinite(v)
        if not ok.any():
            return None
        tol = 1e-13 * float(np.max(np.abs(v[ok])))
        sign = np.where(ok & (v > tol), 1, np.where(ok & (v < -tol), -1, 0))
        if not sign.any():
            return "is flat (zero slope at every probe), so it has no inverse,"
        order = np.argsort(x)
        xs, ss = x[order][sign[order] != 0], sign[order][sign[order] != 0]
        change = np.nonzero(ss[1:] != ss[:-1])[0]
        if change.size:
            a, b = float(xs[change[0]]), float(xs[change[0] + 1])
            return (f"is not monotone (its slope changes sign between {a:g} and {b:g}), so "
                    "the inverse is ambiguous,")
        return None
    if kind == "solution":
        # (x, y): the inverse x at its constant argument y
        if v.size != 2 or not np.isfinite(v[1]):
            return None
        return None if np.isfinite(v[0]) else (
            f"{v[1]:.6g}, has no unique real solution (the value is outside the law's range, "
            "or the law is not monotone there)")
    if kind == "inverse":
        # g(sol(y)) - y at the probes: NaN where y is outside the law's range (skipped)
        y = np.asarray(INVERSE_PROBES)
        if v.shape != y.shape:
            return None                       # raised outright: not checkable here
        ok = np.isfinite(v)
        return None if np.all(np.abs(v[ok]) <= 1e-8 * np.abs(y[ok])) else \
            "is not a real inverse"
    if not np.all(np.isfinite(v)):
        return "is not finite"
    if kind == "nonzero":
        return "is zero" if np.all(v == 0.0) else None
    if kind in ("positive", "nonnegative"):        # a linear element's value
        low = float(np.min(v))
        if low > 0 or (kind == "nonnegative" and low == 0):
            return None
        return (f"is {low:g}, must be {'> 0' if kind == 'positive' else '>= 0'} (an active "
                "element may opt in with 'allow_negative: true')")
    if kind == "regular":
        # singular when the determinant vanishes against Hadamard's bound (the product of
        # the row norms): invariant to row scaling, so a 1e10 ohm leak across a 0.01 ohm
        # switch (condition number 1e12) is regular, and a dependent loop is not
        k = int(round(math.sqrt(v.size)))
        M = v.reshape(k, k)
        norms = np.linalg.norm(M, axis=1)
        ratio = abs(np.linalg.det(M / np.where(norms > 0, norms, 1.0)[:, None])) \
            if np.all(norms > 0) else 0.0
        return None if ratio > 1e-13 else f"is singular (|det| / Hadamard bound {ratio:.1e})"
    return None


def assemble_mode(key, funcs, meta, seconds, from_cache) -> ModeFunctions:
    """Wrap a mode's raw functions into the :class:`ModeFunctions` the driver uses."""
    n, m = meta["n"], meta["m"]
    laws = meta.get("inverse_laws")
    if laws:                     # functions of (t, x, u, p) that may invert a law numerically
        watch = _InversionWatch(laws, funcs["rhs"].__globals__.get("_bg_inverse_failed"))
        funcs = {name: watch(f) if name in ("rhs", "jac", "observed", "reset") or
                 (name.startswith("guard") and name[5:].isdigit()) else f
                 for name, f in funcs.items()}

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
    form_index = tuple(meta.get("forms") or ())
    forms = None
    if form_index:
        nw = (n + 1) * (n + 2) // 2
        f_f = funcs["forms"]

        def forms(uu, p):
            return np.asarray(f_f(uu, p), dtype=float).reshape(len(form_index), nw)
    checks = tuple((kind, element, what, funcs[f"check{k}"])
                   for k, (kind, element, what) in enumerate(meta.get("checks", ())))
    return ModeFunctions(key, funcs["energy"], funcs["rhs"], funcs["jac"], affine, quadratic,
                         guards, reset, reset_affine, funcs["observed"],
                         tuple(meta["observed"]), forms, form_index, checks, seconds,
                         from_cache)


class LawInversionWarning(UserWarning):
    """A law inverted numerically had no (unique) real solution where it was evaluated."""


class _InversionWatch:
    """Wraps a mode's functions whose code inverts laws numerically (``InverseLaw``): the
    generated solver returns NaN where a law has no unique real solution, and records it;
    this names the element in a :class:`LawInversionWarning`, once per element and run (the
    run's parameter vector, the last argument of every call). The NaN itself stops the run
    as any non-finite state does, with the time and the mode."""

    def __init__(self, laws, failed):
        self.laws = {int(k): (name, var, given) for k, name, var, given in laws}
        self.failed = failed if failed is not None else []
        self.run, self.warned = None, set()

    def __call__(self, f):
        failed, report = self.failed, self.report

        def watched(*args):
            out = f(*args)
            if failed:
                report(args)
            return out
        return watched

    def report(self, args):
        import warnings
        if args[-1] is not self.run:
            self.run, self.warned = args[-1], set()
        entries = list(self.failed)
        del self.failed[:]
        t = args[0] if np.ndim(args[0]) == 0 else None
        for k, y in entries:
            name, var, given = self.laws.get(k, (f"#{k}", "x", "y"))
            if name in self.warned:
                continue
            self.warned.add(name)
            when = f" (t={float(t):.17g})" if t is not None else ""
            warnings.warn(f"element '{name}': its law has no unique real solution for {var} "
                          f"at {given} = {y:.6g}{when}: the equations are not finite there "
                          "(is the law monotone, and is this value in its range?)",
                          LawInversionWarning, stacklevel=3)


def _edges(part, t0, t1):
    """Edge times of one controlled switch and the state from each edge on."""
    if part["kind"] == "table":
        return np.asarray(part["times"], float), np.asarray(part["states"], float) != 0.0
    period, duty, phase = 1.0 / part["frequency"], part["duty"], part["phase"]
    if duty in (0.0, 1.0):
        return np.array([-np.inf]), np.array([duty == 1.0])
    k = np.arange(math.floor((t0 - phase * period) / period) - 1,
                  math.ceil((t1 - phase * period) / period) + 2, dtype=float)
    on = (phase + k) * period
    times = np.column_stack([on, on + duty * period]).ravel()
    return times, np.tile([True, False], k.size)


def schedule_of(settings) -> Callable:
    """``schedule(t0, t1) -> (times, states)`` over the controlled switches, from validated
    :meth:`Runtime.switch_settings`: the first entry is at ``t0`` with the state in force,
    then every edge in ``(t0, t1]``."""
    settings = list(settings)
    return lambda t0, t1: _merge_schedules(settings, t0, t1)


def _merge_schedules(parts, t0, t1):
    """Union of the edges of every controlled switch, with the joint state from each on."""
    if not parts:
        return np.array([t0]), np.zeros((1, 0), bool)
    per = [_edges(part, t0, t1) for part in parts]
    if len(parts) == 1 and parts[0]["kind"] == "pwm":    # one PWM: edges sorted, unique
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
