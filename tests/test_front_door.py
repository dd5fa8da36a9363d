"""The front door (issue 9): parameter sanity, run budgets, signals and outputs.

Every case is run as a user would run it: through ``bg`` (exit status, one located
line on stderr, no traceback) or the public ``simulate``.
"""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from bondgraph import load, simulate
from bondgraph.errors import ModelError
from bondgraph.limits import BudgetError, Limits, predicted_intervals
from tests.helpers import run_cli

MODELS = os.path.join(os.path.dirname(__file__), "..", "models")
BRAKING = os.path.join(MODELS, "pwm_braking.yaml")
KNEE = os.path.join(MODELS, "knee_full.yaml")
SWING = os.path.join(MODELS, "pwm_swing.yaml")


@pytest.fixture
def bg(capsys):
    """``bg *argv`` in-process: (status, stdout, stderr), never a traceback."""
    def run(*argv):
        try:
            code, out, err = run_cli(capsys, *argv)
        except SystemExit as exc:          # argparse's own refusals
            code, err, out = exc.code, capsys.readouterr().err, ""
        assert "Traceback" not in err and "internal error" not in err, err
        return code, out, err
    return run


RL = """bondgraph: 1
name: rl
parameters: {E: 1.0, R: 2.0, L: 0.5, n: 2.0}
elements:
  S: {type: Se, value: E}
  j: {type: "1"}
  R: {type: R, value: R%s}
  L: {type: I, value: L}
bonds: [S -> j, j -> R, j -> L]
"""


# -- parameter sanity --------------------------------------------------------------------
@pytest.mark.parametrize("model, setting, element", [
    (KNEE, "Lm=-1e-3", "'Lm'"),          # hung for minutes before
    (KNEE, "Lm=0", "'Lm'"),
    (BRAKING, "Rm=-1", "'Rm'"),
    (BRAKING, "C_uc=0", "'Cuc'"),
    (BRAKING, "C_uc=-10", "'Cuc'"),
    (KNEE, "Jk=-0.15", "'Jk'"),
])
def test_storage_at_or_below_zero_and_negative_resistance_are_refused(bg, model, setting,
                                                                      element):
    code, _, err = bg("simulate", model, "--set", setting, "--t-end", "0.01")
    assert code == 2
    assert element in err and os.path.basename(model) in err


def test_a_transformer_modulus_of_zero_is_refused(bg, tmp_path):
    f = tmp_path / "tf.yaml"
    f.write_text("bondgraph: 1\nname: tf\nparameters: {E: 1.0, m: 0.0, R: 1.0}\n"
                 "elements:\n  S: {type: Se, value: E}\n  T: {type: TF, modulus: m}\n"
                 "  R: {type: R, value: R}\nbonds: [S -> T, T -> R]\n")
    code, _, err = bg("simulate", str(f))
    assert code == 2 and "'T'" in err and "tf.yaml:6" in err and "non-zero" in err


def test_an_active_element_may_opt_in_to_a_negative_value(tmp_path):
    # a negative resistance in series with a larger positive one: i = E/(R + Rn), exact
    f = tmp_path / "neg.yaml"
    f.write_text("bondgraph: 1\nname: neg\nparameters: {E: 1.0, R: 3.0, Rn: -1.0, L: 0.5}\n"
                 "elements:\n  S: {type: Se, value: E}\n  j: {type: '1'}\n"
                 "  R: {type: R, value: R}\n  N: {type: R, value: Rn, allow_negative: true}\n"
                 "  L: {type: I, value: L}\nbonds: [S -> j, j -> R, j -> N, j -> L]\n")
    res = simulate(load(f), 2.0)
    i_ref = 1.0 / 2.0 * (1.0 - np.exp(-2.0 / 0.5 * 2.0))
    assert res["L.f"][-1] == pytest.approx(i_ref, rel=1e-9)
    assert res.ledger.dissipated["N"] < 0 < res.ledger.dissipated["R"]
    assert abs(res.ledger.residual) <= 1e-9 * res.ledger.supplied["S"]
    plain = f.read_text().replace(", allow_negative: true", "")
    f.write_text(plain)
    with pytest.raises(ModelError, match="allow_negative"):
        simulate(load(f), 2.0)


