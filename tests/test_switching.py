"""Switched models: PWM braking against ngspice, the analytic bounds, engines, jumps.

ngspice (Debian's package) simulates the same circuit with XSPICE ``sidiode`` ideal
diodes (V_f, R_d, 1e9 ohm off) and voltage-controlled switches; see
tests/reference/ngspice.py. What is compared is what a user reads: the summary's exact
window statistics (``res.summary()``, the same as ``bg simulate --json``), with no meter
added to the model. Tolerances: ngspice at the harness's step (at most T/200, D T/80,
tau/200) is accurate to ~2e-6 in window means and ~1.2e-5 in RMS values (measured against
closed forms, tests/test_ngspice_reference.py); the circuits differ in off-state leakage
(1e9 ohm per device there, on top of the same R_leak per terminal: ~1e-8 relative) and
ngspice's switches flip 0.6 ns after each ideal edge (the on-time is exact). Hence 1e-4
relative on means and RMS values, 1e-4 of the peak on extremes.
"""
import os

import numpy as np
import pytest

from bondgraph import JumpWarning, Model, compile_model, load, simulate
from tests.reference import knee as ref
from tests.reference.ngspice import run_braking
from tests.helpers import model_text

MODELS = os.path.join(os.path.dirname(__file__), "..", "models")
BRAKING = load(os.path.join(MODELS, "pwm_braking.yaml"))
TOL = 1e-4


def assert_balanced(res, window=None, tol=1e-9):
    led = res.ledger_over(window) if window else res.ledger
    assert abs(led.residual) <= tol * led.scale, led.as_dict()


FREQUENCIES = [100.0, 400.0, 1600.0, 6400.0, 25600.0]
DUTIES = [0.2, 0.5, 0.8]


@pytest.mark.parametrize("vuc", [12.0, 20.0], ids=["cap-below-emf", "cap-above-emf"])
@pytest.mark.parametrize("duty", DUTIES)
@pytest.mark.parametrize("f", FREQUENCIES)
def test_summary_means_and_rms_match_ngspice(f, duty, vuc):
    """The summary's mean, RMS, min and max over a window that starts and ends inside
    PWM intervals, against ngspice's waveforms over the same window."""
    omega = 1.5
    over = {"f_pwm": f, "duty": duty, "omega_k": omega, "V_uc0": vuc}
    T = 1.0 / f
    n_per = max(12, int(np.ceil(0.004 / T)))
    t_end = n_per * T
    window = (t_end - 6.37 * T, t_end - 0.41 * T)        # neither end on an edge
    res = simulate(BRAKING, t_end, overrides=over, window=window, samples=11)
    assert res.success, res.message
    doc = res.summary()
    p = compile_model(BRAKING).values(over)
    emf = p["keq"] * omega
    assert (emf > vuc + 2 * p["V_f"]) == (vuc == 12.0)      # both regimes covered
    ng = run_braking(emf=emf, f_pwm=f, duty=duty, V_uc0=vuc, t_end=t_end, window=window,
                     Rm=p["Rm"], Lm=p["Lm"], R_on=p["R_on"], V_f=p["V_f"], R_d=p["R_d"],
                     C_uc=p["C_uc"], R_leak=p["R_leak"])
    peak = max(abs(ng["max_current"]), abs(ng["min_current"]))
    assert doc["mean"]["Lm.f"] == pytest.approx(ng["mean_current"], rel=TOL, abs=1e-6 * peak)
    assert doc["rms"]["Lm.f"] == pytest.approx(ng["rms_current"], rel=TOL, abs=1e-6 * peak)
    assert doc["max"]["Lm.f"] == pytest.approx(ng["max_current"], abs=TOL * peak)
    assert doc["min"]["Lm.f"] == pytest.approx(ng["min_current"], abs=TOL * peak)
    assert doc["mean"]["Cuc.e"] == pytest.approx(ng["mean_v_uc"], rel=TOL)
    assert doc["rms"]["Cuc.e"] == pytest.approx(ng["rms_v_uc"], rel=TOL)
    scale = abs(ng["mean_power_emf"]) + 1e-6
    assert doc["mean"]["Cuc.p"] == pytest.approx(ng["mean_power_cap"], abs=TOL * scale)
    assert doc["mean"]["keq.p"] == pytest.approx(ng["mean_power_emf"], abs=TOL * scale)
    assert doc["mean"]["Rm.p"] == pytest.approx(ng["mean_power_rm"], abs=TOL * scale)
    # the ledger over the same window agrees with the statistics and balances
    dt = window[1] - window[0]
    assert doc["energy"]["stored"]["Cuc"] / dt == pytest.approx(doc["mean"]["Cuc.p"],
                                                                 rel=1e-9, abs=1e-9 * scale)
    assert abs(doc["energy"]["residual"]) <= 1e-9 * doc["energy"]["total_supplied"]
    assert_balanced(res)


