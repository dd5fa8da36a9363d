"""Steady states and regeneration (Tucker & Fite 2010, eqs. 11-20) derived from the graph.

References: the paper's forms as EQUATIONS.md writes them, typed here; Lagrange's equations
of the full knee (tests/reference/knee.py); closed forms of the efficiency peak and of the
angle of maximum damping solved here by hand.
"""
import json
import os

import numpy as np
import pytest
import sympy as sp

from bondgraph import derive, load
from bondgraph.analysis import AnalysisError, steady_state
from tests.helpers import run_cli, nocol
from bondgraph.examples import TABLE_I
from bondgraph.regen import regeneration
from tests.reference import knee as ref

HERE = os.path.dirname(__file__)
MODELS = os.path.join(HERE, "..", "models")
R = {n: sp.Symbol(n, real=True) for n in ("Rm", "beq", "keq", "omega", "V", "gamma")}


def zero(expr):
    return sp.simplify(expr) == 0


def paper(name):
    """The paper's eqs. 15, 17, 18 and 20 in the reduced knee's symbols (EQUATIONS.md)."""
    Rm, beq, keq, w, V, g = (R[k] for k in ("Rm", "beq", "keq", "omega", "V", "gamma"))
    return {
        "eq15": (beq + keq**2 / Rm) * w - keq / Rm * V,
        "eq17": (V - keq * w) / Rm,
        "eq18": (keq * w * V - V**2) / ((Rm * beq + keq**2) * w**2 - keq * w * V),
        "eq20": g * (1 - g) * keq**2 / (Rm * beq + g * keq**2),
    }[name]


@pytest.fixture(scope="module")
def reduced():
    return derive(load(os.path.join(MODELS, "knee_reduced.yaml")))


@pytest.fixture(scope="module")
def running(reduced):
    return steady_state(reduced, {"Jeq.f": R["omega"], "V.e": R["V"]})


def test_eq15_torque_at_constant_speed_and_current(running):
    assert zero(running["tau_ext.e"] - paper("eq15"))


def test_eq17_current(running):
    assert zero(running["Lm.f"] - paper("eq17"))


def test_steady_state_holds_every_rate_at_zero(reduced, running):
    rates = [running.substitute(r) for r in reduced.rhs]
    assert all(zero(r) for r in rates)


def test_eq18_efficiency_of_the_power_path(running):
    eta = running.efficiency(into="V", source="tau_ext")
    assert zero(eta - paper("eq18"))
    # P_mech = tau_ext omega (eq. 14'), P_elec = V i (eq. 16) delivered by the source
    assert zero(running.power("tau_ext") - paper("eq15") * R["omega"])
    assert zero(running.power("V") - R["V"] * paper("eq17"))


def test_eq20_from_eq18_with_eq19(running):
    eta = running.efficiency(into="V", source="tau_ext")
    g, keq, w = R["gamma"], R["keq"], R["omega"]
    assert zero(eta.subs(R["V"], (1 - g) * keq * w) - paper("eq20"))


def test_regeneration_bounds_and_efficiency(reduced):
    r = regeneration(reduced, port="V", drive="tau_ext")
    beq, keq, Rm, w = R["beq"], R["keq"], R["Rm"], R["omega"]
    assert (r.port, r.drive) == ("V", "tau_ext")
    assert zero(r.damping_open - beq)                       # eq. 11
    assert zero(r.damping_short - (beq + keq**2 / Rm))      # eqs. 13-14
    assert zero(r.torque_short - (beq + keq**2 / Rm) * w)
    assert zero(r.port_open_effort - keq * w)               # leads open: V = keq omega
    assert zero(r.efficiency_gamma - paper("eq20"))
    # d eta/d gamma = 0 by hand: a - 2 a g - k^2 g^2 = 0 with a = Rm beq
    a = Rm * beq
    star = (sp.sqrt(a * (a + keq**2)) - a) / keq**2
    vals = {Rm: 1.6, beq: 2.48, keq: 9.3}
    assert any(abs(float((root - star).subs(vals))) < 1e-12 for root in r.gamma_peak)


