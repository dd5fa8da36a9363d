"""Numerical engines: numpy, scipy and numba only. Never imports bondgraph or sympy.

Public API
----------
simulate_hybrid, HybridSystem, Mode, Guard, HybridResult
    Switched systems: exact piecewise-affine engine (numba) or stiff
    scipy engine, PWM schedules, guard crossings, consistent mode selection.
integrate, ContinuousResult
    Plain continuous integration (Radau/BDF/LSODA with analytic Jacobian).
pwm_schedule
    Schedule callable for PWM-driven controlled switches.
expm, propagate
    Numba matrix exponential; exact affine step with energy integrals.
"""
from . import _jitcache

_jitcache.refresh()     # before any compiled kernel is loaded from the cache

from ._linalg import expm  # noqa: E402
from .affine import propagate  # noqa: E402
from .continuous import integrate  # noqa: E402
from .hybrid import Guard, HybridSystem, Mode, simulate_hybrid  # noqa: E402
from .results import (ContinuousResult, EventLog, EventRecord, HybridResult,  # noqa: E402
                      ResetLog, ResetRecord)
from .schedule import pwm_schedule  # noqa: E402
from .selection import InconsistentModeError  # noqa: E402

__all__ = ["simulate_hybrid", "HybridSystem", "Mode", "Guard", "HybridResult", "EventLog",
           "EventRecord", "ResetLog", "ResetRecord", "integrate", "ContinuousResult",
           "pwm_schedule", "expm", "propagate", "InconsistentModeError"]
