"""Regressions from the problems a user met (issue 7), one section per item, as a user sees
them: ``bondgraph.simulate``, ``load``/``loads``, the ``Model`` DSL, ``compile_model`` and
the ``bg`` command line (exit 2: bad input named by file:line and element, no traceback;
exit 1: a failed run; 0: success).

Every expected value is independent of the code under test: closed forms written here,
hand derivations, numbers given in the issue (ngspice's), or a second route through the
result (e.g. a window mean against the change of a state over the window).
"""
import json
import math
import os
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest

import bondgraph
import bondgraph.compiler
from bondgraph import Compiler, JumpWarning, Model, ModelError, compile_model, load, loads, \
    simulate
from bondgraph.cli import main

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
MODELS = os.path.join(ROOT, "models")
PWM = os.path.join(MODELS, "pwm_braking.yaml")


# -- helpers -------------------------------------------------------------------------------
def cli(capsys, *argv):
    """``bg ARGV`` in this process: (exit code, stdout, stderr)."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:            # argparse's own usage errors
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def assert_bad_input(code, err, path, *names):
    """Exit 2, a message naming ``path:line`` and every name, no traceback."""
    assert code == 2, err
    assert "Traceback" not in err and "internal error" not in err, err
    assert re.search(re.escape(str(path)) + r":\d+", err), err
    for n in names:
        assert n in err, err


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def line_of(text, needle):
    """1-based line of the first line of ``text`` containing ``needle``."""
    return next(i for i, ln in enumerate(text.splitlines(), 1) if needle in ln)


def rc_model(name, E=1.0, R=1.0, C=1.0):
    m = Model(name); m.parameters(E=E, R=R, C=C)
    m.Se("E", "E"); m.R("R", "R"); m.C("C", "C"); m.junction1("j")
    m.bonds("E -> j", "j -> R", "j -> C")
    return m.spec()


RC_YAML = """bondgraph: 1
name: {name}
parameters: {{E: 2.0, R: 0.5, C: 0.4}}
elements:
  E: {{type: Se, value: E}}
  R: {{type: R, value: R}}
  C: {{type: C, value: C}}
  j: {{type: "1"}}