def test_leads_open_current_is_zero_and_torque_is_beq_omega(reduced):
    ss = steady_state(reduced, {"Jeq.f": R["omega"], "Lm.f": 0})
    assert zero(ss["tau_ext.e"] - R["beq"] * R["omega"])
    assert zero(ss["V.e"] - R["keq"] * R["omega"])


def test_unknown_signal_is_an_error(reduced):
    with pytest.raises(AnalysisError, match="no signal 'Lm.x'"):
        steady_state(reduced, {"Lm.x": 1.0})


def test_inconsistent_conditions_are_an_error(reduced):
    # current and speed both given, and V and tau_ext too: over-determined
    with pytest.raises(AnalysisError):
        steady_state(reduced, {"Jeq.f": 1.0, "Lm.f": 1.0, "V.e": 0.0, "tau_ext.e": 0.0})


def test_full_knee_at_constant_knee_speed_against_lagrange():
    """knee_full at constant knee speed: the reduced eq. 15 plus the inertial term
    1/2 Jeq'(theta) omega^2 of the exact eq. 10 (the paper's eq. 15 drops it)."""
    spec = load(os.path.join(MODELS, "knee_full.yaml"))
    eqs = derive(spec)
    w, V = R["omega"], R["V"]
    ss = steady_state(eqs, {"tau_ext.f": w, "V.e": V}, constant=["Lm.f", "tau_ext.f"])
    s = ref.paper_symbols()
    didt, dwdt = ref.lagrange_full_knee(s)
    tau_ref, i_ref = sp.symbols("tau_ref i_ref")
    vals = {getattr(s, k): v for k, v in TABLE_I.items() if hasattr(s, k)}
    mine = {sp.Symbol(k, real=True): v for k, v in TABLE_I.items()}
    for theta, omega, volt in ((0.3, 2.0, 1.5), (0.852, -4.0, 0.0), (1.3, 5.0, -3.0)):
        point = {**vals, s.theta_k: theta, s.omega: omega, s.V: volt}
        sol = sp.solve([didt.subs(point).subs(s.i, i_ref),
                        dwdt.subs(point).subs({s.i: i_ref, s.tau_ext: tau_ref})],
                       [tau_ref, i_ref], dict=True)[0]
        here = {**mine, sp.Symbol("theta_k", real=True): theta, w: omega, V: volt}
        assert float(ss["tau_ext.e"].xreplace(here)) == pytest.approx(float(sol[tau_ref]),
                                                                      rel=1e-12, abs=1e-12)
        assert float(ss["Lm.f"].xreplace(here)) == pytest.approx(float(sol[i_ref]),
                                                                 rel=1e-12, abs=1e-12)
        # and the term the paper drops: 1/2 dJeq/dtheta omega^2
        Jeq = ref.paper_Jeq(s)
        extra = (sp.diff(Jeq, s.theta_k) * s.omega**2 / 2).subs(point)
        eq15 = (ref.paper_btot(s) * s.omega - ref.paper_keq(s) / s.Rm * s.V).subs(point)
        assert float(sol[tau_ref]) == pytest.approx(float(eq15 + extra), rel=1e-12)


# ---- bg regen, as a user runs it -----------------------------------------------------

def _regen(capsys, *argv):
    return run_cli(capsys, "regen", *argv)


def _btot(theta, p=TABLE_I):
    return ref.reduced_parameters_numeric(theta, p)["btot"]


