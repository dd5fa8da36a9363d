"""``engine="auto"`` chooses by size: the exact engine up to ``EXACT_MAX_STATES`` dynamic
states, the stiff engine above (bench/bench_ladder.py measures where the exact engine's
quadratic basis makes it the slower one). Either engine gives the closed form."""
import numpy as np
import pytest

from solvers import HybridSystem, simulate_hybrid
from solvers.hybrid import EXACT_MAX_STATES

from .circuits import affine_mode


def decays(n):
    """``x_i' = -(i + 1) x_i``, one mode, no switch that ever moves."""
    rates = np.arange(1.0, n + 1.0)
    mode = affine_mode((False,), np.diag(-rates), np.zeros(n), [])
    return HybridSystem(n_states=n, n_dynamic=n, controlled=[True], mode={(False,): mode}), rates


@pytest.mark.parametrize("n, engine", [(EXACT_MAX_STATES, "exact"),
                                       (EXACT_MAX_STATES + 1, "stiff")])
def test_auto_chooses_the_engine_by_size(n, engine):
    system, rates = decays(n)
    res = simulate_hybrid(system, (0.0, 0.5), np.ones(n), rtol=1e-10, atol=1e-12)
    assert res.success, res.message
    assert res.engine == engine
    np.testing.assert_allclose(res.x[:, -1], np.exp(-rates * 0.5), rtol=1e-7)


def test_the_exact_engine_can_still_be_asked_for_above_the_limit():
    n = EXACT_MAX_STATES + 1
    system, rates = decays(n)
    res = simulate_hybrid(system, (0.0, 0.5), np.ones(n), engine="exact")
    assert res.success and res.engine == "exact"
    np.testing.assert_allclose(res.x[:, -1], np.exp(-rates * 0.5), rtol=1e-12)