bonds: [E -> j, j -> R, j -> C]
"""


@pytest.fixture
def fresh_cli_cache(tmp_path, monkeypatch):
    """A fresh BONDGRAPH_CACHE for the ``bg`` command, and a fresh default compiler (no
    structure in memory), as for a new process. Returns a function that starts another
    'process' (an empty in-memory compiler on the same disk cache)."""
    root = tmp_path / "cache"
    root.mkdir(mode=0o700)
    monkeypatch.setenv("BONDGRAPH_CACHE", str(root))

    def new_process():
        monkeypatch.setattr(bondgraph.compiler, "_DEFAULT", [])
    new_process()
    new_process.root = str(root)
    return new_process


# == 1. window means are the true ones, whatever the output samples ==========================
ITEM1 = {"theta_k": 0.6, "omega_k": 1.025795, "C_uc": 10.0, "V_uc0": 5.0, "R_on": 0.01,
         "V_f": 0.7, "R_d": 0.025, "f_pwm": 100.0}
WIN1 = (0.05, 0.1)


@pytest.mark.parametrize("duty,true_mean", [(0.25, 4.4), (0.75, 6.4)])
def test_1_window_mean_is_true_and_independent_of_output_samples(capsys, duty, true_mean):
    """Old: mean['Lm.f'] read 5.39 A at both duties (trapezoids over sparse samples); the
    true means are about 4.4 A and 6.4 A (ngspice)."""
    spec = load(PWM)
    over = {**ITEM1, "duty": duty}
    runs = [simulate(spec, 0.1, overrides=over, window=WIN1, samples=s)
            for s in (11, 5001, "events")]
    runs.append(simulate(spec, 0.1, overrides=over, window=WIN1, dt=1e-3))
    ref = runs[0]
    assert all(r.success for r in runs)
    ws = ref.window_summary
    T = WIN1[1] - WIN1[0]
    # the ngspice numbers: a few % (ours is exact; 4.4 and 6.4 are rounded)
    assert ws.mean["Lm.f"] == pytest.approx(true_mean, rel=0.02)
    assert abs(ws.mean["Lm.f"] - 5.39) > 0.5           # the old, wrong value
    assert ws.min["Lm.f"] < ws.mean["Lm.f"] < ws.max["Lm.f"]
    # the same whatever the output samples, to 1e-12 relative
    for r in runs[1:]:
        for name in ("Lm.f", "Cuc.p", "Cuc.f", "Lm.e", "Rm.p", "Ron1.p", "Rd3.p"):
            assert r.window_summary.mean[name] == pytest.approx(ws.mean[name], rel=1e-12,
                                                                abs=1e-15), name
        assert r.mean("Lm.f") == pytest.approx(ws.mean["Lm.f"], rel=1e-12)
    # two independent routes: mean power into Cuc = change of its stored energy / T
    # (ledger), and means of the storages' rates = change of their states / T
    assert ws.mean["Cuc.p"] * T == pytest.approx(ws.ledger.stored["Cuc"], rel=1e-9)
    start, end = ref.at(WIN1[0]), ref.final
    assert ws.mean["Cuc.f"] * T == pytest.approx(end["q_Cuc"] - start["q_Cuc"], rel=1e-9)
    p_scale = max(abs(end["p_Lm"]), abs(start["p_Lm"]))
    assert ws.mean["Lm.e"] * T == pytest.approx(end["p_Lm"] - start["p_Lm"], rel=1e-9,
                                                abs=1e-10 * p_scale)
    # the command line gives the same summary as the API
    argv = ["simulate", PWM, "--t-end", "0.1", "--json", "--window", "0.05:0.1",
            "--samples", "11"]
    for k, v in over.items():
        argv += ["--set", f"{k}={v!r}"]
    code, out, err = cli(capsys, *argv)
    assert code == 0, err
    doc = json.loads(out)
    assert doc["window"] == list(WIN1)
    for name in ("Lm.f", "Cuc.p", "Rm.p"):
        assert doc["mean"][name] == pytest.approx(ws.mean[name], rel=1e-12), name
    assert doc["energy"]["stored"]["Cuc"] == pytest.approx(ws.ledger.stored["Cuc"], rel=1e-12)


# == 2. mean power of every resistor times the window = its dissipated energy ================
@pytest.mark.parametrize("window", [None, (0.0123, 0.0177)], ids=["run", "interior"])
def test_2_resistor_mean_power_matches_ledger_at_20kHz(window):
    """Old: mean(Ron1.p) read 27.5 W where the ledger gave 8.4 W, Rd3.p 0.011 W vs 15.5 W."""
    spec = load(PWM)
    res = simulate(spec, 0.02, overrides={"f_pwm": 20000.0}, window=window, samples=11)
    assert res.success
    ws = res.window_summary
    T = ws.window[1] - ws.window[0]
    led = ws.ledger
    resistors = [e.name for e in spec.elements if e.type == "R"]
    assert set(resistors) == set(led.dissipated)
    scale = max(abs(v) for v in led.dissipated.values())
    for x in resistors:
        assert ws.mean[f"{x}.p"] * T == pytest.approx(led.dissipated[x], rel=1e-9,
                                                      abs=1e-14 * scale), x
    assert led.dissipated["Ron1"] > 0 and led.dissipated["Rd3"] > 0
    # power balance from the means alone (no ledger): source = resistors + storages
    storages = [e.name for e in spec.elements if e.type in ("C", "I")]
    total = sum(ws.mean[f"{x}.p"] for x in resistors) + \
        sum(ws.mean[f"{s}.p"] for s in storages)
    assert total == pytest.approx(ws.mean["omega_k.p"], rel=1e-9)
    # and the same through the re-run path for another window
    w2 = (0.004, 0.0093)
    led2 = res.ledger_over(w2)
    for x in ("Ron1", "Rd3", "Rm"):
        assert res.mean(f"{x}.p", w2) * (w2[1] - w2[0]) == pytest.approx(
            led2.dissipated[x], rel=1e-9), x


# == 3. a non-finite value is refused on a cold and on a warm cache ==========================
def test_3_non_finite_override_refused_cold_and_warm(capsys, fresh_cli_cache, tmp_path):
    """Old: --set V_f=nan exited 2 cold but 0 warm (efficiency 0); C_uc=nan printed NaN."""
    for name in ("V_f", "C_uc"):                                   # cold
        code, _, err = cli(capsys, "simulate", PWM, "--t-end", "0.001", "--json",
                           "--set", f"{name}=nan")
        assert_bad_input(code, err, PWM, name)
    fresh_cli_cache()
    code, _, err = cli(capsys, "simulate", PWM, "--t-end", "0.001", "--json")   # warms it
    assert code == 0, err
    assert any(os.listdir(os.path.join(fresh_cli_cache.root, d))
               for d in os.listdir(fresh_cli_cache.root))
    for name in ("V_f", "C_uc"):                                   # warm, same process
        code, out, err = cli(capsys, "simulate", PWM, "--t-end", "0.001", "--json",
                             "--set", f"{name}=nan")
        assert_bad_input(code, err, PWM, name)
        assert "NaN" not in out
    for name in ("V_f", "C_uc"):                                   # warm, a new process
        fresh_cli_cache()
        code, _, err = cli(capsys, "simulate", PWM, "--t-end", "0.001", "--json",
                           "--set", f"{name}=nan")
        assert_bad_input(code, err, PWM, name)
    env = {**os.environ, "BONDGRAPH_CACHE": fresh_cli_cache.root}
    proc = subprocess.run([sys.executable, "-m", "bondgraph", "simulate", PWM, "--t-end",
                           "0.001", "--json", "--set", "V_f=nan"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)
    assert_bad_input(proc.returncode, proc.stderr, PWM, "V_f")
    assert "NaN" not in proc.stdout
    # the API: the default compiler (warm in memory) and a compiler on the warm disk cache
    spec = load(PWM)
    for comp in (None, Compiler(cache_dir=fresh_cli_cache.root)):
        with pytest.raises(ModelError, match="V_f"):
            simulate(spec, 0.001, overrides={"V_f": float("nan")}, compiler=comp)
        with pytest.raises(ModelError, match="C_uc"):
            simulate(spec, 0.001, overrides={"C_uc": float("nan")}, compiler=comp)


# == 4. 't' is time, never a parameter; a sine source is a sine ==============================
T_CLASH = """bondgraph: 1
name: t_clash
parameters:
  V0: 1.0
  t: 2.0
  w: 3.0
  R: 1.0
  C: 1.0
