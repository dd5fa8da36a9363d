"""Continuous (non-switched) integration over scipy's implicit solvers.

Examples
--------
>>> import numpy as np
>>> from solvers import integrate
>>> res = integrate(lambda t, y: -2.0 * y, lambda t, y: np.array([[-2.0]]),
...                 (0.0, 1.0), [1.0], t_eval=[1.0])
>>> bool(abs(res.y[0, -1] - np.exp(-2.0)) < 1e-8)
True
"""
from __future__ import annotations

import time

import numpy as np

from .results import ContinuousResult

__all__ = ["integrate"]


def integrate(fun, jac, t_span, y0, *, method="Radau", rtol=1e-8, atol=1e-10, t_eval=None,
              max_step=np.inf):
    """Integrate ``dy/dt = fun(t, y)`` with an analytic Jacobian.

    Parameters
    ----------
    fun : callable
        ``fun(t, y) -> dy/dt``.
    jac : callable or None
        ``jac(t, y) -> d fun / d y``; None: finite differences.
    t_span : (float, float)
    y0 : array_like
    method : {"Radau", "BDF", "LSODA"}
    rtol, atol : float
    t_eval : array_like, optional
        Sorted output times (dense output); default every step.
    max_step : float

    Returns
    -------
    ContinuousResult
        ``t``, ``y`` (n x n_samples), ``nfev``, ``njev``, ``nlu``,
        ``nsteps``, ``status`` (0 ok, -1 failed), ``message``, ``success``,
        ``solve_seconds``.
    """
    from .stiff import METHODS   # scipy.integrate loads only when a stiff solve is needed

    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}")
    t_wall = time.perf_counter()
    t0, t1 = float(t_span[0]), float(t_span[1])
    y0 = np.asarray(y0, dtype=float).reshape(-1)
    kw = {} if jac is None else {"jac": jac}
    solver = METHODS[method](fun, t0, y0, t1, rtol=rtol, atol=atol, max_step=max_step, **kw)
    te = None if t_eval is None else np.asarray(t_eval, dtype=float).reshape(-1)
    ts, ys, k = [], [], 0
    if te is None:
        ts.append(t0)
        ys.append(y0.copy())
    else:
        while k < te.size and te[k] <= t0:
            ts.append(te[k])
            ys.append(y0.copy())
            k += 1
    nsteps, status, message = 0, 0, "The solver successfully reached the end of the interval."
    while solver.status == "running":
        msg = solver.step()
        nsteps += 1
        if solver.status == "failed":
            status, message = -1, f"{method} failed at t={solver.t:.17g}: {msg}"
            break
        if te is None:
            ts.append(solver.t)
            ys.append(solver.y.copy())
        else:
            sol = None
            while k < te.size and te[k] <= solver.t:
                sol = sol or solver.dense_output()
                ts.append(te[k])
                ys.append(sol(te[k]))
                k += 1
    return ContinuousResult(
        t=np.array(ts), y=np.array(ys).reshape(-1, y0.size).T, nfev=solver.nfev,
        njev=solver.njev, nlu=solver.nlu, nsteps=nsteps, status=status, message=message,
        success=status == 0, solve_seconds=time.perf_counter() - t_wall)