def test_bg_regen_json_against_closed_forms(capsys):
    code, out, err = _regen(capsys, os.path.join(MODELS, "knee_reduced.yaml"), "--angle",
                       "theta_k", "--json")
    assert code == 0 and err == ""
    res = json.loads(out)
    p = ref.reduced_parameters_numeric(0.75)       # the model's own angle
    a, k2 = TABLE_I["Rm"] * p["beq"], p["keq"] ** 2
    g_star = (np.sqrt(a * (a + k2)) - a) / k2
    eta_star = g_star * (1 - g_star) * k2 / (a + g_star * k2)
    assert res["efficiency"]["peak"]["gamma"] == pytest.approx(g_star, rel=1e-12)
    assert res["efficiency"]["peak"]["eta"] == pytest.approx(eta_star, rel=1e-12)
    # friction lumped in bm: eta* does not depend on the Jacobian (the paper's claim)
    lo, hi = res["efficiency"]["peak_over_angles"]
    assert hi - lo < 1e-12
    # maximum damping: d btot/d theta = 0, by bisection on a centred difference here
    f = lambda th: (_btot(th + 1e-6) - _btot(th - 1e-6)) / 2e-6  # noqa: E731
    lo_t, hi_t = 0.5, 1.2
    for _ in range(60):
        mid = 0.5 * (lo_t + hi_t)
        lo_t, hi_t = (mid, hi_t) if f(mid) > 0 else (lo_t, mid)
    assert res["max_damping"]["angle"] == pytest.approx(lo_t, abs=1e-5)
    assert res["max_damping"]["damping_short"] == pytest.approx(_btot(lo_t), rel=1e-9)
    th = np.asarray(res["angles"])
    assert res["damping_short"] == pytest.approx(_btot(th).tolist(), rel=1e-12)
    assert res["damping_open"] == pytest.approx(ref.reduced_parameters_numeric(th)["beq"]
                                                .tolist(), rel=1e-12)
    W = np.asarray(res["speeds"])
    assert np.asarray(res["torque_short"]) == pytest.approx(np.outer(_btot(th), W), rel=1e-12)
    assert res["torque_range"][1] == pytest.approx(_btot(th).max() * W.max(), rel=1e-12)


@pytest.mark.parametrize("friction, depends", [("bl=20", False), ("bk=5", True)])
def test_bg_regen_eta_star_and_the_jacobian(capsys, friction, depends):
    """bm and bl sit before the linkage, as kt does: Rm beq/keq^2 = Rm (bm + kl^2 bl)/kt^2
    whatever k_theta is. Only friction after it (bk) makes eta* depend on the angle."""
    code, out, err = _regen(capsys, os.path.join(MODELS, "knee_reduced.yaml"), "--angle",
                       "theta_k", "--set", friction, "--json")
    assert code == 0
    lo, hi = json.loads(out)["efficiency"]["peak_over_angles"]
    assert (hi - lo > 1e-3) if depends else (hi - lo < 1e-12)


def test_bg_regen_text_and_full_model(capsys):
    code, out, err = _regen(capsys, os.path.join(MODELS, "knee_full.yaml"), "--angles",
                       "0.5:1.2:8", "--speeds", "0:6:4")
    assert code == 0 and err == ""
    assert "port V (electrical), drive tau_ext (mechanical)" in out
    assert "maximum damping at theta_k = 0.852" in out


@pytest.mark.parametrize("argv, needle", [
    (["knee_reduced.yaml", "--angle", "nope"], "element 'nope'"),
    (["knee_reduced.yaml", "--angles", "1:0:3"], "--angles '1:0:3'"),
    (["knee_reduced.yaml", "--speeds", "0:6"], "--speeds '0:6'"),
    (["knee_reduced.yaml", "--port", "Rm"], "'Rm' is not a source"),
    (["pwm_braking.yaml"], "no motor port"),
    (["knee_reduced.yaml", "--set", "Rm=nan"], "Rm"),
])
def test_bg_regen_bad_input_exits_2_with_the_file(capsys, argv, needle):
    code, out, err = _regen(capsys, os.path.join(MODELS, argv[0]), *argv[1:])
    assert code == 2
    assert needle in err and "Traceback" not in err
    if "--set" not in argv and "--angles" not in argv and "--speeds" not in argv:
        assert argv[0] in err


# ---- bg regen on models that are not the shipped ones (review findings) ----------------

