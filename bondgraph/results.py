"""Simulation results: samples, exact window statistics, the energy ledger and the events.

Signals are looked up by name: states (``"p_Lm"``, ``"theta_k"``), element
signals (``"Lm.f"``, ``"Rm.p"``, ``"Cuc.E"``), bond signals (``"b3.e"``) and the
ledger's running energy integrals (``"E[Rm]"``). Samples are what was asked
for (an even grid, a fixed step, or every event); statistics never come from
them: ``mean``, ``rms``, ``min`` and ``max`` are computed from the solution
itself over the window (exactly on the exact engine), and any other window is
computed on request by re-running from the last sample before it.

Examples
--------
>>> from bondgraph.model import Model
>>> from bondgraph.simulation import simulate
>>> m = Model("rl"); m.parameters(V=1.0, R=1.0, L=1.0)
>>> _ = m.Se("V", "V"); _ = m.R("R", "R"); _ = m.I("L", "L"); _ = m.junction1("j")
>>> m.bonds("V -> j", "j -> R", "j -> L")
>>> res = simulate(m.spec(), 1.0, samples=11)
>>> round(res.mean("L.f"), 12)                    # 1 - (1 - exp(-1)) = exp(-1)
0.367879441171
>>> round(res.max("L.f"), 12), round(res.at(0.5)["L.f"], 12)
(0.632120558829, 0.393469340287)
"""
from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .energy import Ledger

__all__ = ["SimResult", "WindowSummary", "write_atomic"]


@dataclass(frozen=True)
class WindowSummary:
    """Exact statistics of every signal over one window, and its energy ledger.

    ``error`` bounds the quadrature error of ``mean`` (0 on the exact engine);
    ``integral`` is the time integral of each signal over the window.
    """

    window: tuple[float, float]
    mean: Mapping[str, float]
    rms: Mapping[str, float]
    min: Mapping[str, float]
    max: Mapping[str, float]
    t_min: Mapping[str, float]
    t_max: Mapping[str, float]
    error: Mapping[str, float]
    ledger: Ledger
    integral: Mapping[str, float]


