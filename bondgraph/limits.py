"""Run budgets: what one simulation may cost before it is refused or stopped.

A model file is untrusted input, and so is a command line: ``--t-end 1e9`` on a
25.6 kHz PWM model asks for 5e13 intervals. Every run has a budget with defaults a
laptop survives; each can be raised (``Limits(max_events=...)``, ``bg simulate
--max-events N``). What can be predicted (the schedule's intervals, the samples) is
refused before anything is allocated; what cannot (located events, stiff steps, modes
reached) stops the run cleanly with a message naming the option.

Examples
--------
>>> lim = Limits()
>>> lim.max_intervals
5000000
>>> predicted_intervals([{"kind": "pwm", "frequency": 1e3, "duty": 0.5, "phase": 0.0}], 2.0)
4002.0
>>> check_run(lim, [{"kind": "pwm", "frequency": 25.6e3, "duty": 0.5, "phase": 0.0}],
...           t_end=1e9, n_samples=2001)
Traceback (most recent call last):
...
bondgraph.limits.BudgetError: the run needs about 5.12e+13 switching intervals (pwm switch \
at 25600 Hz over 1e+09 s), more than the budget of 5000000: raise --max-intervals, or \
shorten --t-end
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .errors import ModelError

__all__ = ["Limits", "BudgetError", "predicted_intervals", "check_run", "OPTION", "LIMIT_HELP"]


class BudgetError(ModelError):
    """A run would exceed, or has exceeded, one of its :class:`Limits`."""


@dataclass(frozen=True)
class Limits:
    """The budget of one run.

    Attributes
    ----------
    max_intervals : int
        Intervals of the controlled switches' schedules (PWM and table edges), known
        before the run: refused up front.
    max_events : int
        Events of any kind (schedule edges and located crossings): the run stops.
    max_steps : int
        Steps of the stiff integrator, over all modes: the run stops.
    max_modes : int
        Distinct modes reached (each derived or loaded): the run stops.
    max_samples : int
        Output sample times. A grid larger than this is refused; ``samples="events"`` on
        a run with more events is thinned to an even grid of this many points (the
        statistics stay exact: they never come from the samples).
    """

    max_intervals: int = 5_000_000
    max_events: int = 5_000_000
    max_steps: int = 2_000_000
    max_modes: int = 256
    max_samples: int = 1_000_000

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ModelError(f"{OPTION[f.name]} {v!r}: expected an integer >= 1")


LIMIT_HELP = {
    "max_intervals": "switching intervals of the PWM and table schedules",
    "max_events": "events: schedule edges and located crossings",
    "max_steps": "steps of the stiff integrator",
    "max_modes": "distinct modes reached",
    "max_samples": "output samples ('events' sampling beyond it is thinned to an even grid)",
}

#: the ``bg simulate`` option that raises each limit
OPTION = {f.name: "--" + f.name.replace("_", "-") for f in dataclasses.fields(Limits)}


def predicted_intervals(settings, t_end: float) -> float:
    """Schedule intervals over ``[0, t_end]`` of validated switch settings
    (:meth:`bondgraph.runtime.Runtime.switch_settings`), as a float (it may be huge)."""
    total = 0.0
    for sw in settings:
        if sw["kind"] == "pwm":
            if 0.0 < sw["duty"] < 1.0:
                total += 2.0 * math.ceil(sw["frequency"] * t_end) + 2.0
        else:
            total += len(sw["times"])
    return total


def _describe(settings, t_end) -> str:
    parts = [f"pwm switch at {sw['frequency']:g} Hz" for sw in settings
             if sw["kind"] == "pwm" and 0.0 < sw["duty"] < 1.0]
    return f"{', '.join(parts) or 'switch tables'} over {t_end:g} s"


def check_run(limits: Limits, settings, *, t_end: float, n_samples: int | None) -> None:
    """Refuse, before anything is allocated, a run whose schedule or sample grid exceeds
    ``limits`` (:class:`BudgetError`, naming the option)."""
    need = predicted_intervals(settings, t_end)
    if need > limits.max_intervals:
        raise BudgetError(f"the run needs about {need:.3g} switching intervals "
                          f"({_describe(settings, t_end)}), more than the budget of "
                          f"{limits.max_intervals}: raise {OPTION['max_intervals']}, or "
                          "shorten --t-end")
    if n_samples is not None and n_samples > limits.max_samples:
        raise BudgetError(f"{n_samples:.3g} output samples exceed the budget of "
                          f"{limits.max_samples}: ask for fewer (--samples, --dt) or raise "
                          f"{OPTION['max_samples']}")
