"""Consistent modes with widely scaled guards: a node held by a leak resistor R sits
at ``R i``, so a diode's guard is ``(R/L) p - Vf`` with ``R/L = 3e12`` at 1 Gohm
(pwm_braking.yaml with the bridge off). An absolute state tolerance times
``sum |c|`` (1e-11 * 3e12 = 30 V) made the reverse-biased diodes ties at once
and the selection found no consistent mode; the guard noise now scales with
the guard (round-off of its terms, each state's own noise, the time
resolution), so scaling a guard by any factor changes nothing.
"""
import numpy as np
import pytest

from solvers import Guard, Mode, simulate_hybrid
from solvers.selection import select_mode, state_noise, violators

from .circuits import COIL, leaky_diode
from .closed_forms import affine_integrals, energies, with_constant_first

W0, T_END = 1.1, 1e-3


def closed_form(R):
    """Crossing time, final state and energies of ``leaky_diode`` from ``p = 0``."""
    ke, Rm, L, Vf, Rd = (COIL[k] for k in ("ke", "Rm", "L", "Vf", "Rd"))
    system = leaky_diode(R)
    off, on = system.mode((False,)), system.mode((True,))
    a_off, b_off = off.affine[0][1, 1], ke * W0
    p_star = L * Vf / R                       # node B reaches -Vf
    t_star = np.log1p(p_star * a_off / b_off) / a_off
    z, iz, izz = affine_integrals([[a_off]], [b_off], [0.0], t_star)
    x, ix, ixx = with_constant_first(W0, z, iz, izz, t_star)
    E = energies(off.quadratic, ix, ixx, t_star)
    A, b = on.affine
    z, iz, izz = affine_integrals([[A[1, 1]]], [b[1] + A[1, 0] * W0], x[1:], T_END - t_star)
    x, ix, ixx = with_constant_first(W0, z, iz, izz, T_END - t_star)
    return t_star, x, E + energies(on.quadratic, ix, ixx, T_END - t_star)


def balance(res):
    """supplied - dissipated - change of the coil's magnetic energy, relative."""
    E = res.x[2:, -1]
    dW = (res.x[1, -1] ** 2 - res.x[1, 0] ** 2) / (2 * COIL["L"])
    return (E[0] - E[1:].sum() - dW) / E[0]


@pytest.mark.parametrize("R", [1e3, 1e9])
def test_exact_leak_held_diode_turns_on_closed_form(R):
    x0 = np.array([W0, 0.0] + [0.0] * 6)
    res = simulate_hybrid(leaky_diode(R), (0.0, T_END), x0, engine="exact")
    assert res.success, res.message
    t_star, x_cf, E_cf = closed_form(R)
    assert res.modes[res.mode_index[0]] == (False,)           # reverse biased at t = 0
    assert len(res.events) == 1 and res.events[0].new_key == (True,)
    assert res.t_events[0] == pytest.approx(t_star, rel=1e-12, abs=8 * 2.2e-16 * T_END)
    assert res.x[1, -1] == pytest.approx(x_cf[1], rel=1e-12)
    assert np.allclose(res.x[2:, -1], E_cf, rtol=1e-11, atol=0)
    assert abs(balance(res)) < 1e-12


@pytest.mark.parametrize("R", [1e3, 1e9])
def test_stiff_leak_held_diode_turns_on(R):
    x0 = np.array([W0, 0.0] + [0.0] * 6)
    res = simulate_hybrid(leaky_diode(R), (0.0, T_END), x0, engine="stiff", rtol=1e-10,
                          atol=1e-14)
    assert res.success, res.message
    t_star, x_cf, E_cf = closed_form(R)
    assert [e.new_key for e in res.events] == [(True,)]
    if R < 1e6:        # at 1 Gohm the transient (tau = 1.6e-13 s) is below Radau's first step
        assert res.t_events[0] == pytest.approx(t_star, rel=1e-6)
    assert res.x[1, -1] == pytest.approx(x_cf[1], rel=1e-8)
    assert np.allclose(res.x[2:, -1], E_cf, rtol=1e-6, atol=1e-9 * E_cf[0])
    assert abs(balance(res)) < 1e-8


@pytest.mark.parametrize("scale", [1e-12, 1e12])
def test_scaled_guards_change_nothing(scale):
    x0 = np.array([W0, 0.0] + [0.0] * 6)
    ref = simulate_hybrid(leaky_diode(1e9), (0.0, T_END), x0, engine="exact")
    res = simulate_hybrid(leaky_diode(1e9, guard_scale=scale), (0.0, T_END), x0,
                          engine="exact")
    assert res.success, res.message
    assert [e.new_key for e in res.events] == [e.new_key for e in ref.events]
    assert res.t_events == pytest.approx(ref.t_events, rel=0, abs=8 * 2.2e-16 * T_END)
    assert np.allclose(res.x[:, -1], ref.x[:, -1], rtol=1e-13, atol=0)
    assert abs(balance(res)) < 1e-12
    # the stiff engine with its default tolerances (atol times sum |c| was 300 V here)
    st = simulate_hybrid(leaky_diode(1e9, guard_scale=scale), (0.0, T_END), x0, engine="stiff")
    assert st.success, st.message
    assert [e.new_key for e in st.events] == [(True,)]
    assert abs(balance(st)) < 1e-7


def _mode(c, d, direction, rate):
    """One state, ``dx/dt = rate``, one guard ``c x + d``."""
    guard = Guard(0, lambda t, z: c * z[0] + d, direction, c=np.array([c]), d=d)
    return Mode((False,), lambda t, z: np.array([rate]), None, (guard,),
                affine=(np.zeros((1, 1)), np.array([rate])))


@pytest.mark.parametrize("k", [1e-12, 1.0, 3e12])
def test_violators_are_scale_free(k):
    """``k (x - 0.7 u)`` with ``u = 1e-12`` and ``dx/dt > 0``, for any ``k``: violated
    above, a tie won by the derivative within the noise, clear below."""
    u, xs = 1e-12, np.array([1e-3])
    mode = _mode(k, -0.7 * u * k, +1, rate=1.0)
    noise = state_noise(xs)
    assert violators(mode, 0.0, np.array([0.0]), 1, xnoise=noise) == 0         # 0.7 u below
    assert violators(mode, 0.0, np.array([0.7001 * u]), 1, xnoise=noise) == 1
    assert violators(mode, 0.0, np.array([0.7 * u + 1e-16]), 1, xnoise=noise) == 1  # tie, rising
    down = _mode(k, -0.7 * u * k, +1, rate=-1.0)
    assert violators(down, 0.0, np.array([0.7 * u + 1e-16]), 1, xnoise=noise) == 0  # tie, falling


def test_crossing_residual_is_a_tie():
    """After a crossing located to the time resolution ``dt``, ``x`` is off zero by up to
    ``|dx/dt| dt``; the state noise of the flow that led there makes that a tie."""
    dt, rate = 1e-15, -6e4
    off = _mode(1.0, 0.0, +1, rate=0.0)         # D off: current held; on if x > 0
    on = _mode(1.0, 0.0, -1, rate=rate)         # D on: x falls; off if x < 0
    modes = {0: off, 1: on}
    x = np.array([0.5 * abs(rate) * dt])        # residual of the located zero
    noise = state_noise(np.array([1.0]), np.array([rate]), dt)
    assert select_mode(modes.__getitem__, 1, 0, 1, 0.3, x, 1, xnoise=noise, dt=dt) == 0
