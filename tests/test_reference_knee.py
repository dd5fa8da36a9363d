"""Tests of the independent knee references in ``tests/reference/knee.py``.

The references are checked against yet other independent facts: finite
differences of the geometry, a from-scratch Lagrange derivation, the paper's
own algebra between eqs. 9-20, first-principles power balances, closed-form
ODE solutions and ``solve_ivp``.  Run with ``-s`` to see the printed numbers.
"""

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from tests.reference import knee as K

P = K.TABLE_I
ANGLES = np.linspace(0.0, 1.5, 16)


@pytest.fixture(scope="module")
def s():
    return K.paper_symbols()


@pytest.fixture(scope="module")
def table_subs(s):
    return {getattr(s, k): v for k, v in P.items()}


@pytest.fixture(scope="module")
def lagrange(s):
    return K.lagrange_full_knee(s)


# --------------------------------------------------------------------------
# kinematics and reduced parameters
# --------------------------------------------------------------------------

def test_k_theta_eq5_matches_finite_difference_of_geometry():
    geo = (P["L1"], P["L2"], P["alpha_o"])
    k5 = K.k_theta_numeric(ANGLES, *geo)
    kfd = K.k_theta_fd(ANGLES, *geo)
    assert k5.shape == ANGLES.shape
    assert np.all(k5 > 0)
    np.testing.assert_allclose(k5, kfd, rtol=1e-7)


def test_k_theta_scalar_input():
    geo = (P["L1"], P["L2"], P["alpha_o"])
    assert np.ndim(K.k_theta_numeric(0.3, *geo)) == 0
    assert K.k_theta_numeric(0.3, *geo) == pytest.approx(
        float(K.k_theta_fd(0.3, *geo)), rel=1e-7)


def test_symbol_names_and_assumptions(s):
    names = ("L1 L2 alpha_o kt kl Lm Rm Jm ml Jk bm bl bk "
             "theta_k omega i V tau_ext").split()
    assert set(vars(s)) == set(names)
    for n in names:
        assert getattr(s, n).name == n
        assert getattr(s, n).is_real
    assert s.Rm.is_positive and s.kl.is_positive and s.Jm.is_positive
    assert s.bl.is_nonnegative and s.bl.is_positive is None
    assert s.omega.is_positive is None
    assert K.paper_symbols().Rm is s.Rm          # sympy caches symbols


def test_sympy_expressions_match_numeric_reduced_parameters(s, table_subs):
    fns = {"k_theta": K.paper_k_theta, "Jeq": K.paper_Jeq,
           "beq": K.paper_beq, "keq": K.paper_keq, "btot": K.paper_btot}
    num = K.reduced_parameters_numeric(ANGLES)
    for key, fn in fns.items():
        f = sp.lambdify(s.theta_k, fn(s).subs(table_subs), "numpy")
        np.testing.assert_allclose(f(ANGLES), num[key], rtol=1e-12,
                                   err_msg=key)


def test_reduced_parameters_hand_values_at_full_extension():
    # independent arithmetic at theta_k = 0 (alpha = alpha_o)
    a = P["alpha_o"]
    x = np.sqrt(P["L1"]**2 + P["L2"]**2 - 2*P["L1"]*P["L2"]*np.cos(a))
    kth = x / (P["L1"] * P["L2"] * np.sin(a))
    r = K.reduced_parameters_numeric(0.0)
    assert r["k_theta"] == pytest.approx(kth, rel=1e-14)
    assert r["keq"] == pytest.approx(P["kt"] / (P["kl"] * kth), rel=1e-14)
    # bl = bk = 0: beq is motor friction reflected through both transmissions
    assert r["beq"] == pytest.approx(P["bm"] * (1 / (P["kl"] * kth))**2)
    # the ratio Rm beq / keq^2 is Jacobian-free (paper, Section V)
    rr = K.reduced_parameters_numeric(ANGLES)
    np.testing.assert_allclose(P["Rm"] * rr["beq"] / rr["keq"]**2,
                               P["Rm"] * P["bm"] / P["kt"]**2, rtol=1e-12)


