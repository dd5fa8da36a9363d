"""Continuous simulation against analytic and independent references, with energy balance."""
import os

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from bondgraph import Model, compile_model, load, simulate
from tests.reference import knee as ref

MODELS = os.path.join(os.path.dirname(__file__), "..", "models")
ENERGY_RTOL = 1e-8


def assert_energy_balance(res, rtol=ENERGY_RTOL):
    led = res.ledger
    assert led.scale > 0
    assert abs(led.residual) <= rtol * led.scale, led.as_dict()


ENGINES = [("exact", "Radau", 1e-12), ("stiff", "Radau", 1e-6), ("stiff", "BDF", 1e-6),
           ("stiff", "LSODA", 1e-5)]


def reduced_reference(theta, V, tau):
    """Eqs. 9-10 as a linear system in (i, omega), written independently of the compiler."""
    p = {**ref.TABLE_I, **ref.reduced_parameters_numeric(theta)}
    A = np.array([[-p["Rm"] / p["Lm"], -p["keq"] / p["Lm"]],
                  [p["keq"] / p["Jeq"], -p["beq"] / p["Jeq"]]])
    b = np.array([V / p["Lm"], tau / p["Jeq"]])
    return A, b, p


@pytest.mark.parametrize("solver,method,tol", ENGINES)
@pytest.mark.parametrize("theta", [0.2, 0.852, 1.4])
def test_reduced_knee_constant_inputs_matches_matrix_exponential(solver, method, tol, theta):
    V, tau, i0, w0 = 3.0, 12.0, 0.5, -1.0
    over = {"theta_k": theta, "V": V, "tau_ext": tau, "i0": i0, "omega0": w0}
    res = simulate(load(os.path.join(MODELS, "knee_reduced.yaml")), 0.5, overrides=over,
                   solver=solver, method=method, samples=201)
    assert res.stats["engine"] == solver
    A, b, p = reduced_reference(theta, V, tau)
    want = ref.affine_solution(A, b, np.array([i0, w0]), res.t)
    np.testing.assert_allclose(res["Lm.f"], want[:, 0], rtol=tol, atol=tol * 10)
    np.testing.assert_allclose(res["Jeq.f"], want[:, 1], rtol=tol, atol=tol)
    assert_energy_balance(res, 1e-12 if solver == "exact" else
                          1e-7 if method == "LSODA" else ENERGY_RTOL)


@pytest.mark.parametrize("solver,tol", [("exact", 1e-12), ("stiff", 1e-7)])
@pytest.mark.parametrize("window", [(0.0, 0.5), (0.0123, 0.3771)])
def test_reduced_knee_window_statistics_match_quadrature_of_the_closed_form(solver, tol,
                                                                              window):
    """mean, rms, min and max over a window, against scipy's adaptive quadrature of the
    exact solution (matrix exponential) and a dense search for its extremes."""
    from scipy.integrate import quad_vec
    V, tau, i0, w0, theta = 3.0, 12.0, 0.5, -1.0, 0.852
    over = {"theta_k": theta, "V": V, "tau_ext": tau, "i0": i0, "omega0": w0}
    res = simulate(load(os.path.join(MODELS, "knee_reduced.yaml")), 0.5, overrides=over,
                   solver=solver, samples=11, window=window)
    A, b, p = reduced_reference(theta, V, tau)

    def signals(t):
        i, w = ref.affine_solution(A, b, np.array([i0, w0]), float(t))
        return np.array([i, w, p["Rm"] * i * i, i * i, w * w, (p["Rm"] * i * i) ** 2])

    t0, t1 = window
    I, _ = quad_vec(signals, t0, t1, epsabs=1e-14, epsrel=1e-14)
    mean, sq = I[:3] / (t1 - t0), I[3:] / (t1 - t0)
    for k, name in enumerate(("Lm.f", "Jeq.f", "Rm.p")):
        assert res.mean(name) == pytest.approx(mean[k], rel=tol), name
        assert res.rms(name) == pytest.approx(np.sqrt(sq[k]), rel=tol), name
    grid = np.linspace(t0, t1, 20001)
    vals = np.array([signals(t)[:3] for t in grid]).T
    for k, name in enumerate(("Lm.f", "Jeq.f", "Rm.p")):
        span = vals[k].max() - vals[k].min()
        assert res.max(name) == pytest.approx(vals[k].max(), abs=1e-6 * span), name
        assert res.min(name) == pytest.approx(vals[k].min(), abs=1e-6 * span), name
        assert res.max(name) >= vals[k].max() - 1e-12 * span     # never below a true value
    assert_energy_balance(res, 1e-12 if solver == "exact" else ENERGY_RTOL)


