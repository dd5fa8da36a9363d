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
from ._linalg import expm
from .affine import propagate
from .continuous import integrate
from .hybrid import Guard, HybridSystem, Mode, simulate_hybrid
from .results import ContinuousResult, EventLog, EventRecord, HybridResult, ResetLog, ResetRecord
from .schedule import pwm_schedule
from .selection import InconsistentModeError

__all__ = ["simulate_hybrid", "HybridSystem", "Mode", "Guard", "HybridResult", "EventLog",
           "EventRecord", "ResetLog", "ResetRecord", "integrate", "ContinuousResult",
           "pwm_schedule", "expm", "propagate", "InconsistentModeError"]
