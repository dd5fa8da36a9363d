"""Benchmark: PWM braking (models/pwm_braking.yaml), 25.6 kHz, 50 % duty, 1 s.

Everything is measured in this one run, on this machine, in paired rounds (this shared VM
switches between a fast state and one about 2x slower for seconds at a time, so each ratio
compares runs made back to back):

- ``bg simulate --json`` processes (warm cache: the mode cache filled and Python's bytecode
  written; the console script itself, not a shim): the ``stats.solve_seconds`` they
  report, window statistics of every signal included, and their whole wall time;
- the baseline a competent user would write by hand: per mode ``A @ x + b`` with a constant
  Jacobian array, ``solve_ivp(Radau, rtol=1e-6, atol=1e-9)`` restarted at every PWM edge,
  terminal events for the diodes (states only: no energy integrals, no statistics), over a
  shorter span, scaled;
- ngspice on the same circuit (Debian's ngspice, tests/reference/ngspice.py) at the
  reference harness's step, for transparency;
- in one process: the first ``simulate`` after compiling against a repeated one;
- agreement of the exact engine with a tight-tolerance Radau run;
- the cost per switching interval against the floor: one matrix-vector product of the
  propagated dimension (``[x, 1]``) per interval, in compiled code.

Usage: ``python bench/bench_pwm.py [--quick]``
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.integrate import solve_ivp

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from bondgraph import load, simulate  # noqa: E402
from bondgraph.compiler import Compiler  # noqa: E402
from bondgraph.simulation import _Run  # noqa: E402
from bondgraph.model import numeric_values  # noqa: E402
from tests.reference.ngspice import run_braking  # noqa: E402

MODEL = os.path.join(ROOT, "models", "pwm_braking.yaml")
OVER = {"f_pwm": 25600.0, "duty": 0.5}
ROUNDS = 5


def lean_system(spec):
    """The model's modes as plain arrays: ``(A, b)`` and the diode guards ``(c, d)``."""
    comp = Compiler(disk=False)
    rt = comp.compile(spec).runtime
    p = rt.parameter_vector({**numeric_values(spec), **OVER})
    run = _Run(spec, rt, p, ["Lm.f"])
    return run.system, rt.initial_state(p)[:rt.n]


def radau_restart_baseline(system, t_end, x0, rtol=1e-6, atol=1e-9):
    """solve_ivp(Radau) on A @ x + b, restarted at every PWM edge; diodes as terminal events."""
    n = system.n_dynamic
    modes = {}

    def mode(key):
        if key not in modes:
            md = system.mode(key)
            A, b = md.affine
            modes[key] = (A, b, [(g.switch, g.direction, np.asarray(g.c), g.d)
                                 for g in md.guards])
        return modes[key]

    times, states = system.schedule(0.0, t_end)
    ctrl = [i for i, c in enumerate(system.controlled) if c]
    key = [False] * system.n_switches
    x = np.array(x0[:n], float)

    def consistent(key, x):
        for _ in range(4 * system.n_switches + 2):
            _, _, gs = mode(tuple(key))
            bad = [g for g in gs if g[1] * (g[2] @ x + g[3]) > 1e-9]
            if not bad:
                return key
            for g in bad:
                key[g[0]] = not key[g[0]]
        raise RuntimeError("baseline: no consistent mode")

    edges = list(times[1:]) + [t_end]
    for k, t_next in enumerate(edges):
        t = times[k]
        for i, c in zip(ctrl, states[min(k, len(states) - 1)]):
            key[i] = bool(c)
        key = consistent(key, x)
        while t < t_next:
            A, b, gs = mode(tuple(key))
            events = []
            for sw, d, c, dd in gs:
                ev = (lambda tt, y, c=c, dd=dd: c @ y + dd)
                ev.terminal, ev.direction = True, d
                events.append(ev)
            sol = solve_ivp(lambda tt, y, A=A, b=b: A @ y + b, (t, t_next), x, method="Radau",
                            jac=lambda tt, y, A=A: A, rtol=rtol, atol=atol,
                            events=events or None)
            x, t = sol.y[:, -1], sol.t[-1]
            if sol.status == 1:
                for j, te in enumerate(sol.t_events):
                    if len(te):
                        key[gs[j][0]] = not key[gs[j][0]]
                key = consistent(key, x)
    return x


