"""The stiff engine's compiled exponential Rosenbrock segments (``method="EXPRB"``) and the
tapes they run on.

References, independent of the code under test: the mode functions the compiler
generates (for the tapes); the closed form of a capacitor charged through a square-law
conductance and clamped by a diode; Radau at tight tolerance on the full nonlinear knee
(``pwm_swing.yaml``); the exact engine on the piecewise-affine PWM braking case.
"""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from bondgraph import load, simulate
from bondgraph.compiler import Compiler
from bondgraph.model import numeric_values
from bondgraph.tape import TapeError, tape_eval_py, tape_of

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SWING = os.path.join(ROOT, "models", "pwm_swing.yaml")
BRAKING = os.path.join(ROOT, "models", "pwm_braking.yaml")
CLAMPED = os.path.join(ROOT, "tests", "reference", "clamped_rc.yaml")
P = dict(V_s=10.0, k=0.02, C=1e-3, V_c=6.0, R_d=0.01, v0=1.0)


def _balance(res):
    led = res.ledger
    scale = sum(abs(v) for v in led.supplied.values())
    return abs(led.residual) / scale


# -- tapes -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def swing_modes():
    spec = load(SWING)
    rt = Compiler(disk=False).compile(spec).runtime
    p = rt.parameter_vector(numeric_values(spec))
    keys = [(True, False, False, False, False), (False, False, True, True, False)]
    return rt, p, keys


def test_tapes_reproduce_the_generated_functions(swing_modes):
    rt, p, keys = swing_modes
    rng = np.random.default_rng(7)
    u = rt.inputs(0.0, p)
    for key in keys:
        mf = rt.mode(key)
        src = rt.mode_source(key)
        for _ in range(3):
            x = rng.normal(size=rt.n) * np.array([1e-2, 1e-2, 1e-3, 1e-3, 120.0, 0.5])
            t = float(rng.uniform(0, 1))
            for name, fn in (("rhs", mf.rhs), ("jac", mf.jac), ("observed", mf.observed)):
                tp = tape_of(src, name, n=rt.n, nu=len(u), np_=len(p))
                want = np.asarray(fn(t, x, u, p), dtype=float).ravel()
                got = np.array(tape_eval_py(tp, t, x, u, p))
                np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-300)
            for k, g in enumerate(mf.guards):
                tp = tape_of(src, f"guard{k}", n=rt.n, nu=len(u), np_=len(p))
                want = float(g[2](t, x, u, p))
                assert tape_eval_py(tp, t, x, u, p)[0] == pytest.approx(want, rel=1e-12,
                                                                       abs=1e-300)


def test_the_compiled_interpreter_runs_the_tapes_as_python_does(swing_modes):
    from solvers._nl_kernel import tape_run
    rt, p, keys = swing_modes
    src = rt.mode_source(keys[0])
    tp = tape_of(src, "jac", n=rt.n, nu=0, np_=len(p))
    x = np.array([1e-3, 2e-3, -3e-4, 1e-4, 119.0, 0.3])
    R = np.zeros(tp.n_regs)
    R[1:1 + rt.n] = x
    R[1 + rt.n:1 + rt.n + len(p)] = p
    R[0] = 0.25
    out = np.zeros(tp.n_out)
    tape_run(tp.code, tp.consts, 0, tp.code.shape[0], R, out)
    np.testing.assert_allclose(out, tape_eval_py(tp, 0.25, x, [], p), rtol=1e-15, atol=0)


@pytest.mark.parametrize("body", [
    "return where(_a1 > 0, _a1, 0)",          # a function outside the grammar
    "return _a1.real",                        # attribute access
    "return _g1[0]",                          # subscripts
    "import os\n    return 1.0",              # any other statement
    "return __import__('os')",
])
def test_the_tape_grammar_refuses_anything_else(body):
    src = f"def f(_a0, _g1, _g2, _g3):\n    [_a1] = _g1\n    [] = _g2\n    [] = _g3\n    {body}\n"
    with pytest.raises(TapeError):
        tape_of(src, "f", n=1, nu=0, np_=0)


# -- a nonlinear switched circuit with a closed form ------------------------------------

def _charging(t):
    """Capacitor voltage while the diode is off: C dv/dt = k (V_s - v)^2."""
    w0 = P["V_s"] - P["v0"]
    return P["V_s"] - w0 / (1.0 + P["k"] / P["C"] * w0 * t)


def _clamp_time():
    w0, ws = P["V_s"] - P["v0"], P["V_s"] - P["V_c"]
    return P["C"] / P["k"] * (1.0 / ws - 1.0 / w0)


def _clamped_level():
    """Steady state with the diode on: k (V_s - v)^2 = (v - V_c) / R_d."""
    a = P["k"] * P["R_d"]
    u = (-1.0 + np.sqrt(1.0 + 4.0 * a * (P["V_s"] - P["V_c"]))) / (2.0 * a)
    return P["V_s"] - u


