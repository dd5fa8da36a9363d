"""Result containers of the hybrid and continuous drivers.

Event and reset logs keep their data as arrays (a 1 s PWM run has ~10^5
events) and build record objects only when indexed or iterated.

Examples
--------
>>> import numpy as np
>>> log = EventLog(np.array([0.5]), np.array([0]), np.array([1]), np.array([0]),
...                np.array([1]), [(False,), (True,)])
>>> log[0]
EventRecord(t=0.5, switch=0, kind='guard', old_key=(False,), new_key=(True,))
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

__all__ = ["EventRecord", "EventLog", "ResetRecord", "ResetLog", "HybridResult",
           "ContinuousResult"]

KINDS = ("schedule", "guard")


class EventRecord(NamedTuple):
    """One event: time, switch that fired, kind, key before and after."""

    t: float
    switch: int
    kind: str
    old_key: tuple
    new_key: tuple


class ResetRecord(NamedTuple):
    """One state jump applied at a mode change."""

    t: float
    old_key: tuple
    new_key: tuple
    x_before: np.ndarray
    x_after: np.ndarray


class EventLog(Sequence):
    """Array-backed sequence of :class:`EventRecord`.

    Attributes ``t``, ``switch``, ``kind_code`` (0 schedule, 1 guard),
    ``old_index`` and ``new_index`` (into ``modes``) are the raw arrays.
    """

    def __init__(self, t, switch, kind_code, old_index, new_index, modes):
        self.t, self.switch, self.kind_code = t, switch, kind_code
        self.old_index, self.new_index, self.modes = old_index, new_index, modes

    def __len__(self):
        return int(self.t.size)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        return EventRecord(float(self.t[i]), int(self.switch[i]), KINDS[int(self.kind_code[i])],
                           self.modes[int(self.old_index[i])], self.modes[int(self.new_index[i])])

    def __repr__(self):
        return f"EventLog({len(self)} events)"

    @property
    def kind(self):
        """Kinds as an array of strings."""
        return np.array(KINDS)[self.kind_code] if len(self) else np.zeros(0, dtype="<U8")


class ResetLog(Sequence):
    """Array-backed sequence of :class:`ResetRecord` (``x_before``/``x_after``
    are ``(n_resets, n_states)`` arrays)."""

    def __init__(self, t, old_index, new_index, x_before, x_after, modes):
        self.t, self.old_index, self.new_index = t, old_index, new_index
        self.x_before, self.x_after, self.modes = x_before, x_after, modes

    def __len__(self):
        return int(self.t.size)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        return ResetRecord(float(self.t[i]), self.modes[int(self.old_index[i])],
                           self.modes[int(self.new_index[i])], self.x_before[i].copy(),
                           self.x_after[i].copy())

    def __repr__(self):
        return f"ResetLog({len(self)} resets)"


class _Bunch:
    """Attribute access plus ``res["name"]``, ``keys()`` (OdeResult spirit)."""

    def __getitem__(self, name):
        try:
            return getattr(self, name)
        except AttributeError:
            raise KeyError(name) from None

    def keys(self):
        return [f.name for f in fields(self)]

    def __repr__(self):
        def short(v):
            if isinstance(v, np.ndarray):
                return f"array(shape={v.shape})"
            if isinstance(v, (list, tuple)) and len(v) > 6:
                return f"[{len(v)} items]"
            return repr(v)
        w = max(len(k) for k in self.keys())
        return "\n".join(f"{k.rjust(w)}: {short(getattr(self, k))}" for k in self.keys())


@dataclass(frozen=True, repr=False)
class HybridResult(_Bunch):
    """Result of :func:`solvers.simulate_hybrid`.

    Attributes
    ----------
    t : ndarray (n_samples,)
        Sample times: every interval end and event (pre- and post-event
        samples share the event time), or ``t_eval``.
    x : ndarray (n_states, n_samples)
    mode_index : ndarray (n_samples,)
        Index into ``modes`` of the mode in force at each sample.
    modes : list of tuple
        Keys of the modes reached, in index order.
    t_events : ndarray
        Times of all events (schedule edges that changed a switch and guard
        crossings), in order.
    events : EventLog
    resets : ResetLog
        Every state jump (non-identity reset) applied.
    n_mode_switches : int
        Events after which the key differs from before.
    n_events_located : int
        Guard crossings located.
    n_modes_derived : int
        Calls to ``system.mode`` (each key once).
    nfev, njev, nlu, nsteps : int
        Solver counters (exact engine: ``nlu`` = matrix exponentials,
        ``nsteps`` = propagation steps).
    status : int
        0 finished, -1 failed.
    message : str
    success : bool
    solve_seconds : float
        Wall time, less the time spent deriving modes (``derive_seconds``).
    engine : str
        "exact" or "stiff".
    n_expm : int
        Matrix exponentials computed (exact engine).
    derive_seconds : float
    t_final, x_final, mode_final : float, ndarray, int
        Where the run ended: time, full state and mode index (after any event there).
    window_stats : solvers.statistics.WindowStats or None
        Statistics of the system's signals over ``window``.
    window_states : tuple or None
        ``(x0, mode0, x1, mode1)``: the states at the window's ends (left limits) and the
        indices of the modes they were reached in.
    load_seconds : float
        Loading the compiled kernel (the first run in a process), not in ``solve_seconds``.
    segments_compiled : int
        Stiff engine, ``method="EXPRB"``: the segments integrated by the compiled
        exponential Rosenbrock kernel (the others by Radau).
    """

    t: np.ndarray
    x: np.ndarray
    mode_index: np.ndarray
    modes: list
    t_events: np.ndarray
    events: EventLog
    resets: ResetLog
    n_mode_switches: int
    n_events_located: int
    n_modes_derived: int
    nfev: int
    njev: int
    nlu: int
    nsteps: int
    status: int
    message: str
    success: bool
    solve_seconds: float
    engine: str
    n_expm: int = 0
    derive_seconds: float = 0.0
    t_final: float | None = None
    x_final: np.ndarray | None = None
    mode_final: int | None = None
    window_stats: object = None
    window_states: tuple | None = None
    load_seconds: float = 0.0
    segments_compiled: int = 0


@dataclass(frozen=True, repr=False)
class ContinuousResult(_Bunch):
    """Result of :func:`solvers.integrate` (fields as in scipy's OdeResult)."""

    t: np.ndarray
    y: np.ndarray
    nfev: int
    njev: int
    nlu: int
    nsteps: int
    status: int
    message: str
    success: bool
    solve_seconds: float