def test_the_grid_covers_both_conduction_modes():
    """Continuous conduction with the capacitor below the back-EMF; discontinuous (the
    current falls to the leakage level, emf / 2 R_leak ~ 1e-6 A, every period) above it
    at low frequency or duty: both regimes are in the grid above."""
    regimes = set()
    for f, duty in ((100.0, 0.5), (1600.0, 0.2), (6400.0, 0.2), (25600.0, 0.5)):
        for vuc in (12.0, 20.0):
            res = simulate(BRAKING, 0.01, overrides={"f_pwm": f, "duty": duty,
                                                       "omega_k": 1.5, "V_uc0": vuc},
                           window=(0.005, 0.01), samples=11)
            dcm = res.min("Lm.f") < 1e-5
            assert not (dcm and vuc == 12.0)
            regimes.add(dcm)
            if dcm:
                assert res.stats["n_events_located"] > 0      # the diodes turn off
    assert regimes == {True, False}


@pytest.mark.parametrize("theta", [0.3, 0.852, 1.3])
def test_duty_one_is_shorted_leads_eq12_eq14(theta):
    """Always on: leads shorted through 2 R_on (each in parallel with R_leak).

    Closed form at steady state: i = keq w / (Rm + 2 R_par), damping beq + keq^2/(Rm + 2 R_par),
    which tends to eqs. 12 and 14 as R_on -> 0; V_f is raised so the body diodes stay off.
    """
    w = 0.5
    over = {"f_pwm": 1000.0, "duty": 1.0, "theta_k": theta, "omega_k": w, "R_on": 1e-6,
            "V_f": 50.0, "V_uc0": 0.0}
    res = simulate(BRAKING, 0.02, overrides=over)
    p = compile_model(BRAKING).values(over)
    want = ref.reduced_parameters_numeric(theta)
    r_par = 1 / (1 / p["R_on"] + 1 / p["R_leak"])
    r_loop = ref.TABLE_I["Rm"] + 2 * r_par
    led = res.ledger_over((0.01, 0.02))       # after the 0.2 ms electrical transient
    damping = led.supplied["omega_k"] / (0.01 * w * w)
    assert damping == pytest.approx(want["beq"] + want["keq"] ** 2 / r_loop, rel=1e-8)
    assert damping == pytest.approx(want["btot"], rel=1e-5)                   # eq. 14
    assert res["Lm.f"][-1] == pytest.approx(want["keq"] * w / r_loop, rel=1e-8)
    assert -res["Lm.f"][-1] == pytest.approx(-want["keq"] / ref.TABLE_I["Rm"] * w, rel=1e-5)
    assert res.success
    assert_balanced(res)


def open_leads_current(emf, Rm, R_leak, V_f, R_d):
    """DC current of the all-off bridge with terminal leakage (closed form, hand-derived).

    With symmetric leaks B sits at -emf/2; once that is below -V_f, Q2's body diode conducts
    and clamps B: emf - Rm i = R_leak i + V_f + R_d i_d, i = i_d + (V_f + R_d i_d)/R_leak.
    Otherwise the current closes through both leaks: i = emf / (Rm + 2 R_leak).
    """
    i = emf / (Rm + 2 * R_leak)
    if R_leak * i <= V_f:
        return i
    A = np.array([[Rm + R_leak, R_d], [1.0, -(1.0 + R_d / R_leak)]])
    i, i_d = np.linalg.solve(A, [emf - V_f, V_f / R_leak])
    assert i_d > 0
    return i


@pytest.mark.parametrize("theta", [0.3, 0.852, 1.3])
def test_duty_zero_is_open_leads_eq11(theta):
    """Always off, capacitor above the back-EMF: only the leakage path carries current.

    The damping is beq plus the leakage loss (closed form above): eq. 11 as R_leak -> oo.
    """
    w = 0.5
    over = {"f_pwm": 1000.0, "duty": 0.0, "theta_k": theta, "omega_k": w, "V_uc0": 20.0}
    res = simulate(BRAKING, 0.02, overrides=over)
    p = compile_model(BRAKING).values(over)
    want = ref.reduced_parameters_numeric(theta)
    emf = want["keq"] * w
    i = open_leads_current(emf, ref.TABLE_I["Rm"], p["R_leak"], p["V_f"], p["R_d"])
    damping = res.ledger_over((0.01, 0.02)).supplied["omega_k"] / (0.01 * w * w)
    assert damping == pytest.approx(want["beq"] + emf * i / w**2, rel=1e-9)
    assert damping == pytest.approx(want["beq"], rel=1e-5)                     # eq. 11
    assert res["Lm.f"][-1] == pytest.approx(i, rel=1e-6)
    assert res.success
    assert_balanced(res)


