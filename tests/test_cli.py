"""The ``bg`` command as a user runs it: check, equations, simulate."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from tests.helpers import run_cli, nocol
from tests.reference import knee as ref

MODELS = os.path.join(os.path.dirname(__file__), "..", "models")
FULL = os.path.join(MODELS, "knee_full.yaml")
REDUCED = os.path.join(MODELS, "knee_reduced.yaml")


run = run_cli          # (exit status, stdout, stderr) of bg in-process


def test_check_prints_causality_bond_by_bond(capsys):
    code, out, _ = run(capsys, "check", FULL)
    assert code == 0
    assert out.count("effort into") == 16            # one line per bond
    assert "fixed by Se 'V'" in out
    assert "ml         I  derivative" in out and "Jm         I  derivative" in out
    assert "integral causality on I 'Jk' (state: true)" in out
    assert "state variables (3): p_Lm, p_Jk, theta_k" in out


def test_equations_json_is_readable_by_sympy(capsys):
    code, out, _ = run(capsys, "equations", REDUCED, "--format", "json", "--set", "theta_k=1.1")
    assert code == 0
    doc = json.loads(out)
    assert [s["name"] for s in doc["states"]] == ["p_Lm", "p_Jeq"]
    assert doc["states"][0]["element"] == "Lm" and doc["states"][0]["quantity"] == "p"
    assert [i["name"] for i in doc["inputs"]] == ["V", "tau_ext"]
    want = ref.reduced_parameters_numeric(1.1)
    assert doc["parameters"]["Jeq"]["value"] == pytest.approx(want["Jeq"], rel=1e-12)
    assert doc["parameters"]["theta_k"]["value"] == 1.1
    # eq. 9 in the state p_Lm = Lm i, p_Jeq = Jeq w; strings parse back with sympy once the
    # inputs' symbols ('V.e': the source's own effort, never the parameter 'V') are renamed
    assert [i["symbol"] for i in doc["inputs"]] == ["V.e", "tau_ext.e"]
    rhs = sp.sympify(doc["rhs"]["p_Lm"].replace("V.e", "V"))
    Lm, Rm, keq, Jeq, V = sp.symbols("Lm Rm keq Jeq V")
    pL, pJ = sp.symbols("p_Lm p_Jeq")
    assert sp.simplify(rhs - (V - Rm * pL / Lm - keq * pJ / Jeq)) == 0
    assert "Rm.p" in doc["observed"] and "b1.e" in doc["observed"]


@pytest.mark.parametrize("fmt", ["text", "latex"])
def test_equations_text_and_latex(capsys, fmt):
    code, out, _ = run(capsys, "equations", FULL, "--format", fmt)
    assert code == 0
    # the paper form (tests/test_paper_form.py): i = p_Lm/Lm, the rows in named quantities
    assert ("\\frac{di}{dt}" in out) if fmt == "latex" else ("Lm di/dt = " in out)
    assert "eliminated (derivative causality): Jm, ml" in out


def test_simulate_json_summary(capsys, tmp_path):
    out_file = tmp_path / "run.npz"
    code, out, _ = run(capsys, "simulate", FULL, "--t-end", "0.5", "--window", "0.25:0.5",
                       "--out", str(out_file), "--json", "--set", "tau_ext=5")
    assert code == 0
    doc = json.loads(out)
    for key in ("Lm.f", "Jk.f", "Rm.p", "theta_k"):
        assert key in doc["final"] and key in doc["mean"]
    led = doc["energy"]
    assert led["t0"] == 0.25 and led["t1"] == 0.5
    assert abs(led["residual"]) < 1e-8 * max(abs(v) for v in led["supplied"].values())
    assert set(led["dissipated"]) == {"Rm", "bm", "bl", "bk"}
    assert set(led["stored"]) == {"Lm", "Jm", "ml", "Jk"}
    for key in ("steps", "nfev", "compile_seconds", "solve_seconds"):
        assert key in doc["stats"]
    data = np.load(out_file)
    assert data["t"][-1] == 0.5 and "theta_k" in data.files and "side" in data.files
    # the file holds the samples the summary's final values are the last of
    for key in ("Lm.f", "theta_k", "E[Rm]"):
        assert data[key][-1] == pytest.approx(doc["final"][key], rel=1e-15)


def test_simulate_csv_output_is_atomic_on_failure(capsys, tmp_path):
    target = tmp_path / "res.csv"
    code, _, err = run(capsys, "simulate", REDUCED, "--out", str(target), "--window", "2:3")
    assert code == 2 and "window 2:3" in err and not target.exists()
    code, _, _ = run(capsys, "simulate", REDUCED, "--out", str(target), "--t-end", "0.1")
    assert code == 0
    header = target.read_text().splitlines()[0].split(",")
    assert header[0] == "t [s]" and "p_Lm [V s]" in header
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".tmp-")]


def test_bg_entry_point_runs_as_a_program(tmp_path):
    """``python -m bondgraph``, and the installed ``bg`` found on PATH (as ``env bg``)."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("bondgraph: 1\nelements:\n  X: {type: Q}\n")
    proc = subprocess.run([sys.executable, "-m", "bondgraph", "check", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert f"{bad}:3: element 'X': unknown element type 'Q'" in nocol(proc.stderr)
    assert "Traceback" not in proc.stderr


def test_installed_bg_script_via_env(tmp_path):
    import shutil
    exe = shutil.which("bg", path=os.path.dirname(sys.executable) + os.pathsep +
                       os.environ.get("PATH", ""))
    assert exe is not None, "the console script 'bg' is not installed"
    proc = subprocess.run(["env", f"PATH={os.path.dirname(exe)}:{os.environ.get('PATH', '')}",
                           "bg", "check", REDUCED], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "state variables (2): p_Lm, p_Jeq" in proc.stdout


def test_check_switched_model_in_a_chosen_mode(capsys):
    model = os.path.join(MODELS, "pwm_swing.yaml")
    code, out, _ = run(capsys, "check", model, "--mode", "Q=off", "--mode", "D3=on")
    assert code == 0
    assert "Q (pwm) off" in out and "D3 (diode) on" in out and "DQ1 (diode) on" in out
    assert "effort into" in out
    code, _, err = run(capsys, "check", model, "--mode", "Z=on")
    assert code == 2 and "--mode 'Z=on'" in err


def test_simulate_prints_no_stray_warnings(tmp_path):
    """A clean run says nothing on stderr, cold (empty cache) or warm. Old: an unclosed
    file from reading sympy's version came out as ``bg simulate: warning: unclosed file``."""
    env = dict(os.environ, BONDGRAPH_CACHE=str(tmp_path / "cache"))
    for _ in ("cold", "warm"):
        proc = subprocess.run([sys.executable, "-m", "bondgraph", "simulate", REDUCED,
                               "--t-end", "0.01"], capture_output=True, text=True, env=env)
        assert proc.returncode == 0, proc.stderr
        assert proc.stderr == "", proc.stderr


def test_ctrl_c_is_a_message_and_status_130_not_a_traceback(capsys, monkeypatch):
    from bondgraph import cli

    def interrupted(args, out):
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "cmd_check", interrupted)
    assert cli.main(["check", FULL]) == 130
    err = capsys.readouterr().err
    assert err == "bg check: interrupted\n"


def test_the_second_name_runs_the_same_program():
    """`bg` loses to the shell's builtin in bash and zsh: `bgsim` is the same program."""
    import shutil
    import subprocess
    import sys
    import tomllib
    with open(os.path.join(MODELS, "..", "pyproject.toml"), "rb") as fh:
        scripts = tomllib.load(fh)["project"]["scripts"]
    assert scripts["bgsim"] == scripts["bg"] == "bondgraph.cli:main"
    exe = shutil.which("bgsim") or os.path.join(os.path.dirname(sys.executable), "bgsim")
    run = subprocess.run([exe, "check", REDUCED], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and "valid" in run.stdout


RL_CUBIC = """bondgraph: 1
name: rl_cubic
parameters: {V: 2.0, L: 0.01}
elements:
  V:    {type: Se, value: V, at: loop}
  loop: {type: "1"}
  R:    {type: R, law: e = f + f^3, at: loop}
  L:    {type: I, value: L, at: loop}
"""


def test_rtol_and_atol_set_the_stiff_integrators_accuracy(tmp_path, capsys):
    """L di/dt = V - i - i^3 (no closed form): solve_ivp at rtol 1e-12 is the reference.
    A loose --rtol is less accurate than a tight one, each within its tolerance, and the
    energy balance closes to about the tolerance."""
    from scipy.integrate import solve_ivp
    path = tmp_path / "rl.yaml"
    path.write_text(RL_CUBIC)
    V, L, T = 2.0, 0.01, 0.05
    ref = solve_ivp(lambda t, y: [(V - y[0] - y[0] ** 3) / L], (0, T), [0.0], method="LSODA",
                    rtol=1e-12, atol=1e-14).y[0, -1]
    errors, steps = {}, {}
    for rtol in (1e-4, 1e-10):
        code, out, err = run(capsys, "simulate", str(path), "--t-end", str(T), "--rtol",
                             str(rtol), "--atol", str(rtol * 1e-2), "--json", "--quiet")
        assert code == 0, err
        summary = json.loads(out)
        errors[rtol] = abs(summary["final"]["L.f"] - ref) / ref
        steps[rtol] = summary["stats"]["steps"]
        energy = summary["energy"]
        assert abs(energy["residual"]) <= 10 * rtol * energy["total_supplied"], energy
    assert errors[1e-10] < 1e-8 and errors[1e-4] < 1e-2
    assert errors[1e-4] > errors[1e-10] and steps[1e-4] < steps[1e-10]


@pytest.mark.parametrize("option", [["--rtol", "0"], ["--rtol", "1.5"], ["--rtol", "nan"],
                                    ["--atol", "0"], ["--atol=-1e-9"], ["--atol", "inf"]])
def test_bad_tolerances_are_refused_before_the_run(capsys, option):
    code, out, err = run(capsys, "simulate", REDUCED, *option)
    assert code == 2 and option[0].split("=")[0] in err and "Traceback" not in err


def test_the_cli_tolerances_default_to_the_apis():
    import inspect
    from bondgraph.cli import _parser
    from bondgraph.simulation import simulate
    defaults = inspect.signature(simulate).parameters
    args = _parser().parse_args(["simulate", REDUCED])
    assert args.rtol == defaults["rtol"].default and args.atol == defaults["atol"].default


def test_the_summary_does_not_depend_on_the_samples_nobody_prints(capsys, tmp_path):
    """Without --out or --plot only the run's ends are sampled; the printed summary (final
    values, exact window statistics, ledger) is the one a 2001-point grid gives, and --out
    still writes the grid."""
    model = os.path.join(MODELS, "pwm_braking.yaml")
    common = ["simulate", model, "--set", "f_pwm=25600", "--t-end", "0.02", "--json"]
    code, out_a, err = run_cli(capsys, *common)
    assert code == 0, err
    code, out_b, err = run_cli(capsys, *common, "--samples", "2001")
    assert code == 0, err
    a, b = json.loads(out_a), json.loads(out_b)
    for part in ("final", "mean", "rms", "min", "max"):
        for k, v in b[part].items():
            assert a[part][k] == pytest.approx(v, rel=1e-12, abs=1e-15), (part, k)
    assert a["energy"]["total_supplied"] == pytest.approx(b["energy"]["total_supplied"],
                                                          rel=1e-12)
    path = tmp_path / "run.npz"
    code, _, err = run_cli(capsys, *common, "--out", str(path))
    assert code == 0, err
    assert np.load(path)["t"].size == 2001