@dataclass(frozen=True)
class SimResult:
    """Outcome of :func:`bondgraph.simulate`.

    Attributes
    ----------
    t : sample times
    signals : name -> samples (values exact, in the mode in force)
    side : per sample, -1 before an event, +1 after it, 0 otherwise
    mode_index, modes : the mode of each sample, as an index into the keys ``modes``
    ledger : :class:`~bondgraph.energy.Ledger` over the whole run
    stats : engine, counts, compile and solve seconds
    success, status, message : as in scipy's OdeResult
    window_summary : :class:`WindowSummary` of the run's window
    final : every signal at the end of the run
    events, resets : the engine's event and state-jump logs
    states : the engine's full state at each sample (states, then energy integrals)
    """

    t: np.ndarray
    signals: Mapping[str, np.ndarray]
    side: np.ndarray
    mode_index: np.ndarray
    modes: list
    ledger: Ledger | None
    stats: Mapping[str, object]
    success: bool = True
    status: int = 0
    message: str = ""
    window_summary: WindowSummary | None = None
    final: Mapping[str, float] = field(default_factory=dict)
    events: object = None
    resets: object = None
    efficiency_spec: object = None
    run: object = field(default=None, repr=False, compare=False)
    options: Mapping[str, object] = field(default_factory=dict, repr=False)
    t_end: float = 0.0
    states: np.ndarray | None = field(default=None, repr=False)
    _windows: dict = field(default_factory=dict, repr=False, compare=False)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"no signal '{name}'; known: {', '.join(sorted(self.signals))}") \
                from None

    def __contains__(self, name) -> bool:
        return name in self.signals

    @property
    def units(self) -> dict[str, str]:
        """The unit of every sampled signal that has one (``t`` in s, energy integrals
        ``E[...]`` in J), inferred from the model (:func:`bondgraph.units.infer_units`)."""
        if "units" not in self._windows:
            spec = getattr(self.run, "spec", None)
            out = {"t": "s"}
            if spec is not None:
                from .units import infer_units
                um = infer_units(spec)
                for name in self.signals:
                    u = "J" if name.startswith("E[") else um.signal_unit(name)
                    if u is not None:
                        out[name] = u
            self._windows["units"] = out
        return dict(self._windows["units"])

    @property
    def window(self) -> tuple[float, float] | None:
        return None if self.window_summary is None else self.window_summary.window

    @property
    def t_events(self) -> np.ndarray:
        """Times of every event (schedule edges that changed a switch, guard crossings)."""
        return np.asarray(self.events.t) if self.events is not None else np.zeros(0)

    # -- statistics over any window --------------------------------------------------
    def over(self, window=None) -> WindowSummary:
        """:class:`WindowSummary` of ``window`` (default the run's own); another window is
        computed exactly by re-running from the last sample strictly before its start."""
        if window is None or (self.window is not None and
                              tuple(map(float, window)) == self.window):
            if self.window_summary is None:
                raise ValueError(f"the run failed: {self.message}")
            return self.window_summary
        w = (float(window[0]), float(window[1]))
        if not (0.0 <= w[0] < w[1] <= self.t_end):
            raise ValueError(f"window {w} must satisfy 0 <= t0 < t1 <= t_end = {self.t_end}")
        if w not in self._windows:
            i, x, key = self._start(w[0])
            out = self.run.solve((float(self.t[i]), w[1]), x, key, t_eval=np.array([w[1]]),
                                 window=w, **self._solver_options())
            if not out.success:
                raise ValueError(f"re-run over {w} failed: {out.message}")
            self._windows[w] = self.run.window_summary(out, w, self.t_end)
        return self._windows[w]

    def mean(self, name: str, window=None) -> float:
        """Time average of ``name`` over ``window`` (exact)."""
        return self._stat("mean", name, window)

    def rms(self, name: str, window=None) -> float:
        return self._stat("rms", name, window)

    def min(self, name: str, window=None) -> float:
        return self._stat("min", name, window)

    def max(self, name: str, window=None) -> float:
        return self._stat("max", name, window)

    def _stat(self, what, name, window):
        table = getattr(self.over(window), what)
        if name not in table:
            raise KeyError(f"no statistics of '{name}'; known: {', '.join(sorted(table))}")
        return float(table[name])

    def ledger_over(self, window) -> Ledger:
        """Energy ledger over ``window`` (jumps at ``t0 <= t < t1``)."""
        if window is not None and tuple(map(float, window)) == (0.0, self.t_end) and \
                self.ledger is not None:
            return self.ledger
        return self.over(window).ledger

    def at(self, t: float, side: str = "right") -> dict[str, float]:
        """Every sampled signal at time ``t``, exact: with ``side="left"`` the value just
        before an event at ``t``, with ``"right"`` (default) the value from ``t`` on."""
        if side not in ("left", "right"):
            raise ValueError("side must be 'left' or 'right'")
        t = float(t)
        if not 0.0 <= t <= self.t_end:
            raise ValueError(f"t={t} is outside the run [0, {self.t_end}]")
        if t == self.t_end and side == "right":
            return dict(self.final)
        i, x, key = self._start(t)
        t_s = float(self.t[i])
        run, names = self.run, self.run.sample_names
        if side == "left" and t > t_s:
            out = run.solve((t_s, t), x, key, t_eval=np.array([t]), window=(t_s, t),
                            **self._solver_options())
            xs, mi = out.window_states[2], out.window_states[3]
        else:
            t_hi = min(self.t_end, t + max(1e-9 * (1.0 + abs(t)), 1e-12))
            if t_hi <= t_s:
                xs, mi, out = x, None, None
            else:
                out = run.solve((t_s, t_hi), x, key, t_eval=np.array([t]),
                                **self._solver_options())
                xs, mi = out.x[:, 0], out.mode_index[0]
        if out is not None and not out.success:
            raise ValueError(f"re-run to t={t} failed: {out.message}")
        mkey = key if mi is None else out.modes[mi]
        vals = run.evaluate(run.mode_view(mkey), [t], xs, names)[:, 0]
        return dict(zip(names, vals.tolist()))

    def _start(self, t):
        """The last sample to restart from: strictly before ``t`` (an event at ``t`` itself,
        and its jump, then belong to what is re-run), or the first sample if ``t`` is the
        start; never a pre-event sample."""
        if self.run is None or self.t.size == 0:
            raise ValueError("this result cannot be re-run")
        ok = (self.t < t) | (self.t <= self.t[0]) & (t <= self.t[0])
        ok &= self.side != -1
        i = int(np.nonzero(ok)[0][-1])
        return i, self.run_state(i), self.modes[self.mode_index[i]]

    def run_state(self, i) -> np.ndarray:
        """The full engine state (states, then energy integrals) at sample ``i``."""
        return np.asarray(self.states[:, i], dtype=float)

    def _solver_options(self):
        o = self.options
        return {"engine": o["solver"], "method": o["method"], "rtol": o["rtol"],
                "atol": o["atol"], "max_step": o["max_step"]}

    # -- the summary ------------------------------------------------------------------
    def efficiency(self, window=None) -> dict | None:
        """The model's efficiency over ``window`` (see :class:`~bondgraph.model.EfficiencySpec`)."""
        eff = self.efficiency_spec
        if eff is None:
            return None
        ws = self.over(window)
        stored = ws.ledger.stored.get(eff.stored_in, 0.0)
        if eff.through:
            e_in = ws.integral[f"{eff.through}.p"]
        else:
            e_in = ws.ledger.supplied.get(eff.supplied_by, 0.0)
        out = {"definition": eff.describe(), "stored_in": eff.stored_in,
               "energy_in": e_in, "energy_stored": stored,
               "efficiency": stored / e_in if e_in else None}
        out["through" if eff.through else "supplied_by"] = eff.denominator
        return out

    def summary(self, window=None) -> dict:
        """JSON-ready summary: final values, exact window statistics, ledger, efficiency."""
        out = {"success": self.success, "message": self.message, "t_end": float(self.t_end),
               "final": {k: _num(v) for k, v in self.final.items()},
               "stats": dict(self.stats)}
        if not self.success:
            out["window"] = list(window) if window is not None else None
            return out
        ws = self.over(window)
        out["window"] = list(ws.window)
        for what in ("mean", "rms", "min", "max", "t_min", "t_max"):
            out[what] = {k: _num(v) for k, v in getattr(ws, what).items()}
        if self.stats.get("engine") == "stiff":
            out["quadrature_error"] = {k: _num(v) for k, v in ws.error.items()}
        out["energy"] = ws.ledger.as_dict()
        eff = self.efficiency(window)
        if eff is not None:
            out["efficiency"] = eff
        return out

    def to_json(self, window=None) -> str:
        return json.dumps(self.summary(window), indent=2, sort_keys=True)

    def to_file(self, path: str) -> None:
        """Write the samples to ``.csv`` or ``.npz``, atomically (``side`` is a column).

        CSV: a header row of ``name [unit]`` (no brackets where the unit is unknown or
        for ``side``), then one row per sample. NPZ: one array per name, and
        ``__metadata__``, a JSON string ``{"units": {name: unit or ""}}``.
        """
        names = ["t", "side"] + sorted(self.signals)
        cols = [self.t, self.side.astype(float)] + [self.signals[n] for n in names[2:]]
        units = self.units
        if path.endswith(".npz"):
            def write(fh):
                meta = np.array(json.dumps({"units": {n: units.get(n, "") for n in names}}))
                np.savez(fh, **dict(zip(names, cols)), __metadata__=meta)
        elif path.endswith(".csv"):
            def write(fh):
                head = [f"{n} [{units[n]}]" if units.get(n) else n for n in names]
                fh.write((",".join(head) + "\n").encode())
                np.savetxt(fh, np.column_stack(cols), delimiter=",", fmt="%.17g")
        else:
            raise ValueError(f"{path}: output must end in .csv or .npz")
        write_atomic(path, write)


def check_output(path, option: str, suffixes) -> str:
    """An output's format (its suffix, lower case, without the dot), checked before any
    work: a bad suffix, a missing folder or a place that cannot be written is a
    :class:`~bondgraph.errors.ModelError` naming ``option``."""
    from .errors import ModelError
    fmt = os.path.splitext(str(path))[1].lower()
    if fmt not in suffixes:
        raise ModelError(f"{option} {path}: must end in {' or '.join(suffixes)}")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ModelError(f"{option} {path}: no folder '{folder}'")
    if not os.access(folder, os.W_OK) or os.path.isdir(path) or \
            (os.path.exists(path) and not os.access(path, os.W_OK)):
        raise ModelError(f"{option} {path}: cannot write there")
    return fmt[1:]


def write_atomic(path: str, write) -> None:
    """Write a file through a temporary sibling and rename: never half-written."""
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=os.path.basename(path))
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)          # as open() would make it, not mkstemp's 0600
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _num(v):
    v = float(v)
    return v if np.isfinite(v) else None