def bg_script():
    """The installed ``bg`` console script beside this interpreter (not a version
    manager's shim on PATH, such as pyenv's, a shell script that adds ~80 ms)."""
    here = os.path.join(os.path.dirname(sys.executable), "bg")
    return here if os.access(here, os.X_OK) else (shutil.which("bg") or "bg")


def bg_process(t_end, env):
    """One ``bg simulate --json`` process: (wall seconds, its summary)."""
    cmd = [bg_script(), "simulate", MODEL, "--set", "f_pwm=25600", "--set",
           "duty=0.5", "--t-end", str(t_end), "--json"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr)
    return wall, json.loads(proc.stdout)


def matvec_floor(n1, k):
    """Seconds for ``k`` dependent products ``y <- P y`` of size ``n1`` (numba)."""
    from numba import njit

    @njit(cache=False)
    def loop(P, y, k):
        n = y.shape[0]
        z = np.empty(n)
        for _ in range(k):
            for i in range(n):
                s = 0.0
                for j in range(n):
                    s += P[i, j] * y[j]
                z[i] = s
            for i in range(n):
                y[i] = z[i]
        return y

    P = np.eye(n1) * 0.999999 + 1e-9
    y = np.ones(n1)
    loop(P, y, 10)
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        loop(P, y, k)
        best = min(best, time.perf_counter() - t0)
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="shorter spans for a smoke run")
    a = ap.parse_args()
    t_exact = 0.1 if a.quick else 1.0
    t_short = 0.002 if a.quick else 0.01
    t_ng = 0.02 if a.quick else 0.1
    spec = load(MODEL)
    system, x0 = lean_system(spec)
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)     # a user's Python keeps its bytecode caches
    env["BONDGRAPH_CACHE"] = tempfile.mkdtemp(prefix="bgcache-")
    cold_wall, _ = bg_process(t_exact, env)                       # fills the mode cache
    value = Compiler(disk=False).compile(spec).values(OVER)
    braking = dict(emf=value["keq"] * value["omega_k"], f_pwm=OVER["f_pwm"],
                   duty=OVER["duty"], V_uc0=value["V_uc0"], t_end=t_ng, probes=False,
                   R_leak=value["R_leak"])

    def exact_round(k=3):
        docs = [bg_process(t_exact, env) for _ in range(k)]
        solve = float(np.median([d["stats"]["solve_seconds"] for _, d in docs]))
        wall = float(np.median([w for w, _ in docs]))
        return solve / t_exact, wall, docs[-1][1]

    def baseline_run():
        t0 = time.perf_counter()
        radau_restart_baseline(system, t_short, x0)
        return (time.perf_counter() - t0) / t_short

    radau_restart_baseline(system, 1e-3, x0)          # scipy's first-use costs, not timed
    rounds = []
    for _ in range(ROUNDS):
        e1, w1, doc = exact_round()
        base = baseline_run()
        e2, w2, _ = exact_round()
        ng = run_braking(**braking)["wall_seconds"] / t_ng
        e3, w3, _ = exact_round()
        rounds.append((e1, base, e2, ng, e3, w1, w2, w3))
    R = np.array(rounds)
    ratio_base = np.median(R[:, 1] / (0.5 * (R[:, 0] + R[:, 2])))
    ratio_ng = np.median(R[:, 3] / (0.5 * (R[:, 2] + R[:, 4])))
    per_s_exact = float(np.median(R[:, [0, 2, 4]]))
    warm_wall = float(np.median(R[:, 5:8]))

    # first call in a process against a repeated call (the same process)
    first_script = ("import json, sys\nsys.path.insert(0, %r)\nfrom bondgraph import load, "
                    "simulate\nspec = load(%r)\nover = %r\nout = [simulate(spec, %r, "
                    "overrides=over).stats['solve_seconds'] for _ in range(4)]\n"
                    "print(json.dumps(out))\n") % (ROOT, MODEL, OVER, t_exact)
    firsts = []
    for _ in range(3):
        proc = subprocess.run([sys.executable, "-c", first_script], capture_output=True,
                              text=True, env=env)
        firsts.append(json.loads(proc.stdout))
    F_ = np.array(firsts)
    first_ratio = float(np.median(F_[:, 0] / np.median(F_[:, 1:], axis=1)))

    # accuracy against tight Radau, and the per-interval cost against the floor
    short = simulate(spec, t_short, overrides=OVER, solver="exact", samples=2)
    tight = radau_restart_baseline(system, t_short, x0, 1e-12, 1e-14)
    xe = np.array([short.final[name] for name in short.run.rt.state_names])
    rel = np.abs(xe - tight) / np.maximum(np.abs(tight), 1e-300)
    n_int = int(doc["stats"]["steps"])
    n1 = len(short.run.rt.state_names) + 1
    floor = matvec_floor(n1, n_int) / n_int
    ns = 1e9 * per_s_exact * t_exact / n_int
    shutil.rmtree(env["BONDGRAPH_CACHE"], ignore_errors=True)

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, numpy {np.__version__}")
    print(f"case: pwm_braking.yaml, f_pwm = 25.6 kHz, duty 0.5, {t_exact} s = {n_int} "
          f"intervals; {doc['stats']['n_mode_switches']} mode switches; energy residual "
          f"{doc['energy']['relative_residual']:.1e} relative; statistics of "
          f"{len(doc['mean'])} signals\n")
    print(f"{'engine':<58} {'s per sim s':>12} {'ratio':>10}")
    print(f"{'bg simulate --json: stats.solve_seconds (statistics included)':<58} "
          f"{per_s_exact:>12.4g} {1.0:>10.1f}")
    print(f"{'baseline: solve_ivp(Radau) on A x + b, restarted per edge':<58} "
          f"{np.median(R[:, 1]):>12.4g} {np.median(R[:, 1]) / per_s_exact:>10.0f}")
    print(f"{'ngspice-39 (trapezoidal, harness step)':<58} {np.median(R[:, 3]):>12.4g} "
          f"{np.median(R[:, 3]) / per_s_exact:>10.0f}")
    print("\nrounds, s per simulated s: exact (median of 3 processes) | baseline | exact | "
          "ngspice | exact")
    for r in rounds:
        print("   " + " | ".join(f"{v:.4g}" for v in r[:5]))
    print(f"\nexact engine vs baseline: {ratio_base:,.0f}x (median of per-round ratios; "
          f"target >= 2,000x); vs ngspice: {ratio_ng:,.0f}x")
    print(f"whole bg simulate --json process, warm: {warm_wall:.3f} s (median; target < 0.3 s);"
          f" cold (empty mode cache): {cold_wall:.2f} s")
    print(f"first call in a process vs repeated calls: {first_ratio:.2f}x (target <= 1.5x) "
          f"[{'; '.join(', '.join(f'{v * 1e3:.1f}' for v in f) for f in firsts)} ms]")
    print(f"cost per interval: {ns:.0f} ns; floor (one {n1}x{n1} matrix-vector product, "
          f"compiled): {1e9 * floor:.1f} ns ({ns / (1e9 * floor):.0f}x the floor)")
    print(f"states vs tight Radau (rtol 1e-12) after {t_short} s: max relative difference "
          f"{rel.max():.2e} (target 1e-8)")


if __name__ == "__main__":
    main()