def test_exact_and_stiff_engines_agree():
    over = {"f_pwm": 1600.0, "duty": 0.1, "omega_k": 1.5, "V_uc0": 20.0}   # discontinuous
    t_end, w = 6 / 1600.0, (0.5 / 1600.0, 5.7 / 1600.0)
    a = simulate(BRAKING, t_end, overrides=over, window=w, solver="exact", samples=301)
    b = simulate(BRAKING, t_end, overrides=over, window=w, solver="stiff", samples=301)
    assert a.stats["engine"] == "exact" and b.stats["engine"] == "stiff"
    assert a.stats["n_events_located"] == b.stats["n_events_located"] > 0
    t = a.t[-1]
    assert b.t[-1] == t
    for name in ("p_Lm", "q_Cuc", "E[Rm]", "E[omega_k]"):
        np.testing.assert_allclose(b[name][-1], a[name][-1], rtol=1e-6,
                                   atol=1e-9 * abs(a[name]).max())
    # the window statistics: exact on one, quadrature over the dense output on the other
    for name in ("Lm.f", "Cuc.p", "Rm.p", "keq.p"):
        scale = max(abs(a.max(name)), abs(a.min(name)))
        for what in ("mean", "rms", "max", "min"):
            assert getattr(b, what)(name) == pytest.approx(getattr(a, what)(name),
                                                           abs=1e-5 * scale), (name, what)
    assert b.summary()["quadrature_error"]["Lm.f"] < 1e-6 * a.max("Lm.f")
    assert_balanced(a)
    assert_balanced(b)


def test_opening_a_loop_resets_the_inductor_and_books_the_energy():
    """A PWM switch opens an R-L loop: each opening destroys 1/2 L i^2 (hand-derived)."""
    E, R, L, f, D = 1.0, 1.0, 1e-3, 1e3, 0.5
    m = Model("rl-open"); m.parameters(E=E, R=R, L=L, f=f, D=D)
    m.Se("E", "E"); m.junction1("loop", switch="S"); m.R("R", "R"); m.I("L", "L")
    m.switch("S", "pwm", frequency="f", duty="D")
    m.bonds("E -> loop", "loop -> R", "loop -> L")
    with pytest.warns(JumpWarning, match="state jump"):
        res = simulate(m.spec(), 0.01)
    i_end = E / R * (1 - np.exp(-R / L * D / f))     # current at each opening, from rest
    lost = sum(res.ledger.jumps.values())
    assert lost == pytest.approx(10 * 0.5 * L * i_end**2, rel=1e-9)
    assert res.stats["n_resets"] == 10
    assert_balanced(res)


def test_mode_without_valid_causality_is_reported():
    """Two voltage sources that a switch connects in parallel: no valid causality."""
    m = Model("bad"); m.parameters(E1=1.0, E2=2.0, R=1.0, f=1e3)
    m.Se("E1", "E1"); m.Se("E2", "E2"); m.junction0("n", switch="S"); m.R("R", "R")
    m.switch("S", "pwm", frequency="f", duty=0.5)
    m.bonds("E1 -> n", "E2 -> n", "n -> R")
    from bondgraph import DerivationError
    with pytest.raises(DerivationError, match=r"mode \{S=on\} has no valid causality"):
        simulate(m.spec(), 0.01)


