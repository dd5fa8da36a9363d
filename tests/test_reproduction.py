"""The reproduction report's numbers (docs/reproduction.md, bondgraph.reproduction) against
independent computations: Table I arithmetic and closed forms written here
(tests/reference/knee.py), and ngspice on the same circuit. And the committed report is
what the code gives now."""
import importlib.util
import os

import numpy as np
import pytest

from bondgraph import reproduction as rp
from bondgraph.examples import TABLE_I
from tests.reference import knee as ref
from tests.reference.ngspice import run_braking

HERE = os.path.dirname(__file__)
ROOT = os.path.join(HERE, "..")
PWM = {"R_on": 0.05, "V_f": 0.7, "R_d": 0.01, "C_uc": 10.0, "R_leak": 1.0e7}  # the model file's


@pytest.fixture(scope="module")
def rows():
    return {r["quantity"]: r for r in rp.paper_constants()}


def _nut(theta):
    p = ref.reduced_parameters_numeric(theta)
    return p, p["k_theta"] ** 2


def test_time_constant_and_the_rm_that_would_give_the_papers(rows):
    r = rows["electrical time constant Lm/Rm"]
    assert r["model"] == pytest.approx(TABLE_I["Lm"] / TABLE_I["Rm"], rel=1e-14)
    assert r["paper"] == 0.3e-3
    assert f"Rm = {TABLE_I['Lm'] / 0.3e-3:.3g} ohm" in r["note"]


def test_fig5_torque_and_angle_of_maximum_damping(rows):
    theta = np.linspace(0.0, 1.5, 31)
    top = ref.reduced_parameters_numeric(theta)["btot"].max() * 6.0
    assert rows["Fig. 5 torque at 6 rad/s, shorted, maximum"]["model"] == pytest.approx(
        top, rel=1e-12)
    assert rows["Fig. 5 angle of maximum damping"]["model"] == pytest.approx(
        ref.max_damping_angle(), abs=1e-5)


def test_fig8_peak_and_the_rm_that_reproduces_it(rows):
    p = ref.reduced_parameters_numeric(0.75)
    eta, g = ref.eq20_peak(TABLE_I["Rm"] * p["beq"] / p["keq"] ** 2)
    assert rows["Fig. 8 peak efficiency eta*"]["model"] == pytest.approx(eta, rel=1e-12)
    assert rows["Fig. 8 gamma at the peak"]["model"] == pytest.approx(g, rel=1e-12)
    # the Rm the note names gives the paper's 76 % at gamma = 0.12
    note = rows["Fig. 8 peak efficiency eta*"]["note"]
    rm = float(note.split("Rm = ")[1].split(" ohm")[0])
    eta2, g2 = ref.eq20_peak(rm * p["beq"] / p["keq"] ** 2)
    assert eta2 == pytest.approx(0.76, abs=2e-3) and g2 == pytest.approx(0.12, abs=2e-3)


def _ngspice_damping(point, f, d):
    p, k2 = _nut(point["theta_k"])
    ng = run_braking(emf=p["keq"] * point["omega_k"], f_pwm=f, duty=d, V_uc0=point["V_uc0"],
                     t_end=rp.T_END, window=rp.WINDOW, **PWM)
    return k2 * (p["beq"] + p["keq"] * ng["mean_current"] / point["omega_k"]), ng, p


@pytest.mark.parametrize("f, duties", [(100.0, [0.0, 0.25, 0.75, 1.0]),
                                       (25600.0, [0.2, 0.5, 0.8])])
def test_fig7_damping_against_ngspice(f, duties):
    f7 = rp.fig7_damping([f], duties, method="run")        # ngspice runs the same window
    p, k2 = _nut(rp.FIG7["theta_k"])
    assert f7["b_open"] == pytest.approx(k2 * p["beq"], rel=1e-12)
    assert f7["b_short"] == pytest.approx(k2 * p["btot"], rel=1e-12)
    for d, b in zip(duties, f7["damping"][0]):
        ref_b, _, _ = _ngspice_damping(rp.FIG7, f, d)
        assert b == pytest.approx(ref_b, rel=1e-4), (f, d)
    if 0.0 in duties:
        # capacitor above the back-EMF: duty 0 is the open bound, but for the leakage: B
        # sits below ground, Q2's body diode conducts, and A leaks to ground through R_leak
        emf = p["keq"] * rp.FIG7["omega_k"]
        i = (emf - PWM["V_f"]) / (TABLE_I["Rm"] + PWM["R_d"] + PWM["R_leak"])
        b0 = k2 * (p["beq"] + p["keq"] * i / rp.FIG7["omega_k"])
        assert f7["damping"][0][0] == pytest.approx(b0, rel=1e-9)
        assert f7["damping"][0][0] == pytest.approx(f7["b_open"], rel=1e-5)


@pytest.mark.parametrize("V_uc0, duty", [(12.0, 0.0), (12.0, 0.5), (48.0, 0.15)])
def test_fig9_efficiency_against_ngspice(V_uc0, duty):
    point = {**rp.FIG9, "V_uc0": V_uc0}
    row = rp.fig9_efficiency([duty], point)["rows"][0]
    p, _ = _nut(point["theta_k"])
    w = point["omega_k"]
    ng = run_braking(emf=p["keq"] * w, f_pwm=point["f_pwm"], duty=duty, V_uc0=V_uc0,
                     t_end=rp.T_END, window=rp.WINDOW, **PWM)
    dt = rp.WINDOW[1] - rp.WINDOW[0]
    e_mech = ng["energy_emf"] + p["beq"] * w * w * dt
    e_cap = ng["mean_power_cap_vi"] * dt
    assert row["efficiency"] == pytest.approx(e_cap / e_mech, rel=2e-4)
    b = p["beq"] + p["keq"] * ng["mean_current"] / w
    assert row["gamma"] == pytest.approx((b - p["beq"]) / (p["btot"] - p["beq"]), rel=1e-4)
    # the ledger closes, and PWM braking stays below eq. 20 at the gamma it realises
    assert sum(row["shares"].values()) == pytest.approx(1.0, abs=1e-9)
    r = TABLE_I["Rm"] * p["beq"] / p["keq"] ** 2
    g = row["gamma"]
    assert row["efficiency"] < g * (1 - g) / (r + g)


def test_committed_report_is_what_the_code_gives():
    spec = importlib.util.spec_from_file_location(
        "make_report", os.path.join(ROOT, "scripts", "make_report.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    with open(os.path.join(ROOT, "docs", "reproduction.md"), encoding="utf-8") as fh:
        assert fh.read() == mod.build()
