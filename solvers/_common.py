"""Shared Python-side machinery of the hybrid engines.

Keys travel internally as int bit masks (bit ``i`` set = switch ``i`` on);
they are turned into ``tuple[bool, ...]`` only when talking to the system.

Examples
--------
>>> mask_of((True, False, True)), key_of(5, 3)
(5, (True, False, True))
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

__all__ = ["mask_of", "key_of", "ModeCache", "ResetResolver", "prepare_schedule",
           "EngineOutput", "NotAffineError", "switch_label"]

MAX_SWITCHES = 62


class NotAffineError(Exception):
    """A reached mode (or reset) cannot be handled by the exact engine; ``t``, when known,
    is the time of the event that reached it."""

    def __init__(self, message, t=None):
        super().__init__(message)
        self.t = t


class SampleBudgetError(Exception):
    """Sampling every event would record more than ``max_samples`` samples."""


def mask_of(key):
    """Bit mask of a key (sequence of bools)."""
    m = 0
    for i, v in enumerate(key):
        if v:
            m |= 1 << i
    return m


def key_of(mask, n_switches):
    """Key tuple of a bit mask."""
    return tuple(bool((int(mask) >> i) & 1) for i in range(n_switches))


def switch_label(system, i):
    """``"switch 3 ('D1')"`` when the system names its switches, else ``"switch 3"``."""
    names = getattr(system, "switch_names", None)
    if names is not None and i < len(names) and names[i]:
        return f"switch {i} ({names[i]!r})"
    return f"switch {i}"


def switches_state(system, mask):
    """``"{Q=on, D1=off}"`` (or by index) for a key mask."""
    n = int(np.size(system.controlled))
    names = getattr(system, "switch_names", None) or [str(i) for i in range(n)]
    return "{" + ", ".join(f"{names[i]}={'on' if (int(mask) >> i) & 1 else 'off'}"
                           for i in range(n)) + "}"


def switches_text(system, mask):
    idx = [i for i in range(MAX_SWITCHES + 1) if (int(mask) >> i) & 1]
    return ", ".join(switch_label(system, i) for i in idx) if idx else "none"


class ModeCache:
    """Derives each mode once, on first use, and validates it.

    Parameters
    ----------
    system : hybrid system
        Anything with ``mode(key)``, ``n_states``, ``n_dynamic`` and
        ``controlled``.
    """

    def __init__(self, system):
        self.system = system
        self.n = int(system.n_dynamic)
        self.N = int(system.n_states)
        self.controlled = np.asarray(system.controlled, dtype=bool).reshape(-1)
        self.n_switches = int(self.controlled.size)
        if self.n_switches > MAX_SWITCHES:
            raise ValueError(f"at most {MAX_SWITCHES} switches are supported")
        self.ctrl_idx = np.flatnonzero(self.controlled)
        self.ctrl_mask = sum(1 << int(i) for i in self.ctrl_idx)
        self.auto_mask = ((1 << self.n_switches) - 1) & ~self.ctrl_mask
        self._modes = {}
        self.derive_seconds = 0.0

    def __len__(self):
        return len(self._modes)

    def get(self, mask):
        """The Mode of bit mask ``mask`` (derived and validated on first use)."""
        mask = int(mask)
        mode = self._modes.get(mask)
        if mode is None:
            key = key_of(mask, self.n_switches)
            t0 = time.perf_counter()
            mode = self.system.mode(key)
            self.derive_seconds += time.perf_counter() - t0
            self._validate(key, mode)
            self._modes[mask] = mode
        return mode

    def _validate(self, key, mode):
        n, m = self.n, self.N - self.n
        for g in mode.guards:
            if not 0 <= g.switch < self.n_switches or self.controlled[g.switch]:
                raise ValueError(f"mode {key}: guard {g.name!r} toggles switch {g.switch}, "
                                 "which is not an autonomous switch")
            if g.direction not in (1, -1):
                raise ValueError(f"mode {key}: guard {g.name!r} direction must be +1 or -1")
            if g.c is not None and np.asarray(g.c).size != n:
                raise ValueError(f"mode {key}: guard {g.name!r} c must have {n} entries")
        if mode.affine is not None:
            A, b = mode.affine
            if np.shape(A) != (n, n) or np.size(b) != n:
                raise ValueError(f"mode {key}: affine (A, b) must be ({n}x{n}, {n})")
        if mode.quadratic is not None:
            Q, L, c = mode.quadratic
            if np.shape(Q) != (m, n, n) or np.shape(L) != (m, n) or np.size(c) != m:
                raise ValueError(f"mode {key}: quadratic (Q, L, c) must be "
                                 f"({m}x{n}x{n}, {m}x{n}, {m})")

    @staticmethod
    def exact_ok(mode, m):
        """True when the exact engine can integrate ``mode``."""
        if mode.affine is None or (m > 0 and mode.quadratic is None):
            return False
        return all(g.c is not None for g in mode.guards)


class ResetResolver:
    """Reset maps of a system: ``reset_affine`` if it has one, else ``reset``.

    ``affine(old, new, t, x)`` returns ``(R, r)`` or None (identity); a plain
    callable is probed once per transition (basis vectors, then checked on
    two random states and on the actual ``x``) and must be affine in ``x``.
    """

    def __init__(self, system, N):
        self.system = system
        self.N = N
        self.affine_fn = getattr(system, "reset_affine", None)
        self.fn = getattr(system, "reset", None)
        self.n_switches = int(np.size(system.controlled))
        self._cache = {}

    @property
    def active(self):
        return self.affine_fn is not None or self.fn is not None

    def _call(self, old, new, t, x):
        y = self.fn(key_of(old, self.n_switches), key_of(new, self.n_switches), t,
                    np.array(x, dtype=float))
        return np.asarray(y, dtype=float).reshape(self.N)

    def affine(self, old, new, t, x):
        pair = (int(old), int(new))
        if pair in self._cache:
            return self._cache[pair]
        if self.affine_fn is not None:
            res = self.affine_fn(key_of(old, self.n_switches), key_of(new, self.n_switches))
            if res is not None:
                R, r = res
                res = (np.asarray(R, dtype=float).reshape(self.N, self.N),
                       np.asarray(r, dtype=float).reshape(self.N))
        else:
            N = self.N
            r = self._call(old, new, t, np.zeros(N))
            R = np.empty((N, N))
            for j in range(N):
                e = np.zeros(N)
                e[j] = 1.0
                R[:, j] = self._call(old, new, t, e) - r
            rng = np.random.default_rng(pair)
            for xt in (rng.standard_normal(N), 1e3 * rng.standard_normal(N), np.asarray(x)):
                got = self._call(old, new, t, xt)
                want = R @ xt + r
                if not np.allclose(got, want, rtol=1e-9, atol=1e-12 * (1 + np.abs(xt).max())):
                    raise NotAffineError(
                        f"reset {key_of(old, self.n_switches)} -> "
                        f"{key_of(new, self.n_switches)} is not affine in x")
            res = (R, r)
        if res is not None and np.array_equal(res[0], np.eye(self.N)) and not res[1].any():
            res = None
        self._cache[pair] = res
        return res

    def apply(self, old, new, t, x):
        """State after the reset ``old -> new`` (x itself if no reset)."""
        if self.fn is not None:
            return self._call(old, new, t, x)
        if self.affine_fn is not None:
            res = self.affine(old, new, t, x)
            if res is not None:
                return res[0] @ x + res[1]
        return np.array(x, dtype=float)


def prepare_schedule(system, cache, t0, t1, key0_mask):
    """Schedule edges strictly inside ``(t0, t1)`` as ``(times, bits)`` and the
    initial key mask (controlled bits from the schedule entry in force at t0).

    Entries that change nothing are dropped; equal times keep the last one.
    """
    sched = getattr(system, "schedule", None)
    ctrl_bits = np.array([1 << int(i) for i in cache.ctrl_idx], dtype=np.int64)
    if sched is None or ctrl_bits.size == 0:
        return np.zeros(0), np.zeros(0, dtype=np.int64), key0_mask
    times, states = sched(t0, t1)
    times = np.asarray(times, dtype=float).reshape(-1)
    states = np.asarray(states, dtype=bool).reshape(times.size, ctrl_bits.size)
    if times.size > 1 and not (times[1:] >= times[:-1]).all():
        raise ValueError("schedule times must be non-decreasing")
    bits = np.zeros(times.size, dtype=np.int64)
    for j, bit in enumerate(ctrl_bits):
        bits |= states[:, j].astype(np.int64) * bit
    ctrl_total = int(ctrl_bits.sum())
    # sorted: the entries at or before t0, and those strictly inside (t0, t1)
    i0, i1 = np.searchsorted(times, t0, side="right"), np.searchsorted(times, t1, side="left")
    cur = (key0_mask & ctrl_total) if i0 == 0 else int(bits[i0 - 1])
    key0 = (key0_mask & ~ctrl_total) | cur
    times, bits = times[i0:i1], bits[i0:i1]
    if times.size:
        same = times[1:] == times[:-1]
        if same.any():                                         # last of equal times
            last = np.append(~same, True)
            times, bits = times[last], bits[last]
        keep = bits != np.concatenate(([cur], bits[:-1]))
        if not keep.all():
            times, bits = times[keep], bits[keep]
    return np.ascontiguousarray(times), np.ascontiguousarray(bits, dtype=np.int64), key0


@dataclass
class EngineOutput:
    """Raw output of one engine run (assembled into a HybridResult)."""

    engine: str
    t: np.ndarray
    x: np.ndarray                      # (N, n_samples)
    mode_index: np.ndarray
    mode_masks: list
    ev_t: np.ndarray
    ev_switch: np.ndarray
    ev_kind: np.ndarray
    ev_old: np.ndarray
    ev_new: np.ndarray
    rs_t: np.ndarray
    rs_old: np.ndarray
    rs_new: np.ndarray
    rs_xb: np.ndarray
    rs_xa: np.ndarray
    n_mode_switches: int = 0
    n_events_located: int = 0
    nfev: int = 0
    njev: int = 0
    nlu: int = 0
    nsteps: int = 0
    n_expm: int = 0
    status: int = 0
    message: str = ""
    extra: dict = field(default_factory=dict)