BASE = """bondgraph: 1
name: m
parameters: {{Rm: 1.6, Lm: 3.29e-4, keq: 10.0, Jeq: 0.7, beq: {beq}, V: 0.0, tau_ext: 10.0{extra}}}
elements:
  V:       {{type: {port}, value: V}}
  coil:    {{type: "1"}}
  Rm:      {{type: R, value: Rm}}
  Lm:      {{type: I, value: Lm}}
  keq:     {{type: GY, modulus: keq}}
  knee:    {{type: "1"}}
  Jeq:     {{type: I, value: Jeq}}
  beq:     {{type: R, value: beq}}
  tau_ext: {{type: Se, value: tau_ext}}{more}
bonds: [V -> coil, coil -> Rm, coil -> Lm, {gy}, knee -> Jeq, knee -> beq, tau_ext -> knee{mb}]
"""


def _model(tmp_path, beq="2.0", extra="", port="Se", gy="coil -> keq, keq -> knee", more="",
           mb=""):
    path = tmp_path / "m.yaml"
    path.write_text(BASE.format(beq=beq, extra=extra, port=port, gy=gy, more=more, mb=mb))
    return str(path)


def _json_regen(capsys, path, *argv):
    code, out, err = _regen(capsys, path, "--port", "V", "--drive", "tau_ext", "--json", *argv)
    assert code == 0, err
    assert "NaN" not in out and "Infinity" not in out
    return json.loads(out)


def _base_peak(beq=2.0, Rm=1.6, keq=10.0):
    return ref.eq20_peak(Rm * beq / keq**2)


def test_bg_regen_without_units_asks_for_the_port_and_the_drive(capsys, tmp_path):
    code, out, err = _regen(capsys, _model(tmp_path))
    assert code == 2 and "name them (--port, --drive)" in err


@pytest.mark.parametrize("gy", ["coil -> keq, keq -> knee", "knee -> keq, keq -> coil"])
def test_bg_regen_does_not_depend_on_the_bond_directions(capsys, tmp_path, gy):
    res = _json_regen(capsys, _model(tmp_path, gy=gy))
    assert res["damping_open"] == pytest.approx([2.0], rel=1e-12)
    assert res["damping_short"] == pytest.approx([2.0 + 100.0 / 1.6], rel=1e-12)
    eta, g = _base_peak()
    assert res["efficiency"]["peak"]["eta"] == pytest.approx(eta, rel=1e-12)
    assert res["efficiency"]["peak"]["gamma"] == pytest.approx(g, rel=1e-12)


def test_bg_regen_units_tell_the_port_from_the_drive(capsys):
    """The shipped models give their sources' values in V and N m: no names needed, and
    the answer does not depend on which source comes first."""
    code, out, err = _regen(capsys, os.path.join(MODELS, "knee_reduced.yaml"), "--json")
    assert code == 0
    res = json.loads(out)
    assert (res["port"], res["drive"]) == ("V", "tau_ext")


@pytest.mark.parametrize("name", ["gamma", "omega"])
def test_bg_regen_parameters_named_like_its_own_variables(capsys, tmp_path, name):
    res = _json_regen(capsys, _model(tmp_path, beq=f"4*{name}", extra=f", {name}: 0.5"))
    eta, g = _base_peak(beq=2.0)
    assert res["efficiency"]["peak"]["eta"] == pytest.approx(eta, rel=1e-12)
    assert res["damping_open"] == pytest.approx([2.0], rel=1e-12)


def test_bg_regen_current_source_port(capsys, tmp_path):
    """An Sf on the leads: open is zero current (its input), shorted zero voltage."""
    res = _json_regen(capsys, _model(tmp_path, port="Sf"))
    assert res["damping_open"] == pytest.approx([2.0], rel=1e-12)
    assert res["damping_short"] == pytest.approx([2.0 + 100.0 / 1.6], rel=1e-12)
    eta, g = _base_peak()
    assert res["efficiency"]["peak"]["gamma"] == pytest.approx(g, rel=1e-12)


