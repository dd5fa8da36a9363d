"""Schedules of controlled switches (PWM edges are known, never searched for).

Examples
--------
>>> from solvers import pwm_schedule
>>> sched = pwm_schedule(1.0, 0.25)
>>> times, states = sched(0.0, 2.0)
>>> times.tolist(), states[:, 0].tolist()
([0.0, 0.25, 1.0, 1.25, 2.0], [True, False, True, False, True])
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["pwm_schedule"]


def pwm_schedule(frequency, duty, *, on_state=(True,), off_state=None, offset=0.0):
    """Schedule callable for switches driven by one PWM command.

    Parameters
    ----------
    frequency : float
        PWM frequency (Hz).
    duty : float
        On fraction of the period, in [0, 1].
    on_state, off_state : sequence of bool
        Controlled-switch states (in controlled-index order) while the
        command is on / off; ``off_state`` defaults to the complement of
        ``on_state`` (e.g. ``on_state=(True, False)`` drives a low-side and
        a high-side MOSFET complementarily).
    offset : float
        Time of an on edge.

    Returns
    -------
    callable
        ``schedule(t0, t1) -> (times, states)``: the first entry is at
        ``t0`` with the state in force then, followed by every edge in
        ``(t0, t1]``.
    """
    if not 0.0 <= duty <= 1.0:
        raise ValueError("duty must be in [0, 1]")
    T = 1.0 / float(frequency)
    on = np.asarray(on_state, dtype=bool).reshape(-1)
    off = ~on if off_state is None else np.asarray(off_state, dtype=bool).reshape(-1)
    Ton = duty * T

    def schedule(t0, t1):
        k0 = math.floor((t0 - offset) / T) - 1
        k1 = math.ceil((t1 - offset) / T) + 1
        k = np.arange(k0, k1 + 1, dtype=float)
        t_on = offset + k * T
        if duty in (0.0, 1.0):
            times, is_on = t_on, np.full(k.size, duty == 1.0)
        else:
            times = np.empty(2 * k.size)
            times[0::2], times[1::2] = t_on, t_on + Ton
            is_on = np.zeros(2 * k.size, dtype=bool)
            is_on[0::2] = True
        # times are sorted: the entry in force at t0, then the edges in (t0, t1]
        i0, i1 = np.searchsorted(times, t0, side="right"), np.searchsorted(times, t1, side="right")
        times = np.concatenate(([t0], times[i0:i1]))
        is_on = np.concatenate((is_on[i0 - 1:i0], is_on[i0:i1]))
        states = np.empty((times.size, on.size), dtype=bool)
        for j in range(on.size):
            states[:, j] = (is_on & on[j]) | (~is_on & off[j])
        return times, states

    return schedule