@pytest.mark.parametrize("text", ["1/0", "log(0)", "sqrt(-1)", "0/0", "E/0", "(-1)^0.5"])
def test_expressions_without_a_finite_real_value_are_located_errors(bg, tmp_path, text):
    f = tmp_path / "m.yaml"
    f.write_text(RL.replace("R: 2.0", f"R: '{text}'") % "")
    for command in ("check", "equations", "simulate"):
        code, _, err = bg(command, str(f))
        assert code == 2 and "m.yaml:3" in err and "'R'" in err and "finite" in err


@pytest.mark.parametrize("argv, fragment", [
    (["--t-end", "-1"], "end time"),
    (["--t-end", "0"], "end time"),
    (["--t-end", "nan"], "end time"),
    (["--window", "0.5:2"], "window"),
    (["--window=-inf:0.1"], "window"),
    (["--dt", "0"], "--dt"),
])
def test_bad_spans_and_windows_exit_2(bg, argv, fragment):
    code, _, err = bg("simulate", KNEE, *argv)
    assert code == 2 and fragment in err


def test_solver_exact_on_a_nonlinear_model_is_bad_input(bg):
    code, _, err = bg("simulate", SWING, "--solver", "exact", "--t-end", "0.01")
    assert code == 2 and "affine" in err and "stiff" in err


def test_more_switches_than_a_mode_mask_holds_is_a_located_error(bg, tmp_path):
    n = 64
    lines = ["bondgraph: 1", "name: many", "parameters: {E: 1.0, V_f: 0.1, R_d: 0.01}",
             "switches:"] + [f"  D{i}: {{kind: diode}}" for i in range(n)]
    lines += ["elements:", "  S: {type: Se, value: E}", "  n: {type: '0'}"]
    for i in range(n):
        lines += [f"  D{i}: {{type: '1', switch: D{i}}}",
                  f"  Rd{i}: {{type: R, law: e = V_f + R_d*f}}"]
    lines += ["bonds:", "  - S -> n"] + [b for i in range(n)
                                          for b in (f"  - n -> D{i}", f"  - D{i} -> Rd{i}")]
    f = tmp_path / "many.yaml"
    f.write_text("\n".join(lines) + "\n")
    code, _, err = bg("check", str(f))
    assert code == 2 and "at most 62" in err and "'D62'" in err and "many.yaml:67" in err


# -- budgets ---------------------------------------------------------------------------------
def test_a_run_beyond_the_interval_budget_is_refused_before_it_allocates(bg):
    t = time.perf_counter()
    code, _, err = bg("simulate", BRAKING, "--t-end", "1e9")
    assert code == 2 and "--max-intervals" in err
    assert time.perf_counter() - t < 30       # refused, not attempted (was 46 TiB)
    # the prediction itself: 2 edges per PWM period (6.4 kHz in the file)
    spec = load(BRAKING)
    f_pwm = next(p.value for p in spec.parameters if p.name == "f_pwm")
    sw = [{"kind": "pwm", "frequency": f_pwm, "duty": 0.5, "phase": 0.0}]
    assert predicted_intervals(sw, 1.0) == pytest.approx(2 * f_pwm, abs=2)


def test_sample_grids_beyond_the_output_budget_are_refused(bg):
    code, _, err = bg("simulate", KNEE, "--dt", "1e-12")
    assert code == 2 and "--max-samples" in err
    code, _, err = bg("simulate", KNEE, "--samples", "2000000")
    assert code == 2 and "--max-samples" in err


def test_event_sampling_beyond_the_budget_is_thinned_and_the_statistics_stay_exact():
    spec = load(BRAKING)
    full = simulate(spec, 0.2, samples="events", window=(0.05, 0.2))
    assert full.t.size > 2000
    with pytest.warns(UserWarning, match="even grid of 1000"):
        thin = simulate(spec, 0.2, samples="events", window=(0.05, 0.2),
                        limits=Limits(max_samples=1000))
    assert thin.t.size == 1000 and thin.success
    np.testing.assert_allclose(thin.t, np.linspace(0, 0.2, 1000))
    for k, v in full.over().mean.items():      # the same run: identical statistics
        assert thin.over().mean[k] == pytest.approx(v, rel=1e-12, abs=1e-12)
    led = thin.ledger
    assert abs(led.residual) <= 1e-9 * sum(abs(v) for v in led.supplied.values())


