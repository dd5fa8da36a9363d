"""Exact stepping of affine dynamics with quadratic energy integrals."""
import numpy as np
import pytest

from solvers import integrate, propagate

V, R, L = 12.0, 1.5, 2e-3
TAU, I_INF = L / R, V / R


def rl_closed(i0, t):
    """i(t), int V i dt, int R i^2 dt of L di/dt = V - R i from i(0) = i0."""
    d = i0 - I_INF
    e1, e2 = np.exp(-t / TAU), np.exp(-2 * t / TAU)
    i = I_INF + d * e1
    ev = V * (I_INF * t + d * TAU * (1 - e1))
    er = R * (I_INF ** 2 * t + 2 * I_INF * d * TAU * (1 - e1) + d ** 2 * TAU / 2 * (1 - e2))
    return i, ev, er


QUAD = (np.array([[[0.0]], [[R]]]), np.array([[V], [0.0]]), np.zeros(2))


@pytest.mark.parametrize("t", [1e-7, 1e-4, 1.3e-3, 2e-2])
def test_rl_step_and_energy_integrals(t):
    i0 = -0.7
    z = propagate([[-R / L]], [V / L], [i0, 0.0, 0.0], t, QUAD)
    i, ev, er = rl_closed(i0, t)
    assert z[0] == pytest.approx(i, rel=1e-13, abs=1e-15)
    assert z[1] == pytest.approx(ev, rel=1e-12, abs=1e-15)
    assert z[2] == pytest.approx(er, rel=1e-12, abs=1e-15)
    # energy balance: supplied = dissipated + change in magnetic storage
    assert z[1] == pytest.approx(z[2] + 0.5 * L * (z[0] ** 2 - i0 ** 2), rel=1e-12, abs=1e-15)


def test_integrate_stiff_linear_closed_form():
    """y' = -k (y - cos t): y = (k^2 cos t + k sin t)/(k^2 + 1) + C e^{-kt}."""
    k = 1e4

    def fun(t, y):
        return -k * (y - np.cos(t))

    def jac(t, y):
        return np.array([[-k]])

    t_eval = np.linspace(0.0, 2.0, 9)
    res = integrate(fun, jac, (0.0, 2.0), [0.0], t_eval=t_eval, rtol=1e-10, atol=1e-12)
    C = -k ** 2 / (k ** 2 + 1)
    closed = (k ** 2 * np.cos(t_eval) + k * np.sin(t_eval)) / (k ** 2 + 1) + C * np.exp(-k * t_eval)
    assert res.success and res.njev > 0 and res.nsteps > 0
    assert np.allclose(res.y[0], closed, rtol=1e-8, atol=1e-10)
    assert res["nfev"] == res.nfev and "solve_seconds" in res.keys()
