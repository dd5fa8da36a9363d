"""Energy integrals of stiff modes: a fast leak current (eigenvalue ~ -2 R_leak / L,
-6e12 1/s at 1 Gohm) beside a slow capacitor it charges (pwm_braking.yaml with
D3 on), against the stable closed form of :mod:`.closed_forms`.

Before the deviation-form squarings, a 10 ms step lost ~1e-3 relative in the
slow charge and in every energy at R = 1 Gohm (the rounding of the slow
factor multiplied by 2^s ~ |lambda| h); a state with exactly zero rate only
stayed constant because zero rows were special-cased.
"""
import numpy as np
import pytest

from solvers import HybridSystem, propagate, simulate_hybrid

from .circuits import COIL, affine_mode, leak_charge_mode
from .closed_forms import affine_integrals, energies, with_constant_first

W0 = 1.1                                  # imposed momentum (its rate is exactly 0)


def closed_form(R, x0, t):
    """``[x, E]`` at ``t`` from ``x0`` (all integrals from 0) in the leak-charge mode."""
    A, b, quad, _ = leak_charge_mode(R)
    w = x0[0]
    z, iz, izz = affine_integrals(A[1:, 1:], b[1:] + A[1:, 0] * w, x0[1:], t)
    x, ix, ixx = with_constant_first(w, z, iz, izz, t)
    return x, energies(quad, ix, ixx, t)


def balance(E, stored, x0, x1):
    """supplied - dissipated - stored change, relative to supplied."""
    return (E[0] - E[1:].sum() - (stored(x1) - stored(x0))) / E[0]


@pytest.mark.parametrize("R", [1e4, 1e7, 1e9])
@pytest.mark.parametrize("h", [1e-6, 1e-4, 1e-2])
def test_propagate_fast_leak_beside_slow_charge(R, h):
    A, b, quad, stored = leak_charge_mode(R)
    x0 = np.array([W0, 2e-3, 0.0])         # 6 A in the coil, capacitor empty
    m = quad[0].shape[0]
    z = propagate(A, b, np.concatenate([x0, np.zeros(m)]), h, quad)
    x_cf, E_cf = closed_form(R, x0, h)
    assert z[0] == W0                                          # zero rate: exact
    assert z[2] == pytest.approx(x_cf[2], rel=1e-14)           # slow charge
    # the coil flux has decayed from 2e-3 to ~1e-12: judge it on its input scale
    assert abs(z[1] - x_cf[1]) <= 4e-16 * x0[1] + 1e-13 * abs(x_cf[1])
    assert np.allclose(z[3:], E_cf, rtol=1e-13, atol=0)
    assert z[4] == pytest.approx(COIL["beta"] * W0 ** 2 * h, rel=2e-16)   # constant power
    assert abs(balance(z[3:], stored, x0, z[:3])) < 1e-12


def _one_mode_system(R):
    A, b, quad, _ = leak_charge_mode(R)
    mode = affine_mode((False,), A, b, [], quad)
    return HybridSystem(n_states=3 + quad[0].shape[0], n_dynamic=3, controlled=[False],
                        mode={(False,): mode})


@pytest.mark.parametrize("R", [1e5, 1e9])
@pytest.mark.parametrize("q0", [0.0, 200.0])
def test_exact_engine_2000_stiff_intervals(R, q0):
    """2000 intervals of 10 us (|lambda| h = 6e7 at 1 Gohm) plus a truncated last one:
    the state and every energy integral match one closed-form step over the span."""
    _, _, quad, stored = leak_charge_mode(R)
    m = quad[0].shape[0]
    x0 = np.array([W0, 2e-3, q0])
    t_end = 2000e-5 + 3.7e-6
    res = simulate_hybrid(_one_mode_system(R), (0.0, t_end), np.concatenate([x0, np.zeros(m)]),
                          engine="exact", max_step=1e-5)
    assert res.success, res.message
    assert res.nsteps == 2001
    x_cf, E_cf = closed_form(R, x0, t_end)
    x1, E1 = res.x[:3, -1], res.x[3:, -1]
    assert np.all(res.x[0] == W0)                              # never drifts
    assert E1[1] == pytest.approx(COIL["beta"] * W0 ** 2 * t_end, rel=1e-13)
    assert x1[2] == pytest.approx(x_cf[2], rel=1e-12)
    assert np.allclose(E1, E_cf, rtol=1e-12, atol=0)
    assert abs(balance(E1, stored, x0, x1)) < 1e-11


def test_stiff_engine_agrees_on_the_stiff_mode():
    """The scipy engine on the same mode (R = 10 Mohm): its own accuracy, and the balance."""
    _, _, quad, stored = leak_charge_mode(1e7)
    m = quad[0].shape[0]
    x0 = np.array([W0, 2e-3, 0.0])
    res = simulate_hybrid(_one_mode_system(1e7), (0.0, 2e-3), np.concatenate([x0, np.zeros(m)]),
                          engine="stiff", rtol=1e-10, atol=1e-14)
    assert res.success, res.message
    x_cf, E_cf = closed_form(1e7, x0, 2e-3)
    assert np.all(res.x[0] == W0)
    assert res.x[2, -1] == pytest.approx(x_cf[2], rel=1e-8)
    assert np.allclose(res.x[3:, -1], E_cf, rtol=1e-7)
    assert abs(balance(res.x[3:, -1], stored, x0, res.x[:3, -1])) < 1e-7


