"""Shortcuts of the exact engine's kernel, each against closed forms.

- one scan sub-step when at most two states move (``nsub_for``): a guard that
  rises through its threshold and back inside one interval is still caught;
- resets computed only on their non-identity rows.
"""
import numpy as np
import pytest

from solvers import HybridSystem, simulate_hybrid
from solvers.exact import layout as LY
from solvers.exact.scan import nsub_for
from solvers.exact.engine import NSUB_MIN, _Tables

from .circuits import affine_mode, lin_guard, parabola, with_imposed_state

W0 = 1.1


def hump(theta=0.2):
    """``u' = -u``, ``v' = -2 v`` beside an imposed constant ``w``; the switch turns
    on when ``s = u - v - theta w / W0`` rises through 0 and off when it falls back.

    From ``u = v = 1``: ``s = e^-t - e^-2t - theta``, up at ``t1`` and down at ``t2``
    with ``e^-t = (1 +- sqrt(1 - 4 theta)) / 2``, both within one interval. States
    ``[u, v, w, E]`` with ``E = int u^2 dt = (1 - e^-2t) / 2``.
    """
    A, b = np.diag([-1.0, -2.0, 0.0]), np.zeros(3)
    Q = np.zeros((1, 3, 3))
    Q[0, 0, 0] = 1.0
    quad = (Q, np.zeros((1, 3)), np.zeros(1))
    c = [1.0, -1.0, -theta / W0]
    modes = {(False,): affine_mode((False,), A, b, [lin_guard(0, c, 0.0, +1, "up")], quad),
             (True,): affine_mode((True,), A, b, [lin_guard(0, c, 0.0, -1, "down")], quad)}
    system = HybridSystem(n_states=4, n_dynamic=3, controlled=[False], mode=modes,
                          switch_names=["H"])
    r = np.sqrt(max(1.0 - 4.0 * theta, 0.0))
    return system, np.array([1.0, 1.0, W0, 0.0]), (-np.log((1 + r) / 2), -np.log((1 - r) / 2))


def _nsub(A, b, h=1.0):
    """``nsub_for`` of one mode with dynamics ``(A, b)`` (no integrals)."""
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    tabs = _Tables(n, 0)
    tabs.add_mode(0, affine_mode((False,), A, b, [lin_guard(0, np.ones(n), -1.0, +1)]))
    tabs.I[LY.I_NSUBMIN] = NSUB_MIN
    return int(nsub_for(tabs.F, tabs.I, 0, h))


def test_one_substep_when_two_states_move():
    """Rows of ``M`` that are zero (imposed states) do not count; three moving states
    or a complex pair keep the sub-step scan."""
    assert _nsub(np.diag([-1.0, -2.0, 0.0]), np.zeros(3)) == 1
    assert _nsub([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], [0.0, -8.0, 0.0]) == 1
    assert _nsub(np.diag([-1.0, -2.0, -3.0]), np.zeros(3)) == NSUB_MIN
    assert _nsub(np.diag([-1.0, -2.0, 0.0]), [0.0, 0.0, 1.0]) == NSUB_MIN   # w moves
    assert _nsub([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]], np.zeros(3)) >= NSUB_MIN


def test_hump_beside_an_imposed_state_is_caught():
    """The guard goes up through 0 and back within the single interval [0, 2]."""
    system, x0, (t1, t2) = hump()
    res = simulate_hybrid(system, (0.0, 2.0), x0, engine="exact")
    assert res.success, res.message
    assert res.engine == "exact"
    assert np.allclose(res.t_events, [t1, t2], rtol=1e-14, atol=0)
    assert res.n_events_located == 2
    u, v, w, E = res.x[:, -1]
    assert u == pytest.approx(np.exp(-2.0), rel=1e-14)
    assert v == pytest.approx(np.exp(-4.0), rel=1e-14)
    assert w == W0
    assert E == pytest.approx((1 - np.exp(-4.0)) / 2, rel=1e-14)


@pytest.mark.parametrize("theta", [0.25 - 1e-6, 0.25 + 1e-6])
def test_hump_that_barely_reaches_the_threshold(theta):
    """Peak ``1/4 - theta`` at ``t = ln 2``: just above 0 (two events 2e-3 apart around
    ln 2) or just below (none)."""
    system, x0, _ = hump(theta)
    res = simulate_hybrid(system, (0.0, 2.0), x0, engine="exact")
    assert res.success, res.message
    if theta < 0.25:
        r = np.sqrt(1.0 - 4.0 * theta)
        want = [-np.log((1 + r) / 2), -np.log((1 - r) / 2)]
        assert np.allclose(res.t_events, want, rtol=1e-9, atol=0)
    else:
        assert len(res.t_events) == 0


def test_parabola_beside_an_imposed_state():
    """x = -1/2 + 4t - 4t^2 (a Jordan block: s' has one zero) with a constant w."""
    system = with_imposed_state(parabola()[0], w0=W0)
    x0 = np.array([-0.5, 4.0, W0, 0.0, 0.0])
    res = simulate_hybrid(system, (0.0, 1.0), x0, engine="exact")
    assert res.success, res.message
    want = [(1 - np.sqrt(0.5)) / 2, (1 + np.sqrt(0.5)) / 2]
    assert np.allclose(res.t_events, want, rtol=1e-14, atol=0)
    x, v, w, W, P = res.x[:, -1]
    assert w == W0 and P == pytest.approx(4.55 * W0 ** 2, rel=1e-13)
    assert W == pytest.approx(0.5 * v ** 2 - 0.5 * 4.0 ** 2, abs=1e-10)


def test_sparse_reset_rows():
    """A reset with a mixing row and identity rows: x_after = R x + r."""
    system, x0, (t1, _) = hump()
    R = np.eye(4)
    R[3] = [0.5, 0.0, 0.0, 2.0]          # E <- u/2 + 2 E + 1/8 (the guard is untouched)
    r = np.array([0.0, 0.0, 0.0, 0.125])
    system.reset_affine = lambda old, new: (R, r) if new == (True,) else None
    res = simulate_hybrid(system, (0.0, 0.5), x0, engine="exact")
    assert res.success, res.message
    assert len(res.resets) == 1 and res.resets.t[0] == pytest.approx(t1, rel=1e-14)
    xb, xa = res.resets.x_before[0], res.resets.x_after[0]
    assert np.array_equal(xa[:3], xb[:3])
    assert xb[0] == pytest.approx(np.exp(-t1), rel=1e-14)
    assert xb[3] == pytest.approx((1 - np.exp(-2 * t1)) / 2, rel=1e-14)
    assert xa[3] == pytest.approx(0.5 * xb[0] + 2.0 * xb[3] + 0.125, rel=1e-15)