# --------------------------------------------------------------------------
# paper's internal algebra (eqs. 9-14)
# --------------------------------------------------------------------------

def test_eq11_is_eq10_with_open_leads(s):
    d = K.paper_eq10_domegadt(s).subs(s.i, 0) - K.paper_eq11_domegadt(s)
    assert sp.simplify(d) == 0


def test_eq12_is_steady_state_of_eq9_with_shorted_leads(s):
    i_ss = sp.solve(K.paper_eq9_didt(s).subs(s.V, 0), s.i)
    assert len(i_ss) == 1
    assert sp.simplify(i_ss[0] - K.paper_eq12_current(s)) == 0


def test_eq13_is_eq10_with_eq12(s):
    d = (K.paper_eq10_domegadt(s).subs(s.i, K.paper_eq12_current(s))
         - K.paper_eq13_domegadt(s))
    assert sp.simplify(d) == 0


# --------------------------------------------------------------------------
# Lagrange derivation of the full Fig. 2 model vs the paper
# --------------------------------------------------------------------------

def test_lagrange_current_equation_is_eq9_exactly(s, lagrange):
    didt, _ = lagrange
    assert sp.simplify(didt - K.paper_eq9_didt(s)) == 0


def test_lagrange_mechanical_equation_has_inertia_gradient_term(s, lagrange):
    _, dwdt = lagrange
    J = K.paper_Jeq(s)
    dJ = sp.diff(J, s.theta_k)
    expected = (s.tau_ext - K.paper_beq(s) * s.omega + K.paper_keq(s) * s.i
                - dJ * s.omega**2 / 2) / J
    assert sp.simplify(dwdt - expected) == 0
    # i.e. it differs from eq. 10 by exactly -Jeq'/(2 Jeq) omega^2 ...
    extra = dwdt - K.paper_eq10_domegadt(s)
    assert sp.simplify(extra + dJ * s.omega**2 / (2 * J)) == 0


def test_lagrange_open_and_shorted_inherit_same_term(s, lagrange):
    # eqs. 11 and 13 are eq. 10 specialised, so they miss the same term;
    # their damping coefficients (beq, btot of eqs. 7, 14) are exact.
    _, dwdt = lagrange
    J = K.paper_Jeq(s)
    term = sp.diff(J, s.theta_k) * s.omega**2 / (2 * J)
    d11 = dwdt.subs(s.i, 0) - K.paper_eq11_domegadt(s) + term
    d13 = (dwdt.subs(s.i, K.paper_eq12_current(s))
           - K.paper_eq13_domegadt(s) + term)
    assert sp.simplify(d11) == 0
    assert sp.simplify(d13) == 0


def test_lagrange_power_balance(s, lagrange):
    # d/dt(Jeq w^2/2 + Lm i^2/2) = tau w + V i - beq w^2 - Rm i^2
    didt, dwdt = lagrange
    J = K.paper_Jeq(s)
    dE = (J * s.omega * dwdt + sp.diff(J, s.theta_k) * s.omega**3 / 2
          + s.Lm * s.i * didt)
    supplied = (s.tau_ext * s.omega + s.V * s.i
                - K.paper_beq(s) * s.omega**2 - s.Rm * s.i**2)
    assert sp.simplify(dE - supplied) == 0


def test_lagrange_differs_from_eq10_numerically(s, lagrange, table_subs):
    _, dwdt = lagrange
    pt = {s.theta_k: 0.3, s.omega: 5.0, s.i: 1.0, s.tau_ext: 10.0}
    lag = float(dwdt.subs(table_subs).subs(pt))
    p10 = float(K.paper_eq10_domegadt(s).subs(table_subs).subs(pt))
    assert abs(lag - p10) > 1.0        # rad/s^2, not a rounding difference
    # and agrees with eq. 10 when omega = 0
    pt[s.omega] = 0.0
    assert float(dwdt.subs(table_subs).subs(pt)) == pytest.approx(
        float(K.paper_eq10_domegadt(s).subs(table_subs).subs(pt)), rel=1e-12)