elements:
  E: {type: Se, value: V0*sin(w*t)}
  R: {type: R, value: R}
  C: {type: C, value: C}
  j: {type: "1"}
bonds: [E -> j, j -> R, j -> C]
"""


def test_4_parameter_named_t_is_rejected(capsys, tmp_path):
    """Old: a parameter 't' was the symbol of time (the sine simulated as a constant)."""
    line = line_of(T_CLASH, "  t: 2.0")
    with pytest.raises(ModelError) as info:
        simulate(loads(T_CLASH, file="clash.yaml"), 1.0)
    assert f"clash.yaml:{line}" in str(info.value) and "'t'" in str(info.value)
    path = write(tmp_path, "clash.yaml", T_CLASH)
    for cmd in ("check", "simulate"):
        code, _, err = cli(capsys, cmd, path)
        assert_bad_input(code, err, path, "'t'")
        assert f"{path}:{line}" in err
    m = Model("t_dsl"); m.parameters(t=1.0, R=1.0)
    m.Se("E", "t"); m.R("R", "R"); m.bond("E", "R")
    with pytest.raises(ModelError, match="'t'"):
        simulate(m.spec(), 1.0)


@pytest.mark.parametrize("storage", ["C", "I"])
def test_4_sine_source_into_rc_and_rl_follows_closed_form(storage):
    V0, w, R, X = 2.0, 5.0, 0.5, 0.4
    m = Model(f"sine_r{storage.lower()}"); m.parameters(V0=V0, w=w, R=R, X=X)
    m.Se("E", "V0*sin(w*t)"); m.R("R", "R"); m.junction1("j")
    m.add("S", storage, value="X")
    m.bonds("E -> j", "j -> R", "j -> S")
    res = simulate(m.spec(), 2.0, samples=41)
    assert res.success
    t = res.t
    if storage == "C":          # v_C, from rest: tau = R C
        a = w * R * X
        want = V0 / (1 + a**2) * (np.sin(w*t) - a*np.cos(w*t) + a*np.exp(-t / (R*X)))
        got = res["S.e"]
    else:                       # i_L, from rest: tau = L / R
        z2 = R**2 + (w*X)**2
        want = V0 / z2 * (R*np.sin(w*t) - w*X*np.cos(w*t) + w*X*np.exp(-R*t / X))
        got = res["S.f"]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-7)
    assert np.ptp(got[t > 1.0]) > 0.1          # not a constant
    np.testing.assert_allclose(res["E.e"], V0 * np.sin(w * t), rtol=0, atol=1e-12)


# == 5. a source named like a parameter: its input is its own signal ==========================
def test_5_source_named_like_parameter_leaves_the_parameter_alone():
    """Se 'V' with value '2*V', and a resistor of value 'V': the resistor is V ohm, the
    source 2 V volts. Old: the resistor saw the source's value (2 V ohm)."""
    V, C = 3.0, 0.1
    m = Model("v_clash"); m.parameters(V=V, C=C)
    m.Se("V", "2*V"); m.R("R", "V"); m.C("C", "C"); m.junction1("j")
    m.bonds("V -> j", "j -> R", "j -> C")
    res = simulate(m.spec(), 1.0, samples=21)
    tau = V * C
    np.testing.assert_allclose(res["C.e"], 2*V * (1 - np.exp(-res.t / tau)), rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(res["V.e"], 2 * V, rtol=1e-15)
    # exact window mean of the current: C * (v(1) - v(0.2)) / 0.8
    w = (0.2, 1.0)
    want = C * 2*V * (np.exp(-w[0] / tau) - np.exp(-w[1] / tau)) / (w[1] - w[0])
    assert res.mean("R.f", w) == pytest.approx(want, rel=1e-10)


def test_5_sine_source_named_like_parameter():
    """Se 'V' = 'V*sin(w*t)' and R = 'V': an RC with amplitude V and R = V (constant)."""
    V, w, C = 0.5, 5.0, 0.4
    m = Model("v_clash_sine"); m.parameters(V=V, w=w, C=C)
    m.Se("V", "V*sin(w*t)"); m.R("R", "V"); m.C("C", "C"); m.junction1("j")
    m.bonds("V -> j", "j -> R", "j -> C")
    res = simulate(m.spec(), 2.0, samples=41)
    t, a = res.t, w * V * C
    want = V / (1 + a**2) * (np.sin(w*t) - a*np.cos(w*t) + a*np.exp(-t / (V*C)))
    np.testing.assert_allclose(res["C.e"], want, rtol=0, atol=1e-7)
    np.testing.assert_allclose(res["R.e"][1:] / res["R.f"][1:], V, rtol=1e-8)


# == 6. a window that starts at a state reset books that jump ================================
E6, R6, L6, F6, D6 = 1.0, 1.0, 1e-3, 1e3, 0.5


def rl_opening(name="rl_open_u"):
    m = Model(name); m.parameters(E=E6, R=R6, L=L6, f=F6, D=D6)
    m.Se("E", "E"); m.junction1("loop", switch="S"); m.R("R", "R"); m.I("L", "L")
    m.switch("S", "pwm", frequency="f", duty="D")
    m.bonds("E -> loop", "loop -> R", "loop -> L")
    return m.spec()


# hand derivation: every on-interval starts from i = 0 (the opening forced it to zero) and
# lasts D/f; i(s) = E/R (1 - exp(-s/tau)), tau = L/R
TAU6 = L6 / R6
I_OPEN = E6 / R6 * (1 - math.exp(-D6 / F6 / TAU6))        # current at each opening
JUMP = 0.5 * L6 * I_OPEN**2                                 # energy destroyed per opening
SUPPLY = E6**2 / R6 * (D6 / F6 - TAU6 * (1 - math.exp(-D6 / F6 / TAU6)))   # per on-interval
WIN6 = (0.0025, 0.007)       # starts at an opening (2.5 periods), ends at a closing


def _check_window6(led):
    openings = [(k + D6) / F6 for k in range(20) if WIN6[0] <= (k + D6) / F6 < WIN6[1]]
    assert len(openings) == 5                   # 2.5, 3.5, 4.5, 5.5, 6.5 ms
    assert sum(led.jumps.values()) == pytest.approx(len(openings) * JUMP, rel=1e-9)
    assert led.supplied["E"] == pytest.approx(4 * SUPPLY, rel=1e-9)   # 3, 4, 5, 6 ms on
    # at t0 the inductor still holds its energy (the jump at t0 is in the window); at t1
    # (a closing, after an off-interval) it holds none
    assert led.stored["L"] == pytest.approx(-JUMP, rel=1e-9)
    assert abs(led.residual) <= 1e-12 * led.scale


def test_6_window_starting_at_a_reset_books_the_jump():
    """Old: the jump at t0 was dropped from the window's ledger (residual 8 % of scale)."""
    with pytest.warns(JumpWarning):
        res = simulate(rl_opening(), 0.01, window=WIN6)
    _check_window6(res.window_summary.ledger)
    assert sum(1 for r in res.resets if WIN6[0] <= r.t < WIN6[1]) == 5


@pytest.mark.parametrize("samples", [2001, "events", 11])
def test_6_window_starting_at_a_reset_books_the_jump_after_the_run(samples):
    """The same window asked for after the run (``ledger_over``: a re-run from the last
    sample strictly before t0) must give the same ledger, whatever the samples were."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", JumpWarning)
        res = simulate(rl_opening(), 0.01, samples=samples)
    _check_window6(res.ledger_over(WIN6))


# == 7. a window outside the run is refused ===================================================
def test_7_window_outside_the_run_is_refused(capsys, tmp_path):
    """Old: a window starting before 0 was integrated backwards (time axis unsorted)."""
    spec = rc_model("rc_win")
    for w in ((-0.01, 0.01), (0.0, 2.0), (0.5, 0.5)):
        with pytest.raises(ModelError, match="window"):
            simulate(spec, 1.0, window=w)
    res = simulate(spec, 1.0, samples=3)
    with pytest.raises(ValueError):
        res.mean("C.e", (-0.01, 0.01))
    path = write(tmp_path, "rc.yaml", RC_YAML.format(name="rc_win_y"))
    for argv in (["--window=-0.01:0.01"], ["--window", "0:2"]):
        code, _, err = cli(capsys, "simulate", path, "--t-end", "1", "--json", *argv)
        assert code == 2 and "window" in err and "Traceback" not in err, err
    code, out, err = cli(capsys, "simulate", path, "--t-end", "1", "--json",
                         "--window", "-0.01:0.01")
    assert code == 2 and "Traceback" not in err and out == "", err


# == 8. an efficiency that names the wrong thing is an error =================================
EFF_YAML = RC_YAML + "efficiency: {{stored_in: {stored}, supplied_by: {source}}}\n"


@pytest.mark.parametrize("stored,source,bad", [("Cx", "E", "Cx"), ("C", "Ex", "Ex"),
                                               ("R", "E", "R"), ("C", "R", "R"),
                                               ("C", "C", "C")])
def test_8_efficiency_naming_the_wrong_element_is_an_error(capsys, tmp_path, stored, source,
                                                           bad):
    """Old: a typo reported an efficiency of 0.0 or None."""
    text = EFF_YAML.format(name="rc_eff", stored=stored, source=source)
    line = line_of(text, "efficiency:")
    with pytest.raises(ModelError) as info:
        simulate(loads(text, file="eff.yaml"), 0.3)
    assert f"eff.yaml:{line}" in str(info.value) and f"'{bad}'" in str(info.value)
    path = write(tmp_path, "eff.yaml", text)
    code, out, err = cli(capsys, "simulate", path, "--t-end", "0.3", "--json")
    assert_bad_input(code, err, path, f"'{bad}'")
    assert f"{path}:{line}" in err


def test_8_efficiency_typo_is_reported_by_check(capsys, tmp_path):
    """``bg check`` validates the model: it must not call a bad efficiency valid."""
    text = EFF_YAML.format(name="rc_eff_chk", stored="Cx", source="E")
    path = write(tmp_path, "eff.yaml", text)
    code, out, err = cli(capsys, "check", path)
    assert_bad_input(code, err, path, "'Cx'")


def test_8_correct_efficiency_is_the_closed_form():
    """RC charged from rest: stored/supplied = (1 - exp(-t/tau))/2."""
    text = EFF_YAML.format(name="rc_eff_ok", stored="C", source="E")
    res = simulate(loads(text, file="eff.yaml"), 0.3)
    tau = 0.5 * 0.4
    assert res.efficiency()["efficiency"] == pytest.approx((1 - math.exp(-0.3/tau)) / 2,
                                                           rel=1e-10)


# == 9. table switches: unsorted times refused, sorted ones followed ==========================
def table_rc(times, states, name="rc_table"):
    m = Model(name); m.parameters(E=2.0, R=0.5, C=0.4)
    m.Se("E", "E"); m.R("R", "R"); m.C("C", "C"); m.junction1("j", switch="S")
    m.switch("S", "table", times=times, states=states)
    m.bonds("E -> j", "j -> R", "j -> C")
    return m.spec()


TABLE_YAML = """bondgraph: 1
name: rc_table_y
parameters: {E: 2.0, R: 0.5, C: 0.4, t_on: 0.2, t_off: 0.5}
switches:
  S: {kind: table, times: [0, t_on, t_off], states: [0, 1, 0]}
elements:
  E: {type: Se, value: E}
  R: {type: R, value: R}
  C: {type: C, value: C}
  j: {type: "1", switch: S}
bonds: [E -> j, j -> R, j -> C]
"""


def charge(t, t_on, t_off, E=2.0, tau=0.2):
    """v_C of an RC whose loop is closed on [t_on, t_off) only (from rest)."""
    s = np.clip(t, t_on, t_off) - t_on
    return E * (1 - np.exp(-s / tau))


def test_9_unsorted_table_times_are_refused(capsys, tmp_path):
    """Old: unsorted table times lost an entry."""
    with pytest.raises(ModelError, match="'S'") as info:
        simulate(table_rc([0.0, 0.5, 0.2], [0, 1, 0], name="rc_table_bad"), 1.0)
    assert "sorted" in str(info.value)
    path = write(tmp_path, "table.yaml", TABLE_YAML)
    code, _, err = cli(capsys, "simulate", path, "--t-end", "1", "--json",
                       "--set", "t_on=0.7")
    assert_bad_input(code, err, path, "'S'", "sorted")
    assert f"{path}:{line_of(TABLE_YAML, '  S: {kind: table')}" in err


def test_9_sorted_table_closes_the_loop_at_the_given_times():
    res = simulate(table_rc([0.0, 0.2, 0.5], [0, 1, 0]), 1.0, samples=21)
    np.testing.assert_allclose(res["C.e"], charge(res.t, 0.2, 0.5), rtol=0, atol=1e-12)
    spec = loads(TABLE_YAML, file="table.yaml")
    res = simulate(spec, 1.0, overrides={"t_on": 0.3, "t_off": 0.45}, samples=21)
    np.testing.assert_allclose(res["C.e"], charge(res.t, 0.3, 0.45), rtol=0, atol=1e-12)
    assert res.final["C.e"] == pytest.approx(2.0 * (1 - math.exp(-0.15 / 0.2)), rel=1e-12)


# == 10. same structure, other numbers: the second spec's numbers ==========================
def rc_tau(E, R, C):
    m = Model("rc_same_structure"); m.parameters(E=E, R=R, C=C, tau="R*C")
    m.Se("E", "E"); m.R("R", "R"); m.C("C", "C"); m.junction1("j")
    m.bonds("E -> j", "j -> R", "j -> C")
    return m.spec()


def test_10_structure_caches_never_hand_out_another_specs_numbers():
    """Old: compile_model(b).equations had a's values; the parameter vector a's defaults."""
    a, b = rc_tau(1.0, 1.0, 1.0), rc_tau(2.0, 3.0, 0.5)
    c = a.with_parameters({"R": 4.0, "E": 5.0})
    ca = compile_model(a)
    assert ca.values()["R"] == 1.0
    for spec, (E, R, C) in ((b, (2.0, 3.0, 0.5)), (c, (5.0, 4.0, 1.0)), (a, (1.0, 1.0, 1.0))):
        cm = compile_model(spec)
        params = {p.name: p.value for p in cm.equations.parameters}
        assert (params["E"], params["R"], params["C"]) == (E, R, C)
        vals = cm.values()
        assert (vals["E"], vals["R"], vals["C"]) == (E, R, C)
        assert vals["tau"] == pytest.approx(R * C, rel=1e-15)
        res = simulate(spec, 1.0, samples=11)
        np.testing.assert_allclose(res["C.e"], E * (1 - np.exp(-res.t / (R * C))),
                                   rtol=0, atol=1e-12)
    assert compile_model(b).values({"C": 2.0})["tau"] == pytest.approx(6.0, rel=1e-15)


def test_10_cli_equations_show_the_set_values(capsys, tmp_path):
    path = write(tmp_path, "rc.yaml", RC_YAML.format(name="rc_eq_values"))
    code, out, err = cli(capsys, "equations", path, "--format", "json")
    assert code == 0, err
    assert json.loads(out)["parameters"]["R"]["value"] == 0.5
    code, out, err = cli(capsys, "equations", path, "--format", "json", "--set", "R=7")
    assert code == 0, err
    assert json.loads(out)["parameters"]["R"]["value"] == 7.0


# == 11. per-run mode counts ===============================================================
def test_11_mode_counts_are_per_run():
    """Old: n_modes_derived counted the whole process."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", JumpWarning)
        comp = Compiler(disk=False)
        first = simulate(rl_opening("rl_counts"), 0.01, compiler=comp)
        second = simulate(rl_opening("rl_counts"), 0.01, compiler=comp)
        on_only = simulate(rl_opening("rl_counts"), 0.01, overrides={"D": 1.0},
                           compiler=comp)
        # the default compiler (the disk cache may be warm from an earlier run)
        d1 = simulate(rl_opening("rl_counts_default"), 0.01)
        d2 = simulate(rl_opening("rl_counts_default"), 0.01)
    assert first.stats["n_modes"] == 2 and first.stats["n_modes_derived"] == 2
    assert second.stats["n_modes"] == 2 and second.stats["n_modes_derived"] == 0
    assert second.stats["n_modes_loaded"] == 0
    assert on_only.stats["n_modes"] == 1 and on_only.stats["n_modes_derived"] == 0
    assert d1.stats["n_modes_derived"] + d1.stats["n_modes_loaded"] == 2
    assert d2.stats["n_modes_derived"] == 0 and d2.stats["n_modes"] == 2


