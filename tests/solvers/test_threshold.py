"""A diode that starts exactly at its threshold: a tie, not an event.

The guard ``s = w + z`` of an off diode starts at 0. A stiff transient
``z = -delta (1 - exp(-t/tau))`` first pulls it down (``ds/dt < 0`` at the start, so
the selection keeps the diode off), then the slow ramp ``w = r t`` lifts it through 0 at
``t*``, where ``r t* = delta (1 - exp(-t*/tau))``. The crossing must be located there,
after the start: located at the start, the selection kept the same mode, the engine
found the same crossing again, and the run stopped as chattering (pwm_swing.yaml at
t = 0.0134 s, where the leakage divider holds a body diode at its threshold).
"""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from solvers import HybridSystem, simulate_hybrid

from .circuits import affine_mode, lin_guard

TAU, DELTA, RATE = 1e-12, 2e-12, 1.0     # the dip: ~1e-12 for 1e-12 s, below atol
W0 = 1.0                                  # w starts at 1, the guard is w + z - 1


def _system(d=-W0):
    # states [w, z]: w' = r, z' = -(z + delta)/tau; the guard s = w + z + d turns it on
    A, b = [[0.0, 0.0], [0.0, -1.0 / TAU]], [RATE, -DELTA / TAU]
    off = affine_mode((False,), A, b, [lin_guard(0, [1.0, 1.0], d, +1, "D forward")])
    on = affine_mode((True,), A, b, [lin_guard(0, [1.0, 1.0], d, -1, "D reverse")])
    return HybridSystem(n_states=2, n_dynamic=2, controlled=[False],
                        mode={(False,): off, (True,): on}, switch_names=["D"])


def _t_star():
    """Where the guard crosses 0 after its dip (the exact solution)."""
    return brentq(lambda t: RATE * t - DELTA * (1 - math.exp(-t / TAU)), 0.1 * TAU, 1.0,
                  xtol=1e-24, rtol=1e-15)


@pytest.mark.parametrize("d", [-W0, np.nextafter(-W0, -2.0)], ids=["at_zero", "an_ulp_below"])
def test_a_guard_that_starts_in_a_tie_crosses_where_it_leaves_it(d):
    """The stiff engine with a tolerance the dip hides under (Radau's first step jumps it):
    the guard starts at 0, or an ulp below it (pwm_swing.yaml at duty 0.2)."""
    x0 = np.array([W0, 0.0])
    res = simulate_hybrid(_system(d), (0.0, 1e-6), x0, key0=(False,), engine="stiff",
                          rtol=1e-8, atol=1e-10)
    assert res.success, res.message
    assert res.modes[res.mode_index[0]] == (False,)        # the tie keeps it off at t = 0
    assert [e.new_key for e in res.events] == [(True,)]
    # after the start, within the guard's noise band (~2e-10 V at 1 V/s) of t*
    assert 0.0 < res.t_events[0] <= _t_star() + 1e-9


def test_the_exact_engine_finds_the_crossing_after_the_dip():
    x0 = np.array([W0, 0.0])
    res = simulate_hybrid(_system(), (0.0, 1e-6), x0, key0=(False,), engine="exact")
    assert res.success, res.message
    assert [e.new_key for e in res.events] == [(True,)]
    assert 0.0 < res.t_events[0] <= _t_star() + 1e-9