def test_inertia_term_size_at_table_values(s, table_subs, capsys):
    dJ = sp.lambdify(s.theta_k,
                     sp.diff(K.paper_Jeq(s), s.theta_k).subs(table_subs))
    h, w = 1e-6, 5.0
    rows = []
    for th in np.linspace(0.0, 1.5, 7):
        r = K.reduced_parameters_numeric(th)
        fd = (K.reduced_parameters_numeric(th + h)["Jeq"]
              - K.reduced_parameters_numeric(th - h)["Jeq"]) / (2 * h)
        assert dJ(th) == pytest.approx(fd, rel=1e-6, abs=1e-9)
        c = 0.5 * dJ(th) * w**2
        rows.append((th, r["Jeq"], dJ(th), c, c / (r["beq"] * w),
                     c / (r["btot"] * w), c / r["Jeq"]))
    with capsys.disabled():
        print("\n theta  Jeq     dJeq    c=Jeq'w^2/2  c/(beq w) c/(btot w)"
              "  c/Jeq [rad/s^2]   (omega = 5 rad/s)")
        for row in rows:
            print(" %4.2f  %.4f %+.4f  %+8.3f     %+7.3f   %+8.4f   %+8.2f"
                  % row)
    # the gradient changes sign where Jeq peaks (mid range of motion)
    assert rows[0][2] > 0 > rows[-1][2]


# --------------------------------------------------------------------------
# regeneration efficiency (eqs. 15-20)
# --------------------------------------------------------------------------

def test_eq20_is_eq18_with_eq19_symbolically():
    g, w, keq, Rm, beq = sp.symbols("gamma w keq Rm beq", positive=True)
    V = (1 - g) * keq * w                                   # eq. 19
    eta18 = (keq * w * V - V**2) / ((Rm * beq + keq**2) * w**2 - keq * w * V)
    eta20 = g * (1 - g) * keq**2 / (Rm * beq + g * keq**2)
    assert sp.simplify(eta18 - eta20) == 0


def test_eq20_equals_eq18_numerically():
    r = K.reduced_parameters_numeric(0.7)
    g = np.linspace(0.01, 0.99, 50)
    w = 3.0
    V = (1 - g) * r["keq"] * w
    np.testing.assert_allclose(
        K.efficiency_eq18(V, w, r["keq"], P["Rm"], r["beq"]),
        K.efficiency_eq20(g, r["keq"], P["Rm"], r["beq"]), rtol=1e-12)


def test_eq18_from_power_balance():
    # steady state of eqs. 9-10: i = (V - keq w)/Rm, tau = beq w - keq i
    r = K.reduced_parameters_numeric(1.1)
    keq, beq, Rm, w = r["keq"], r["beq"], P["Rm"], 4.0
    V = np.linspace(0.1, 0.9, 9) * keq * w
    i = (V - keq * w) / Rm
    tau = beq * w - keq * i
    eta = -(V * i) / (tau * w)      # generated electrical / absorbed mech.
    np.testing.assert_allclose(K.efficiency_eq18(V, w, keq, Rm, beq), eta,
                               rtol=1e-12)