@pytest.mark.parametrize("rtol", [1e-7, 1e-9, 1e-11])
def test_clamped_rc_against_its_closed_form(rtol):
    spec = load(CLAMPED)
    t_star = _clamp_time()
    res = simulate(spec, t_end=0.02, solver="stiff", method="EXPRB", rtol=rtol,
                   atol=1e-2 * rtol, samples=41)
    assert res.success, res.message
    assert res.stats["segments_compiled"] >= 2           # both modes ran compiled
    assert len(res.events) == 1 and res.events[0].new_key == (True,)
    assert res.events[0].t == pytest.approx(t_star, rel=10 * rtol)
    before = res.t < t_star
    np.testing.assert_allclose(res["Cap.e"][before], _charging(res.t[before]), rtol=5 * rtol)
    assert res.final["Cap.e"] == pytest.approx(_clamped_level(), rel=5 * rtol)
    assert _balance(res) < 5 * rtol
    # what the user reads: the mean of the capacitor voltage before the clamp, in closed
    # form (the integral of the charging law), over a window that ends mid-interval
    w0 = P["V_s"] - P["v0"]
    a = P["k"] / P["C"] * w0
    t1 = 0.5 * t_star
    mean = P["V_s"] - w0 * np.log1p(a * t1) / (a * t1)
    assert res.mean("Cap.e", (0.0, t1)) == pytest.approx(mean, rel=10 * rtol)


# -- the full nonlinear knee against Radau ----------------------------------------------

@pytest.fixture(scope="module")
def swing_pair():
    spec = load(SWING)
    ref = simulate(spec, t_end=0.01, solver="stiff", method="Radau", rtol=1e-12, atol=1e-15,
                   samples=2)
    fast = simulate(spec, t_end=0.01, solver="stiff", method="EXPRB", samples=2)
    return ref, fast


def test_pwm_swing_agrees_with_tight_radau(swing_pair):
    ref, fast = swing_pair
    assert ref.success and fast.success, (ref.message, fast.message)
    assert fast.stats["segments_compiled"] > 100
    assert fast.stats["n_events_located"] == ref.stats["n_events_located"]
    for name in ("theta_k", "p_Jk", "p_Jm", "q_Cuc", "Cuc.E", "Jk.E"):
        assert fast.final[name] == pytest.approx(ref.final[name], rel=1e-8), name
    for name in ("Lm.f", "Cuc.p", "gravity.p", "Rm.p"):
        assert fast.mean(name) == pytest.approx(ref.mean(name), rel=1e-7, abs=1e-12), name
        assert fast.rms(name) == pytest.approx(ref.rms(name), rel=1e-7, abs=1e-12), name
    assert _balance(fast) < 1e-9
    assert _balance(ref) < 1e-9


def test_exprb_on_an_affine_model_matches_the_exact_engine():
    spec = load(BRAKING)
    over = {"f_pwm": 6400.0, "duty": 0.4, "V_uc0": 5.0, "C_uc": 0.05}
    exact = simulate(spec, t_end=0.01, overrides=over, samples=2)
    fast = simulate(spec, t_end=0.01, overrides=over, solver="stiff", method="EXPRB",
                    samples=2)
    assert exact.stats["engine"] == "exact" and fast.stats["engine"] == "stiff"
    assert fast.stats["segments_compiled"] > 0
    for name in ("Lm.f", "Cuc.p", "Rm.p", "Cuc.e"):
        assert fast.mean(name) == pytest.approx(exact.mean(name), rel=1e-7, abs=1e-12), name
    assert fast.final["q_Cuc"] == pytest.approx(exact.final["q_Cuc"], rel=1e-10)
    assert _balance(fast) < 1e-9


def test_bg_simulate_method_exprb_from_the_command_line():
    proc = subprocess.run([sys.executable, "-m", "bondgraph", "simulate", CLAMPED,
                           "--t-end", "0.02", "--solver", "stiff", "--method", "EXPRB",
                           "--json"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    import json
    doc = json.loads(proc.stdout)
    assert doc["success"] and doc["stats"]["segments_compiled"] >= 2
    assert doc["final"]["Cap.e"] == pytest.approx(_clamped_level(), rel=1e-8)


@pytest.mark.parametrize("method, label", [("auto", "engine stiff (EXPRB segments)"),
                                           ("Radau", "engine stiff (Radau)")])
def test_the_text_summary_names_the_integrator_that_ran(method, label):
    proc = subprocess.run([sys.executable, "-m", "bondgraph", "simulate", CLAMPED,
                           "--t-end", "0.02", "--solver", "stiff", "--method", method],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert label in proc.stdout, proc.stdout
