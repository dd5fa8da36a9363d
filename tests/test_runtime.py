"""The sympy-free warm path: generated code, the cached runtime, and `bg simulate` with it."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from bondgraph.cache import compile_source
from bondgraph.numcode import function_source

ROOT = os.path.join(os.path.dirname(__file__), "..")
BRAKING = os.path.join(ROOT, "models", "pwm_braking.yaml")


def test_generated_code_matches_sympy_lambdify():
    """Our generator against sympy's own lambdify, on expressions with every construct."""
    x, y, z = sp.symbols("x.f y z")
    p = sp.Dummy("p")
    exprs = [x * sp.exp(-y) + sp.sqrt(z) / (1 + x ** 2), sp.cos(x) * sp.atan2(y, z),
             sp.Abs(x - y) + sp.Piecewise((x, x > y), (z, True)), sp.log(1 + z) * p,
             sp.Rational(1, 3) * x ** 3 - p * y]
    args = (x, [y, z], [p])
    rng = np.random.default_rng(7)
    for cse in (False, True):
        ours = compile_source(function_source("f", args, [exprs, sp.Matrix([[x, y], [z, p]])],
                                              cse))["f"]
        theirs = sp.lambdify(args, [exprs, sp.Matrix([[x, y], [z, p]])], "numpy", cse=cse)
        for _ in range(5):
            a, b, c, d = rng.uniform(0.1, 2.0, 4)
            got, want = ours(a, [b, c], [d]), theirs(a, [b, c], [d])
            np.testing.assert_allclose(np.asarray(got[0], float), np.asarray(want[0], float),
                                       rtol=1e-14)
            np.testing.assert_array_equal(got[1], want[1])


def test_generated_code_carries_no_model_names():
    """Argument names from a model never reach the generated source."""
    evil = sp.Symbol("__import__('os').system('x')")
    src = function_source("f", ([evil],), evil + 1)
    assert "__import__" not in src and "os" not in src
    assert compile_source(src)["f"]([2.0]) == 3.0


def _bg(cache, *argv, probe=False):
    env = {**os.environ, "BONDGRAPH_CACHE": str(cache)}
    code = ("import sys, json\nfrom bondgraph.cli import main\nrc = main(sys.argv[1:])\n"
            "print(json.dumps({'rc': rc, 'loaded': sorted(m for m in "
            "('sympy', 'networkx', 'numba') if m in sys.modules)}), file=sys.stderr)\n")
    proc = subprocess.run([sys.executable, "-c", code, "simulate", BRAKING, *argv],
                          capture_output=True, text=True, env=env, cwd=ROOT)
    probe_line = proc.stderr.strip().splitlines()[-1]
    return proc, json.loads(probe_line)


def test_warm_simulate_needs_no_sympy_and_repeats_the_cold_run(tmp_path):
    args = ("--set", "f_pwm=25600", "--t-end", "0.004", "--json")
    cold, probe_cold = _bg(tmp_path, *args)
    assert probe_cold["rc"] == 0 and "sympy" in probe_cold["loaded"]
    warm, probe_warm = _bg(tmp_path, *args)
    assert probe_warm["rc"] == 0, warm.stderr
    assert "sympy" not in probe_warm["loaded"] and "networkx" not in probe_warm["loaded"]
    a, b = json.loads(cold.stdout), json.loads(warm.stdout)
    # 102.4 periods: 204 PWM edges, plus the diode events located on the way
    assert a["stats"]["n_mode_switches"] == b["stats"]["n_mode_switches"] >= 204
    assert all(m["from_cache"] for m in b["stats"]["modes"])
    e = b["energy"]
    assert abs(e["residual"]) <= 1e-9 * e["total_supplied"]
    assert b["efficiency"]["efficiency"] == pytest.approx(a["efficiency"]["efficiency"],
                                                          rel=1e-12)


def test_warm_runtime_derives_a_mode_it_has_not_seen(tmp_path):
    """A run that ends before the first PWM edge caches one mode; the next, longer run
    derives the others on demand and agrees with a run from an empty cache."""
    _, first = _bg(tmp_path / "a", "--t-end", "1e-5", "--json")
    assert first["rc"] == 0
    proc, probe = _bg(tmp_path / "a", "--t-end", "0.001", "--json")
    assert probe["rc"] == 0, proc.stderr
    doc = json.loads(proc.stdout)
    cached = [m["from_cache"] for m in doc["stats"]["modes"]]
    assert any(cached) and not all(cached)
    e = doc["energy"]
    assert abs(e["residual"]) <= 1e-9 * e["total_supplied"]
    fresh, _ = _bg(tmp_path / "b", "--t-end", "0.001", "--json")
    assert doc["efficiency"]["efficiency"] == pytest.approx(
        json.loads(fresh.stdout)["efficiency"]["efficiency"], rel=1e-12)


def test_warm_path_reports_bad_values_with_file_line_and_element(tmp_path):
    _bg(tmp_path, "--t-end", "0.001", "--json")
    proc, probe = _bg(tmp_path, "--set", "duty=1.5", "--t-end", "0.001")
    assert probe["rc"] == 2 and "Traceback" not in proc.stderr
    assert "pwm_braking.yaml:" in proc.stderr and "element 'Q'" in proc.stderr
    proc, probe = _bg(tmp_path, "--set", "nosuch=1", "--t-end", "0.001")
    assert probe["rc"] == 2 and "nosuch" in proc.stderr and "pwm_braking.yaml" in proc.stderr


def test_corrupt_cache_is_rederived_not_trusted(tmp_path):
    args = ("--t-end", "0.001", "--json")
    first, _ = _bg(tmp_path, *args)
    for root, _, files in os.walk(tmp_path):
        for name in files:
            with open(os.path.join(root, name), "w") as fh:
                fh.write("{ not json" if name.endswith(".json") else "def broken(:\n")
    proc, probe = _bg(tmp_path, *args)
    assert probe["rc"] == 0, proc.stderr
    assert "sympy" in probe["loaded"]                 # derived again
    a, b = json.loads(first.stdout), json.loads(proc.stdout)
    assert b["efficiency"]["efficiency"] == pytest.approx(a["efficiency"]["efficiency"],
                                                          rel=1e-12)


@pytest.mark.parametrize("duty, phase, t0, t1", [(0.5, 0.0, 0.0, 1.0), (0.3, 0.25, 2.5e-4, 0.0123),
                                                  (0.3, 0.25, 3e-4, 3.1e-4), (1.0, 0.0, 0.0, 0.01),
                                                  (0.0, 0.0, 0.0, 0.01)])
def test_pwm_schedule_is_the_closed_form_edge_list(duty, phase, t0, t1):
    from bondgraph.runtime import _merge_schedules
    T = 1e-3 if t1 < 0.5 else 1.0 / 25600
    times, states = _merge_schedules([{"kind": "pwm", "frequency": 1.0 / T, "duty": duty,
                                       "phase": phase}], t0, t1)
    if duty in (0.0, 1.0):
        assert times.tolist() == [t0] and states[:, 0].tolist() == [duty == 1.0]
        return
    ks = np.arange(-2, int(t1 / T) + 3)
    on, off = (ks + phase) * T, (ks + phase + duty) * T
    edges = sorted([(t, True) for t in on if t0 < t <= t1] + [(t, False) for t in off
                                                                if t0 < t <= t1])
    start = any(a <= t0 < b for a, b in zip(on, off))
    np.testing.assert_allclose(times, [t0] + [t for t, _ in edges], rtol=0, atol=1e-15)
    assert states[:, 0].tolist() == [start] + [s for _, s in edges]