@pytest.mark.parametrize("theta", [0.0, 0.5, 0.85, 1.2, 1.5])
def test_eq20_at_table_values(theta, capsys):
    r = K.reduced_parameters_numeric(theta)
    args = (r["keq"], P["Rm"], r["beq"])
    assert K.efficiency_eq20(0.0, *args) == 0.0
    assert K.efficiency_eq20(1.0, *args) == 0.0
    grid = np.linspace(0.0, 1.0, 100001)
    eta = K.efficiency_eq20(grid, *args)
    g_grid, e_grid = grid[eta.argmax()], eta.max()
    opt = minimize_scalar(lambda g: -K.efficiency_eq20(g, *args),
                          bounds=(0.0, 1.0), method="bounded",
                          options={"xatol": 1e-12})
    g_cf, e_cf = K.efficiency_eq20_optimum(*args)
    assert opt.x == pytest.approx(g_cf, abs=1e-6)
    assert g_grid == pytest.approx(g_cf, abs=2e-5)
    assert e_grid == pytest.approx(e_cf, abs=1e-9)
    assert -opt.fun == pytest.approx(e_cf, rel=1e-12)
    assert e_cf == pytest.approx(1 - 2 * g_cf, rel=1e-12)  # eta* = 1-2gamma*
    # Table I gives 72.0 % at gamma = 0.140, not the paper's 76 % at 0.12
    assert g_cf == pytest.approx(0.14013, abs=1e-5)
    assert e_cf == pytest.approx(0.71974, abs=1e-5)
    with capsys.disabled():
        print("\n theta=%.2f: eta max %.4f at gamma %.4f (grid %.4f); "
              "paper: 0.76 at 0.12" % (theta, e_cf, g_cf, g_grid))


def test_paper_fig8_point_lies_on_eq20_family():
    # eq. 20 depends only on r = Rm beq/keq^2 = Rm bm/kt^2 (bl = bk = 0).
    # The paper's (0.12, 0.76) satisfies eta* = 1 - 2 gamma*, and needs
    # r = gamma^2/(1 - 2 gamma) = 0.0189; Table I gives r = 0.0273.
    g = 0.12
    r_paper = g**2 / (1 - 2 * g)
    gp, ep = K.efficiency_eq20_optimum(1.0, r_paper, 1.0)
    assert gp == pytest.approx(0.12, rel=1e-12)
    assert ep == pytest.approx(0.76, rel=1e-12)
    r_table = P["Rm"] * P["bm"] / P["kt"]**2
    assert r_table == pytest.approx(0.027282, rel=1e-4)
    assert r_table / r_paper == pytest.approx(1.44, abs=0.01)


# --------------------------------------------------------------------------
# affine_solution
# --------------------------------------------------------------------------

def test_affine_solution_scalar_closed_form():
    a, b, x0 = -3.0, 2.0, 0.5
    t = np.linspace(0, 2, 21)
    exact = (x0 + b / a) * np.exp(a * t) - b / a
    out = K.affine_solution(a, [b], [x0], t)
    assert out.shape == (21, 1)
    np.testing.assert_allclose(out[:, 0], exact, rtol=1e-12, atol=1e-14)
    # singular scalar A = 0: pure ramp
    np.testing.assert_allclose(K.affine_solution(0.0, [b], [x0], t)[:, 0],
                               x0 + b * t, rtol=1e-13)


def test_affine_solution_double_integrator():
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    g, x0, v0 = -9.81, 1.0, 2.0
    t = np.linspace(0, 3, 13)
    out = K.affine_solution(A, [0.0, g], [x0, v0], t)
    np.testing.assert_allclose(out[:, 0], x0 + v0 * t + g * t**2 / 2,
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out[:, 1], v0 + g * t, rtol=1e-12, atol=1e-12)
    one = K.affine_solution(A, [0.0, g], [x0, v0], 1.5)
    assert one.shape == (2,)
    np.testing.assert_allclose(one, out[6], rtol=1e-13)


def test_affine_solution_knee_shorted_vs_solve_ivp():
    # frozen-angle reduced knee, V = 0, constant tau_ext
    r = K.reduced_parameters_numeric(0.6)
    A = np.array([[-P["Rm"] / P["Lm"], -r["keq"] / P["Lm"]],
                  [r["keq"] / r["Jeq"], -r["beq"] / r["Jeq"]]])
    b = np.array([0.0, 20.0 / r["Jeq"]])
    t = np.linspace(0, 0.05, 11)
    ref = solve_ivp(lambda _, x: A @ x + b, (0, 0.05), [0.0, 1.0],
                    t_eval=t, method="Radau", rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(K.affine_solution(A, b, [0.0, 1.0], t),
                               ref.y.T, rtol=1e-7, atol=1e-9)