def test_swing_duty_one_follows_lagrange_with_shorted_leads():
    """pwm_swing.yaml at duty 1 (diodes held off by a large V_f): the nonlinear Fig. 2 knee
    under gravity with the leads shorted through 2 R_on || R_leak. Reference: Lagrange's
    equations (tests/reference/knee.py) with Rm -> Rm + 2 R_par, V = 0, tau = m g l cos(theta).
    """
    import sympy as sp
    from scipy.integrate import solve_ivp
    spec = load(os.path.join(MODELS, "pwm_swing.yaml"))
    over = {"duty": 1.0, "V_f": 500.0}
    res = simulate(spec, 0.15, overrides=over, solver="auto", samples=151)
    assert res.success and res.stats["engine"] == "stiff"     # the MTF makes it nonlinear
    p = compile_model(spec).values(over)
    s = ref.paper_symbols()
    didt, dwdt = ref.lagrange_full_knee(s)
    r_par = 1 / (1 / p["R_on"] + 1 / p["R_leak"])
    vals = {getattr(s, k): v for k, v in ref.TABLE_I.items()}
    vals.update({s.Rm: ref.TABLE_I["Rm"] + 2 * r_par, s.V: 0.0,
                 s.tau_ext: p["m_s"] * p["g"] * p["l_s"] * sp.cos(s.theta_k)})
    f = sp.lambdify((s.theta_k, s.omega, s.i), [s.omega, dwdt.subs(vals), didt.subs(vals)])
    sol = solve_ivp(lambda t, y: f(*y), (0, 0.15), [0.0, 0.0, 0.0], method="Radau",
                    rtol=1e-11, atol=1e-13, t_eval=res.t)
    np.testing.assert_allclose(res["theta_k"], sol.y[0], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(res["Jk.f"], sol.y[1], rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(-res["Lm.f"], sol.y[2], rtol=1e-5, atol=1e-7)   # i out of A
    assert_balanced(res)


def test_swing_braked_by_pwm_balances_energy():
    spec = load(os.path.join(MODELS, "pwm_swing.yaml"))
    res = simulate(spec, 0.01, solver="stiff", samples=101)
    assert res.success and res.stats["n_mode_switches"] >= 128
    assert res.ledger.supplied["gravity"] > 0 and res.ledger.stored["Cuc"] > 0
    assert_balanced(res)


@pytest.mark.parametrize("overrides", [{}, {"duty": 0.2}], ids=["defaults", "duty_0.2"])
def test_swing_runs_through_the_body_diode_threshold(capsys, overrides):
    """Past t = 0.0134 s (duty 0.2: 0.0127 s) the back-EMF reaches 2 V_f with every switch
    off: the leakage divider holds B at -V_f, DQ2 at its threshold. That is a tie, not an
    event (it stopped as chattering), and the mode changes it brings recompute the slaved
    storages Jm and ml, the same physics: no reset (BDF booked thousands)."""
    from tests.helpers import run_cli
    argv = ["simulate", os.path.join(MODELS, "pwm_swing.yaml"), "--t-end", "0.02", "--json",
            "--quiet"] + [f"--set={k}={v}" for k, v in overrides.items()]
    code, out, err = run_cli(capsys, *argv)
    assert code == 0, err
    import json
    summary = json.loads(out)
    assert summary["stats"]["n_resets"] == 0 and summary["stats"]["n_mode_switches"] > 200
    energy = summary["energy"]
    assert abs(energy["residual"]) <= 1e-8 * energy["total_supplied"], energy
    # the knee is swinging: the diode conducts, charge reaches the capacitor
    assert summary["final"]["Cuc.e"] > 12.0 and summary["max"]["DQ2.f"] > 0.0


def test_swing_through_the_threshold_on_bdf_books_no_resets():
    spec = load(os.path.join(MODELS, "pwm_swing.yaml"))
    bdf = simulate(spec, 0.016, method="BDF")
    radau = simulate(spec, 0.016)
    assert bdf.success and radau.success, (bdf.message, radau.message)
    assert bdf.stats["n_resets"] == 0 and radau.stats["n_resets"] == 0
    for name in ("theta_k", "Jk.f", "Cuc.e"):
        assert bdf.final[name] == pytest.approx(radau.final[name], rel=1e-6, abs=1e-12), name
    assert_balanced(radau, tol=1e-8)     # Radau at the default rtol 1e-9
    assert_balanced(bdf, tol=1e-5)          # BDF's ledger: see solvers/stiff.py


def test_floating_node_is_reported_with_a_hint(tmp_path):
    """Without the leakage resistors the motor terminals float when every switch is off."""
    src = model_text("pwm_braking")
    for line in ("  leakA:   {type: R, value: R_leak, at: A}\n",
                 "  leakB:   {type: R, value: R_leak, at: B}\n"):
        assert line in src
        src = src.replace(line, "")
    f = tmp_path / "noleak.yaml"
    f.write_text(src)
    from bondgraph import DerivationError
    with pytest.raises(DerivationError, match=r"has no valid causality.*may float in this mode"):
        simulate(load(str(f)), 0.01, overrides={"V_uc0": 30.0})