def _check_samples(R, x0, te, rtol_energy, rel_charge):
    """Samples at ``te`` in one stretch of the leak-charge mode against the closed form:
    energies, charge, flux (on its input scale) and the balance (on the stored energy's)."""
    _, _, quad, stored = leak_charge_mode(R)
    m = quad[0].shape[0]
    res = simulate_hybrid(_one_mode_system(R), (0.0, te[-1]), np.concatenate([x0, np.zeros(m)]),
                          engine="exact", t_eval=te)
    assert res.success, res.message
    for k, t in enumerate(te):
        x_cf, E_cf = closed_form(R, x0, t)
        E, x1 = res.x[3:, k], res.x[:3, k]
        assert np.allclose(E, E_cf, rtol=rtol_energy, atol=0), t
        assert x1[2] == pytest.approx(x_cf[2], rel=rel_charge)
        assert abs(x1[1] - x_cf[1]) <= 1e-14 * x0[1]
        assert abs(E[0] - E[1:].sum() - (stored(x1) - stored(x0))) < 1e-13 * stored(x0)


@pytest.mark.parametrize("R", [1e2, 1e4])
def test_dense_samples_of_badly_scaled_states(R):
    """Dense output (the Taylor series of expmv, not the cached exponentials) with a
    coil flux of 2e-3 beside a charge of 200: every sample's energies match the
    closed form. A normwise Taylor stopping test truncated the small components
    (1e-10 relative in the energies)."""
    lam = 2 * R / COIL["L"]                                  # the fast eigenvalue
    te = np.sort(np.random.default_rng(2).uniform(0.0, 12.0 / lam, 25))
    _check_samples(R, np.array([W0, 2e-3, 200.0]), te, 1e-13, 1e-15)


@pytest.mark.parametrize("R", [1e3, 1e5, 1e9])
def test_samples_far_beyond_the_taylor_range(R):
    """Samples up to ``|lambda| t ~ 1e8`` inside one stretch of the coupled stiff mode (the
    flux and the charge feed each other: the Pade path, since its slow eigenvalue is known
    to ``eps ||M||`` only; the eigen path lost 5e-9 here): the closed form's accuracy."""
    lam = 2 * R / COIL["L"]
    te = np.sort(np.concatenate([np.geomspace(10.0 / lam, 1e8 / lam, 12), [2e-3]]))
    _check_samples(R, np.array([W0, 2e-3, 50.0]), te, 1e-12, 1e-14)


def _decay_mode(R):
    """The leak-charge mode with the charge held (no diode current): the coil flux decays
    alone beside two constant states, a mode a permutation makes triangular (the engine's
    closed-form eigen path: eigenvalues exact)."""
    A, b, quad, _ = leak_charge_mode(R)
    A, b = A.copy(), b.copy()
    A[2, :], b[2], A[1, 2] = 0.0, 0.0, 0.0
    return A, b, quad


def _decay_closed_form(R, x0, t):
    """``[x, E]``: the flux's own 1-state closed form, the other two held."""
    A, b, quad = _decay_mode(R)
    w, q = x0[0], x0[2]
    z, iz, izz = affine_integrals(A[1:2, 1:2], b[1:2] + A[1, 0] * w, x0[1:2], t)
    x = np.array([w, z[0], q])
    ix = np.array([w * t, iz[0], q * t])
    ixx = np.outer(ix, ix) / t          # the products of the two constants and their cross terms
    ixx[1, 1] = izz[0, 0]
    return x, energies(quad, ix, ixx, t)


@pytest.mark.parametrize("R", [1e3, 1e7, 1e9])
def test_triangular_stiff_mode_in_closed_form(R):
    """Samples up to ``|lambda| t ~ 1e8`` in one stretch of a mode whose eigenvalues are
    exact (the eigen path of states, energies and statistics): the closed form's accuracy."""
    A, b, quad = _decay_mode(R)
    mode = affine_mode((False,), A, b, [], quad)
    m = quad[0].shape[0]
    system = HybridSystem(n_states=3 + m, n_dynamic=3, controlled=[False], mode={(False,): mode})
    x0 = np.array([W0, 2e-3, 50.0])
    lam = -A[1, 1]
    te = np.sort(np.concatenate([np.geomspace(10.0 / lam, 1e8 / lam, 12), [2e-3]]))
    res = simulate_hybrid(system, (0.0, te[-1]), np.concatenate([x0, np.zeros(m)]),
                          engine="exact", t_eval=te)
    assert res.success, res.message
    assert np.all(res.x[0] == W0) and np.all(res.x[2] == x0[2])
    for k, t in enumerate(te):
        x_cf, E_cf = _decay_closed_form(R, x0, t)
        assert np.allclose(res.x[3:, k], E_cf, rtol=1e-13, atol=1e-15 * np.abs(E_cf).max()), t
        assert abs(res.x[1, k] - x_cf[1]) <= 1e-15 * x0[1] + 1e-13 * abs(x_cf[1])