# == 12. decisions re-checked at the run's numbers ===========================================
def divider(name="divider_u"):
    """E -[R1]- node n -[R2 to ground]; n -[R3 + L]: an algebraic loop through R1, R2."""
    m = Model(name)
    m.parameters(E=10.0, R1=1.0, R2=2.0, R3=3.0, L=0.1)
    m.Se("E", "E"); m.junction1("a"); m.R("R1", "R1", allow_negative=True)
    m.junction0("n"); m.R("R2", "R2", allow_negative=True)
    m.junction1("b"); m.R("R3", "R3"); m.I("L", "L")
    m.bonds("E -> a", "a -> R1", "a -> n", "n -> R2", "n -> b", "b -> R3", "b -> L")
    return m.spec()


@pytest.mark.parametrize("over,names", [({"R2": -1.0}, ("R1", "R2")),
                                        ({"R1": -2.0, "R2": 2.0}, ("R1", "R2")),
                                        ({"R1": 0.0}, ("R1",)), ({"L": 0.0}, ("L",))])
def test_12_singular_loop_or_zero_divisor_is_refused(over, names):
    """R1 + R2 = 0 makes the loop singular (the Thevenin divider divides by it); R1 = 0
    and L = 0 are divisors of the causality. Old: judged at a generic point, inf/NaN."""
    with pytest.raises(ModelError) as info:
        simulate(divider(), 0.5, overrides=over)
    for n in names:
        assert n in str(info.value)


