"""Numerical engines: numpy, scipy and numba only. Never imports bondgraph or sympy.

Public API
----------
simulate_hybrid, HybridSystem, Mode, Guard, HybridResult
    Switched systems: exact piecewise-affine engine (an ahead-of-time
    compiled kernel, see :mod:`solvers.exact.aot`, or numba's JIT) or stiff
    scipy engine, PWM schedules, guard crossings, consistent mode selection.
integrate, ContinuousResult
    Plain continuous integration (Radau/BDF/LSODA with analytic Jacobian).
pwm_schedule
    Schedule callable for PWM-driven controlled switches.
expm, propagate
    Numba matrix exponential; exact affine step with energy integrals.

``import solvers`` does not import numba (nor scipy.integrate) and touches no file:
``expm`` and ``propagate`` load numba on first access, and the exact engine runs without
it when its compiled kernel is available. The first import of one of the package's numba
modules drops numba's cache files of the package if their sources changed
(:mod:`solvers._jitcache`).

Examples
--------
>>> import solvers
>>> solvers.expm([[0.0, 1.0], [0.0, 0.0]]).tolist()
[[1.0, 1.0], [0.0, 1.0]]
"""
from .continuous import integrate
from ._common import SampleBudgetError
from .hybrid import Guard, HybridSystem, Mode, simulate_hybrid
from .results import (ContinuousResult, EventLog, EventRecord, HybridResult, ResetLog,
                      ResetRecord)
from .schedule import pwm_schedule
from .selection import InconsistentModeError

__all__ = ["simulate_hybrid", "HybridSystem", "Mode", "Guard", "HybridResult", "EventLog",
           "EventRecord", "ResetLog", "ResetRecord", "integrate", "ContinuousResult",
           "pwm_schedule", "expm", "propagate", "InconsistentModeError", "SampleBudgetError"]

# public names that need numba: imported on first access (PEP 562)
_LAZY = {"expm": "._linalg", "propagate": ".affine"}


def __getattr__(name):
    if name in _LAZY:
        from importlib import import_module
        value = getattr(import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
