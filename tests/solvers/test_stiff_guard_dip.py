"""A guard that starts at its threshold, dips through a stiff transient and rises past the
threshold much later, over one long interval of the exact engine.

Found on the averaged boost (``bg simulate --averaged``): after the diode turned off, its
turn-on guard ``1e13 p - 1e4 q - 0.7`` started at 0, dipped within 1e-12 s as the leakage
mode (eigenvalue -5e12) decayed, and came back above 0 at 1.13 ms. The rate of such a guard
is below its own rounding once the fast part has decayed, so the search for the dip's
minimum by the rate's root stopped at the interval's end, and the crossing was reported
there (0.03 s) instead of at 1.13 ms. Expected here: the closed form of the slow part.
"""
import math

import numpy as np
import pytest

import solvers
from solvers import Guard, HybridSystem, Mode

A = np.array([[-5e12, 0.0], [0.0, -1e3]])
B = np.array([12.0, 0.0])                # p -> 12/5e12 = 2.4e-12, the guard's fast part -> 24
C, D = np.array([1e13, -1e4]), -0.7
Q0 = 3.445e-3                            # slow part 1e4 q: 34.45 at t=0


def _system():
    def mode(key):
        if not key[0]:
            g = Guard(0, lambda t, x: float(C @ x[:2] + D), +1, c=C, d=D, name="on")
            return Mode(key, lambda t, x: A @ x[:2] + B, lambda t, x: A, (g,), affine=(A, B))
        Z = np.zeros((2, 2))
        return Mode(key, lambda t, x: np.zeros(2), lambda t, x: Z, (), affine=(Z, np.zeros(2)))
    return HybridSystem(n_states=2, n_dynamic=2, controlled=[False], mode=mode)


@pytest.mark.parametrize("g0", [0.0, 1e-14, -1e-14])
@pytest.mark.parametrize("t_end", [0.03, 0.003])
def test_the_crossing_after_a_stiff_dip_is_found_where_the_slow_part_puts_it(g0, t_end):
    p0 = (1e4 * Q0 - D + g0) / 1e13          # the guard at g0 (its threshold) at t=0
    out = solvers.simulate_hybrid(_system(), (0.0, t_end), [p0, Q0], (False,),
                                  engine="exact", t_eval=np.array([t_end]))
    assert out.success, out.message
    ons = [e for e in out.events if e.new_key == (True,)]
    assert len(ons) == 1, out.events
    # after the fast transient: 24 - 0.7 - 1e4 q0 exp(-1e3 t) = 0
    t_star = math.log(1e4 * Q0 / (24.0 - 0.7)) / 1e3
    assert ons[0].t == pytest.approx(t_star, rel=1e-9)