def test_event_mode_and_step_budgets_stop_the_run_naming_the_option(bg):
    spec = load(BRAKING)
    res = simulate(spec, 0.5, limits=Limits(max_events=500))
    assert not res.success and "--max-events" in res.message
    with pytest.raises(BudgetError, match="--max-modes"):
        simulate(spec, 0.5, limits=Limits(max_modes=2))
    res = simulate(load(KNEE), 1.0, limits=Limits(max_steps=30))
    assert not res.success and "--max-steps" in res.message and "t=" in res.message
    code, _, err = bg("simulate", BRAKING, "--max-events", "500")
    assert code == 1 and "--max-events" in err
    code, _, err = bg("simulate", BRAKING, "--max-modes", "0")
    assert code == 2 and "--max-modes" in err


def test_returning_from_the_kernel_for_progress_changes_nothing(monkeypatch):
    import solvers.exact.engine as exact
    spec = load(BRAKING)
    ref = simulate(spec, 0.2, samples="events", window=(0.03, 0.2))
    monkeypatch.setattr(exact, "EVENTS_PER_CALL", 97)
    seen = []
    res = simulate(spec, 0.2, samples="events", window=(0.03, 0.2), progress=seen.append)
    assert len(seen) >= 10 and seen == sorted(seen) and 0 < seen[-1] <= 0.2
    np.testing.assert_array_equal(res.t, ref.t)
    np.testing.assert_array_equal(res["Lm.f"], ref["Lm.f"])
    assert res.over().mean == ref.over().mean
    assert res.ledger.residual == ref.ledger.residual


def test_progress_bar_draws_only_when_asked_or_on_a_terminal():
    import io

    from bondgraph.progress import ProgressBar
    quiet = ProgressBar(1.0, stream=io.StringIO(), delay=0.0)     # not a terminal
    quiet(0.5)
    assert quiet.stream.getvalue() == ""
    bar = ProgressBar(4.0, stream=io.StringIO(), delay=0.0, force=True)
    bar(1.0)
    bar.close()
    text = bar.stream.getvalue()
    assert "25.0%" in text and text.endswith("\r")


# -- outputs, interrupts --------------------------------------------------------------------
def test_an_unwritable_or_missing_output_is_refused_before_the_run(bg, tmp_path):
    for out in (str(tmp_path / "no" / "x.csv"), str(tmp_path / "x.txt"), str(tmp_path)):
        code, _, err = bg("simulate", KNEE, "--out", out)
        assert code == 2 and "--out" in err
    code, _, err = bg("simulate", KNEE, "--plot", str(tmp_path / "x.gif"))
    assert code == 2 and "--plot" in err


def test_a_failed_run_leaves_an_existing_output_intact(bg, tmp_path):
    out = tmp_path / "o.csv"
    out.write_text("precious\n")
    code, _, err = bg("simulate", BRAKING, "--max-events", "200", "--out", str(out))
    assert code == 1 and out.read_text() == "precious\n"
    assert os.listdir(tmp_path) == ["o.csv"]


@pytest.mark.parametrize("signum, status, word", [(signal.SIGTERM, 143, "terminated"),
                                                  (signal.SIGINT, 130, "interrupted")])
def test_a_signal_stops_a_long_run_quickly_with_one_line(tmp_path, signum, status, word):
    out = tmp_path / "o.npz"
    out.write_bytes(b"old")
    cmd = [sys.executable, "-m", "bondgraph", "simulate", BRAKING, "--t-end", "700",
           "--max-events", "50000000", "--max-intervals", "50000000", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(4.0)
    assert proc.poll() is None, proc.communicate()
    t = time.perf_counter()
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=30)
    waited = time.perf_counter() - t
    assert proc.returncode == status
    assert err.strip() == f"bg simulate: {word}", err
    assert out.read_bytes() == b"old" and os.listdir(tmp_path) == ["o.npz"]
    assert waited < 5.0           # "within a second" on an idle machine; CI is shared