def test_12_loop_at_regular_values_follows_thevenin():
    """R3 = 0 is fine: i_L = Eth/Rth (1 - exp(-Rth t / L)), Eth = E R2/(R1+R2),
    Rth = R1 R2/(R1+R2)."""
    res = simulate(divider(), 0.5, overrides={"R3": 0.0}, samples=11)
    E, R1, R2, L = 10.0, 1.0, 2.0, 0.1
    eth, rth = E * R2 / (R1 + R2), R1 * R2 / (R1 + R2)
    np.testing.assert_allclose(res["L.f"], eth / rth * (1 - np.exp(-rth * res.t / L)),
                               rtol=1e-10, atol=1e-12)


def test_12_cli_zero_resistance_is_bad_input(capsys, tmp_path):
    path = write(tmp_path, "rc.yaml", RC_YAML.format(name="rc_zero_r"))
    code, out, err = cli(capsys, "simulate", path, "--t-end", "1", "--json", "--set", "R=0")
    assert_bad_input(code, err, path, "element 'R'")
    assert out == ""


# == 13. no silent NaN =====================================================================
RL_UNSTABLE = """bondgraph: 1
name: rl_unstable
parameters: {E: 1.0, R: -1.0e6, L: 1.0}
elements:
  E: {type: Se, value: E}
  R: {type: R, value: R, allow_negative: true}   # an active element, on purpose
  L: {type: I, value: L}
  j: {type: "1"}
bonds: [E -> j, j -> R, j -> L]
"""