def lagrange_rhs():
    """Independent reference ODE: Lagrange's equations of Fig. 2, lambdified."""
    s = ref.paper_symbols()
    didt, dwdt = ref.lagrange_full_knee(s)
    args = (s.theta_k, s.omega, s.i, s.V, s.tau_ext, *[getattr(s, k) for k in ref.TABLE_I])
    f = sp.lambdify(args, [s.omega, dwdt, didt], "numpy")
    return lambda t, y, V, tau, P: f(y[0], y[1], y[2], V, tau, *P)


@pytest.mark.parametrize("V,tau,theta0", [(0.0, 10.0, 0.3), (6.0, -4.0, 1.0)])
def test_full_knee_matches_independent_lagrange_integration(V, tau, theta0):
    over = {"V": V, "tau_ext": tau, "theta0": theta0}
    res = simulate(load(os.path.join(MODELS, "knee_full.yaml")), 0.4, overrides=over,
                   samples=81)
    f = lagrange_rhs()
    P = list(ref.TABLE_I.values())
    sol = solve_ivp(f, (0, 0.4), [theta0, 0.0, 0.0], args=(V, tau, P), method="Radau",
                    rtol=1e-11, atol=1e-13, t_eval=res.t)
    np.testing.assert_allclose(res["theta_k"], sol.y[0], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(res["Jk.f"], sol.y[1], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(res["Lm.f"], sol.y[2], rtol=1e-6, atol=1e-7)
    assert_energy_balance(res)


def test_full_knee_window_statistics_match_lagrange_quadrature():
    """The stiff engine's window statistics (Gauss-Legendre over each step's dense output)
    against Lagrange's equations integrated with extra quadrature states for the integrals
    of i, i^2 and Rm i^2 (an independent ODE at rtol 1e-11)."""
    V, tau, theta0 = 6.0, -4.0, 1.0
    window = (0.1234, 0.3877)
    res = simulate(load(os.path.join(MODELS, "knee_full.yaml")), 0.4,
                   overrides={"V": V, "tau_ext": tau, "theta0": theta0}, window=window,
                   samples=5)
    assert res.stats["engine"] == "stiff"
    f = lagrange_rhs()
    P = list(ref.TABLE_I.values())
    Rm = ref.TABLE_I["Rm"]

    def augmented(t, y):
        i = y[2]
        return list(f(t, y[:3], V, tau, P)) + [i, i * i, Rm * i * i]

    sol = solve_ivp(augmented, (0, 0.4), [theta0, 0, 0, 0, 0, 0], method="Radau",
                    rtol=1e-11, atol=1e-14, t_eval=window)
    I = np.diff(sol.y[3:], axis=1)[:, 0] / (window[1] - window[0])
    assert res.mean("Lm.f") == pytest.approx(I[0], rel=1e-6)
    assert res.rms("Lm.f") == pytest.approx(np.sqrt(I[1]), rel=1e-6)
    assert res.mean("Rm.p") == pytest.approx(I[2], rel=1e-6)
    assert res.summary()["quadrature_error"]["Lm.f"] < 1e-6 * abs(res.mean("Lm.f"))
    led = res.ledger_over(window)
    assert led.dissipated["Rm"] == pytest.approx(I[2] * (window[1] - window[0]), rel=1e-6)
    assert_energy_balance(res)


def test_nonlinear_elements_energy_balance_and_steady_state():
    """R with a tanh law charging a C with e = k q^3: q(inf) = (E/k)^(1/3)."""
    m = Model("nl"); m.parameters(E=2.0, R0=5.0, f0=0.5, k=2.0)
    m.Se("E", "E"); m.junction1("j"); m.R("R", law="e = R0*tanh(f/f0)")
    m.C("C", law="e = k*q^3")
    m.bonds("E -> j", "j -> R", "j -> C")
    res = simulate(m.spec(), 60.0)
    assert res["q_C"][-1] == pytest.approx((2.0 / 2.0) ** (1 / 3), rel=1e-6)
    assert_energy_balance(res)


def test_new_parameter_values_do_not_rederive():
    spec = load(os.path.join(MODELS, "knee_full.yaml"))
    first = compile_model(spec)
    again = compile_model(spec.with_parameters({"Rm": 2.0, "theta0": 1.0}))
    assert again.runtime is first.runtime
    assert again.compile_seconds == 0.0
    assert again.values()["Rm"] == 2.0 and first.values()["Rm"] == 1.6


def test_same_structure_other_numbers_uses_its_own_numbers():
    base = load(os.path.join(MODELS, "knee_reduced.yaml"))
    a = simulate(base.with_parameters({"V": 1.0}), 0.05)
    b = simulate(base.with_parameters({"V": 2.0}), 0.05)      # cache hit, other values
    c = simulate(base, 0.05, overrides={"V": 2.0})
    np.testing.assert_allclose(b["Lm.f"], c["Lm.f"], rtol=1e-12)
    assert not np.allclose(a["Lm.f"][-1], b["Lm.f"][-1])
    with pytest.raises(Exception, match="nope: no parameter"):
        simulate(base, 0.05, overrides={"nope": 1.0})
