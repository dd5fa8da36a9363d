"""Simulation results: named signals, the energy ledger and run statistics.

Signals are looked up by name: states (``"p_Lm"``, ``"theta_k"``), element
signals (``"Lm.f"``, ``"Rm.p"``, ``"Cuc.E"``) and bond signals (``"b3.e"``).

Examples
--------
>>> import numpy as np
>>> r = SimResult(np.array([0.0, 1.0]), {"x": np.array([1.0, 3.0])}, None, {})
>>> float(r["x"][-1])
3.0
>>> r.window_mean("x", (0.0, 1.0))
2.0
"""
from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .energy import Ledger

__all__ = ["SimResult", "write_atomic"]


@dataclass(frozen=True)
class SimResult:
    """Outcome of a simulation.

    Attributes
    ----------
    t : sample times
    signals : name -> samples
    ledger : :class:`~bondgraph.energy.Ledger` over the whole run
    stats : steps, evaluations, compile and solve seconds, event counts
    success, status, message : as in scipy's OdeResult
    """

    t: np.ndarray
    signals: Mapping[str, np.ndarray]
    ledger: Ledger | None
    stats: Mapping[str, float]
    success: bool = True
    status: int = 0
    message: str = ""
    mode: np.ndarray | None = None
    ledger_fn: object = field(default=None, repr=False, compare=False)
    efficiency_of: tuple[str, str] | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"no signal '{name}'; known: {', '.join(sorted(self.signals))}") \
                from None

    def __contains__(self, name) -> bool:
        return name in self.signals

    def window_mean(self, name: str, window) -> float:
        """Time average of a signal over ``window`` (trapezoidal on the samples)."""
        t0, t1 = window
        t, y = self.t, self.signals[name]
        keep = (t >= t0) & (t <= t1)
        tt, yy = t[keep], y[keep]
        if tt.size < 2 or tt[-1] <= tt[0]:
            return float(np.mean(yy)) if yy.size else float("nan")
        return float(np.trapezoid(yy, tt) / (tt[-1] - tt[0]))

    def window_means(self, window) -> dict[str, float]:
        """:meth:`window_mean` of every signal (one set of trapezoid weights for all)."""
        t0, t1 = window
        sel = np.nonzero((self.t >= t0) & (self.t <= t1))[0]
        tt = self.t[sel]
        if tt.size < 2 or tt[-1] <= tt[0]:
            return {k: self.window_mean(k, window) for k in self.signals}
        if sel[-1] - sel[0] + 1 == sel.size:
            sel = slice(sel[0], sel[-1] + 1)       # contiguous: views, no copies
        dt = np.diff(tt)
        w = np.zeros(tt.size)
        w[:-1] += dt
        w[1:] += dt
        w /= 2.0 * (tt[-1] - tt[0])
        # einsum, not BLAS: a threaded BLAS dot stalls on a busy machine (8 ms vs 30 us)
        return {k: float(np.einsum("i,i->", w, y[sel])) for k, y in self.signals.items()}

    def ledger_over(self, window) -> Ledger:
        """Energy ledger over a sub-window of the run."""
        if self.ledger_fn is None:
            raise ValueError("this result carries no energy integrals")
        return self.ledger_fn(window)

    def summary(self, window=None) -> dict:
        """JSON-ready summary: final values and window means of every signal."""
        window = window or (float(self.t[0]), float(self.t[-1]))
        led = self.ledger_over(window) if self.ledger_fn is not None else self.ledger
        out = {
            "success": self.success, "message": self.message,
            "t_end": float(self.t[-1]), "window": list(map(float, window)),
            "final": {k: _num(v[-1]) for k, v in self.signals.items()},
            "mean": {k: _num(v) for k, v in self.window_means(window).items()},
            "energy": led.as_dict() if led is not None else None,
            "stats": dict(self.stats),
        }
        if self.efficiency_of is not None and led is not None:
            store, source = self.efficiency_of
            e_in, e_stored = led.supplied.get(source, 0.0), led.stored.get(store, 0.0)
            out["efficiency"] = {"stored_in": store, "supplied_by": source,
                                 "energy_in": e_in, "energy_stored": e_stored,
                                 "efficiency": e_stored / e_in if e_in else None}
        return out

    def to_file(self, path: str) -> None:
        """Write signals to ``.csv`` or ``.npz``, atomically."""
        names = ["t"] + sorted(self.signals)
        cols = [self.t] + [self.signals[n] for n in names[1:]]
        if path.endswith(".npz"):
            def write(fh):
                np.savez(fh, **dict(zip(names, cols)))
        elif path.endswith(".csv"):
            def write(fh):
                fh.write((",".join(names) + "\n").encode())
                np.savetxt(fh, np.column_stack(cols), delimiter=",", fmt="%.17g")
        else:
            raise ValueError(f"{path}: output must end in .csv or .npz")
        write_atomic(path, write)

    def to_json(self, window=None) -> str:
        return json.dumps(self.summary(window), indent=2, sort_keys=True)


def write_atomic(path: str, write) -> None:
    """Write a file through a temporary sibling and rename: never half-written."""
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=os.path.basename(path))
    try:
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