@pytest.mark.parametrize("solver", ["auto", "stiff"])
def test_13_overflowing_run_reports_failure(solver):
    """A negative resistance of 1e6 ohm across 1 H: the current grows as exp(1e6 t) and
    overflows long before t = 1. Old: silent NaN/inf in the results."""
    res = simulate(loads(RL_UNSTABLE, file="rl.yaml"), 1.0, solver=solver)
    assert res.success is False
    assert "non-finite" in res.message
    assert re.search(r"t\s*=\s*[-+0-9.e]+", res.message) and "mode" in res.message


def test_13_overflowing_run_exits_1(capsys, tmp_path):
    path = write(tmp_path, "rl.yaml", RL_UNSTABLE)
    code, out, err = cli(capsys, "simulate", path, "--t-end", "1", "--json")
    assert code == 1
    assert "non-finite" in err and "Traceback" not in err
    assert json.loads(out)["success"] is False


# == the disk cache is trusted only when private =============================================
def _make_foreign(path, monkeypatch):
    """Make ``path`` owned by someone else (chown as root, else as stat reports it)."""
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        os.chown(path, 65534, 65534)
        return
    real, target = os.stat, os.path.realpath(path)

    def fake(p, *a, **k):
        st = real(p, *a, **k)
        if not isinstance(p, int) and os.path.realpath(p) == target:
            vals = list(st[:10]); vals[4] = st.st_uid + 1
            return os.stat_result(vals)
        return st
    monkeypatch.setattr(os, "stat", fake)