def test_bg_regen_speed_source_drive(capsys, tmp_path):
    """A dynamometer imposing the speed (an Sf drive), as pwm_braking.yaml's."""
    path = _model(tmp_path)
    with open(path) as fh:
        text = fh.read().replace("tau_ext: {type: Se", "tau_ext: {type: Sf")
    with open(path, "w") as fh:
        fh.write(text)
    res = _json_regen(capsys, path)
    assert res["damping_open"] == pytest.approx([2.0], rel=1e-12)
    assert res["damping_short"] == pytest.approx([2.0 + 100.0 / 1.6], rel=1e-12)
    eta, g = _base_peak()
    assert res["efficiency"]["peak"]["eta"] == pytest.approx(eta, rel=1e-12)


def test_bg_regen_holds_a_third_source_at_its_value(capsys, tmp_path):
    path = _model(tmp_path, extra=", g0: 5.0", more="\n  grav:    {type: Se, value: g0}",
                  mb=", grav -> knee")
    res = _json_regen(capsys, path, "--speeds", "0:6:4")
    w = np.asarray(res["speeds"])
    assert res["torque_open"][0] == pytest.approx((2.0 * w - 5.0).tolist(), rel=1e-12)
    assert res["efficiency"] is None          # a constant load: no quasi-static limit
    code, out, err = _regen(capsys, path, "--port", "V", "--drive", "tau_ext")
    assert code == 0 and "no quasi-static efficiency" in out


@pytest.mark.parametrize("setting, needle", [("Rm=0", "division by zero"),
                                             ("theta_k=2.21", "not finite"),
                                             ("Rm=-1", "negative"), ("bm=-1", "negative")])
def test_bg_regen_singular_or_active_values_exit_2(capsys, setting, needle):
    code, out, err = _regen(capsys, os.path.join(MODELS, "knee_reduced.yaml"), "--angle",
                       "theta_k", "--set", setting, "--json")
    assert code == 2 and needle in err and "Traceback" not in err
    assert out == ""


def test_bg_regen_error_names_the_elements_line_not_the_parameters(capsys):
    path = os.path.join(MODELS, "knee_reduced.yaml")
    lines = open(path).read().splitlines()
    element = next(i for i, s in enumerate(lines, 1) if s.lstrip().startswith("Rm:")
                   and "type: R" in s)
    code, out, err = _regen(capsys, path, "--drive", "Rm")
    assert code == 2 and f"knee_reduced.yaml:{element}: element 'Rm'" in nocol(err)


def test_bg_regen_full_knee_torques_against_lagrange(capsys):
    """knee_full at constant knee speed, as `bg regen --json` prints it: the leads open
    (i = 0) and shorted (V = 0) torques over the grid, with the inertial term 1/2 Jeq'
    omega^2 the paper's eq. 10 drops, against Lagrange's equations solved here."""
    code, out, err = _regen(capsys, os.path.join(MODELS, "knee_full.yaml"), "--angles",
                            "0.3:1.2:4", "--speeds=-6:6:3", "--json")
    assert code == 0, err
    res = json.loads(out)
    s = ref.paper_symbols()
    didt, dwdt = ref.lagrange_full_knee(s)
    tau, i = sp.symbols("tau_ref i_ref")
    vals = {getattr(s, k): v for k, v in TABLE_I.items() if hasattr(s, k)}
    for a, theta in enumerate(res["angles"]):
        for b, w in enumerate(res["speeds"]):
            point = {**vals, s.theta_k: theta, s.omega: w}
            t_open = sp.solve(dwdt.subs(point).subs({s.i: 0, s.tau_ext: tau}), tau)[0]
            short = sp.solve([didt.subs(point).subs({s.V: 0, s.i: i}),
                              dwdt.subs(point).subs({s.i: i, s.tau_ext: tau})], [tau, i],
                             dict=True)[0]
            assert res["torque_open"][a][b] == pytest.approx(float(t_open), rel=1e-10,
                                                             abs=1e-10)
            assert res["torque_short"][a][b] == pytest.approx(float(short[tau]), rel=1e-10,
                                                              abs=1e-10)