def test_outputs_carry_the_units_of_the_signals(bg, tmp_path):
    # an inductor's flow in a circuit driven in V is a current (A); the knee's speed rad/s
    csv, npz = tmp_path / "r.csv", tmp_path / "r.npz"
    for out in (csv, npz):
        code, _, _ = bg("simulate", KNEE, "--t-end", "0.01", "--samples", "5", "--out",
                        str(out))
        assert code == 0
    head = csv.read_text().splitlines()[0].split(",")
    assert head[:2] == ["t [s]", "side"]
    for want in ("Lm.f [A]", "Jk.f [rad/s]", "Rm.p [W]", "Lm.E [J]", "E[Rm] [J]"):
        assert want in head
    import json
    with np.load(npz) as z:
        units = json.loads(str(z["__metadata__"]))["units"]
        assert units["Lm.f"] == "A" and units["t"] == "s" and units["side"] == ""
        assert set(units) == set(z.files) - {"__metadata__"}


def test_units_in_a_file_are_si_in_the_run(tmp_path):
    """mH, kohm and "value unit" text reach the solver in SI: i(t) of an RL step,
    closed form, with the values converted by hand."""
    f = tmp_path / "rl.yaml"
    f.write_text("bondgraph: 1\nname: rl\nparameters:\n  E: {value: 12, unit: V}\n"
                 "  R: 1.6 kohm\n  L: {value: 329, unit: mH}\nelements:\n"
                 "  S: {type: Se, value: E}\n  j: {type: '1'}\n  R: {type: R, value: R}\n"
                 "  L: {type: I, value: L}\nbonds: [S -> j, j -> R, j -> L]\n")
    t_end = 2e-4
    res = simulate(load(f), t_end)
    i_ref = 12.0 / 1600.0 * (1.0 - np.exp(-1600.0 / 0.329 * t_end))
    assert res["L.f"][-1] == pytest.approx(i_ref, rel=1e-10)
    assert res.units["L.f"] == "A" and res.units["R.p"] == "W"
    led = res.ledger
    assert abs(led.residual) <= 1e-10 * led.supplied["S"]


def test_a_closed_pipe_ends_the_command_quietly():
    """``bg simulate ... | head -1``: no traceback, no error line, status 141."""
    proc = subprocess.Popen([sys.executable, "-m", "bondgraph", "simulate", BRAKING,
                             "--t-end", "0.002"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    first = proc.stdout.readline()
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert first.startswith(b"simulated 'pwm_braking'")
    assert proc.returncode in (0, 141) and err == "", err


@pytest.mark.parametrize("field, text", [("L", "2*Lx"), ("R", "Rx - 3")])
def test_an_expression_value_below_zero_is_refused_too(bg, tmp_path, field, text):
    """Values written as expressions are judged at the run's numbers, in the mode's checks:
    L = 2*Lx with Lx < 0, R = Rx - 3 with Rx = 2."""
    kind = "I" if field == "L" else "R"
    model = RL.replace("L: 0.5,", "L: 0.5, Lx: -0.25, Rx: 2.0,").replace(
        f"  {field}: {{type: {kind}, value: {field}", f"  {field}: {{type: {kind}, value: '{text}'")
    f = tmp_path / "m.yaml"
    f.write_text(model % "")
    code, _, err = bg("simulate", str(f), "--t-end", "0.01")
    assert code == 2 and f"element '{field}'" in err and "must be" in err, err


def test_an_active_expression_valued_resistance_runs_when_opted_in(tmp_path):
    """R = Rx - 3 = -1 ohm with allow_negative: i = E/R (1 - exp(-R t/L)) = exp(2t) - 1."""
    model = RL.replace("L: 0.5,", "L: 0.5, Rx: 2.0,").replace("value: R%s", "value: 'Rx - 3'%s")
    f = tmp_path / "m.yaml"
    f.write_text(model % ", allow_negative: true")
    res = simulate(load(f), 0.5)
    assert res["L.f"][-1] == pytest.approx(np.exp(2 * 0.5) - 1, rel=1e-9)
    assert res.ledger.dissipated["R"] < 0
    assert abs(res.ledger.residual) <= 1e-9 * abs(res.ledger.supplied["S"])
