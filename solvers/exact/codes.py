"""Return codes and event kinds of the exact engine's kernel, numba-free.

:mod:`solvers.exact.kernel` compiles these in (re-exported there);
:mod:`solvers.exact` reads them without importing numba.

Examples
--------
>>> from solvers.exact import codes as K
>>> K.DONE, K.NEED_MODE, K.ZENO
(0, 1, -1)
"""
# pending kinds / event kinds
P_NONE, P_INIT, P_SCHED, P_GUARD = 0, 1, 2, 3
KIND_SCHEDULE, KIND_GUARD = 0, 1
EXPMV_FALLBACK = 8.0      # ||A|| t beyond which expmv leaves its Taylor series
# return codes
DONE, NEED_MODE, NEED_RESET, BUF_SAMPLES, BUF_EVENTS, BUF_RESETS = 0, 1, 2, 3, 4, 5
ZENO, INCONSISTENT, MAX_EVENTS, NONFINITE = -1, -2, -3, -4