def _cache_run(root):
    res = simulate(rc_model("rc_cache_trust"), 1.0, compiler=Compiler(cache_dir=root),
                   samples=3)
    assert res.final["C.e"] == pytest.approx(1 - math.exp(-1.0), rel=1e-12)
    return res


@pytest.mark.parametrize("case", ["private", "folder-0777", "files-0666", "folder-foreign",
                                  "root-0777", "root-foreign"])
def test_disk_cache_not_trusted_unless_private(tmp_path, monkeypatch, case):
    root = tmp_path / "cache"
    root.mkdir(mode=0o700)
    first = _cache_run(str(root))
    assert first.stats["n_modes_derived"] == 1
    folders = [os.path.join(root, d) for d in os.listdir(root)]
    assert folders
    files = [os.path.join(d, f) for d in folders for f in os.listdir(d)]
    if case == "folder-0777":
        for d in folders:
            os.chmod(d, 0o777)
    elif case == "files-0666":
        for f in files:
            os.chmod(f, 0o666)
    elif case == "folder-foreign":
        for d in folders:
            _make_foreign(d, monkeypatch)
    elif case == "root-0777":
        os.chmod(root, 0o777)
    elif case == "root-foreign":
        _make_foreign(str(root), monkeypatch)
    second = _cache_run(str(root))
    from_cache = [m["from_cache"] for m in second.stats["modes"]]
    if case == "private":                    # the control: a private cache is used
        assert second.stats["n_modes_derived"] == 0 and from_cache == [True]
    else:
        assert second.stats["n_modes_derived"] > 0, case
        assert not any(from_cache), case
