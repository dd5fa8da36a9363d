"""Benchmark: PWM braking (models/pwm_braking.yaml), 25.6 kHz, 50 % duty.

Everything is measured in this one run, on this machine:

- the exact piecewise-affine engine over 1.0 s (51,200 switching intervals);
- the stiff engine (Radau per mode, same event logic), over a shorter span, scaled;
- a baseline that restarts ``scipy.integrate.solve_ivp(Radau)`` at every PWM edge with
  terminal events for the diodes (the obvious scipy approach), shorter span, scaled;
- ngspice on the same circuit for 0.1 s (Debian's ngspice, tests/reference/ngspice.py), at the
  reference harness's max step T/200 (the target's baseline) and, for transparency, at T/20;
- agreement of the exact engine with a tight-tolerance Radau run (the baseline at rtol 1e-12);
- the whole ``bg simulate`` command, cold (empty mode cache) and warm (median of 3); the
  exact engine's compiled kernel is built beforehand (``python -m solvers.build_kernel``).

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
from bondgraph.hybrid import hybrid_system, switched_model  # noqa: E402
from tests.reference.ngspice import run_braking  # noqa: E402

MODEL = os.path.join(ROOT, "models", "pwm_braking.yaml")
OVER = {"f_pwm": 25600.0, "duty": 0.5}
ROUNDS = 5


def radau_restart_baseline(system, t_end, x0, rtol, atol):
    """solve_ivp(Radau) restarted at every PWM edge; diodes as terminal events."""
    times, states = system.schedule(0.0, t_end)
    n = system.n_dynamic
    auto = [i for i, c in enumerate(system.controlled) if not c]
    ctrl = [i for i, c in enumerate(system.controlled) if c]
    key = [False] * system.n_switches
    x = np.array(x0, float)
    nfev = 0

    def consistent(key, t, x):
        for _ in range(4 * len(auto) + 2):
            mode = system.mode(tuple(key))
            bad = [g for g in mode.guards if g.direction * float(g.fun(t, x)) > 1e-9]
            if not bad:
                return key
            for g in bad:
                key[g.switch] = not key[g.switch]
        raise RuntimeError(f"baseline: no consistent mode at t={t}")

    edges = list(times[1:]) + [t_end]
    for k, t_next in enumerate(edges):
        t = times[k] if k < len(times) else t_end
        for i, c in zip(ctrl, states[min(k, len(states) - 1)]):
            key[i] = bool(c)
        key = consistent(key, t, x)
        while t < t_next:
            mode = system.mode(tuple(key))
            events = []
            for g in mode.guards:
                ev = (lambda tt, y, g=g: g.fun(tt, y))
                ev.terminal, ev.direction = True, g.direction
                events.append(ev)
            sol = solve_ivp(mode.rhs, (t, t_next), x, method="Radau", jac=mode.jac,
                            rtol=rtol, atol=atol, events=events or None)
            nfev += sol.nfev
            x, t = sol.y[:, -1], sol.t[-1]
            if sol.status == 1:
                for j, te in enumerate(sol.t_events):
                    if len(te):
                        key[mode.guards[j].switch] = not key[mode.guards[j].switch]
                key = consistent(key, t, x)
    return x, nfev


def time_command(args, env):
    t0 = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True, env=env)
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr)
    return dt, json.loads(proc.stdout)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="shorter spans for a smoke run")
    a = ap.parse_args()
    spec = load(MODEL)
    t_exact = 0.1 if a.quick else 1.0
    t_short = 0.002 if a.quick else 0.01

    sm = switched_model(spec)
    p = sm.parameter_vector(OVER)
    system = hybrid_system(sm, p)
    x0 = sm.initial_state(p)
    t_ng = 0.02 if a.quick else 0.1
    value = dict(zip(sm.table.names, p))
    braking = dict(emf=value["keq"] * value["omega_k"], f_pwm=OVER["f_pwm"], duty=OVER["duty"],
                   V_uc0=value["V_uc0"], t_end=t_ng, probes=False, R_leak=value["R_leak"])

    def exact_run(n=3):
        """Median solve time of ``n`` runs (short runs: one alone is at the mercy of a
        scheduler hiccup; the baselines run for seconds and average that out)."""
        return float(np.median([simulate(spec, t_exact, overrides=OVER, solver="exact",
                                         n_samples=None).stats["solve_seconds"]
                                for _ in range(n)]))

    def baseline_run():
        t0 = time.perf_counter()
        radau_restart_baseline(system, t_short, x0, 1e-8, 1e-10)
        return time.perf_counter() - t0

    simulate(spec, 0.001, overrides=OVER, solver="exact", n_samples=None)   # kernel + modes
    ex = simulate(spec, t_exact, overrides=OVER, solver="exact", n_samples=None)
    # Paired rounds: this shared VM switches between a fast and a ~2x slower state for
    # seconds at a time, so each ratio compares runs made back to back in one round.
    rounds = []
    for _ in range(ROUNDS):
        e1 = exact_run() / t_exact
        base = baseline_run() / t_short
        e2 = exact_run() / t_exact
        ng = run_braking(**braking)["wall_seconds"] / t_ng
        e3 = exact_run() / t_exact
        rounds.append((e1, base, e2, ng, e3))
    R = np.array(rounds)
    ratio_base = np.median(R[:, 1] / (0.5 * (R[:, 0] + R[:, 2])))   # the exact runs around it
    ratio_ng = np.median(R[:, 3] / (0.5 * (R[:, 2] + R[:, 4])))
    per_s_exact = float(np.median(R[:, [0, 2, 4]]))
    per_s_base, per_s_ng = float(np.median(R[:, 1])), float(np.median(R[:, 3]))
    rows = [("exact engine", t_exact, per_s_exact * t_exact, per_s_exact)]
    st = simulate(spec, t_short, overrides=OVER, solver="stiff", n_samples=None)
    rows.append(("stiff engine (Radau per mode)", t_short, st.stats["solve_seconds"],
                 st.stats["solve_seconds"] / t_short))
    rows.append(("baseline: solve_ivp(Radau) restarted per edge", t_short, per_s_base * t_short,
                 per_s_base))
    rows.append(("ngspice (trapezoidal, max step T/200)", t_ng, per_s_ng * t_ng, per_s_ng))
    # coarser: the largest max step whose window means still agree with the closed form to
    # ~5e-6 (tests/reference/ngspice.py); reported for transparency, the target uses T/200
    ng20 = run_braking(**braking, max_step=1.0 / OVER["f_pwm"] / 20)["wall_seconds"]
    rows.append(("ngspice (trapezoidal, max step T/20)", t_ng, ng20, ng20 / t_ng))

    # agreement: exact engine vs tight Radau over the short span
    short = simulate(spec, t_short, overrides=OVER, solver="exact", n_samples=None)
    tight, _ = radau_restart_baseline(system, t_short, x0, 1e-12, 1e-14)
    n = len(sm.x)
    xe = np.array([short[name][-1] for name in sm.state_names])
    rel = np.abs(xe - tight[:n]) / np.maximum(np.abs(tight[:n]), 1e-300)

    # the whole command, cold (empty mode cache) and warm
    env = dict(os.environ)
    env["BONDGRAPH_CACHE"] = tempfile.mkdtemp(prefix="bgcache-")
    cmd = [shutil.which("bg") or "bg", "simulate", MODEL, "--set", "f_pwm=25600",
           "--set", "duty=0.5", "--t-end", str(t_exact), "--json"]
    cold, _ = time_command(cmd, env)
    warms = []
    for _ in range(3):
        w, doc = time_command(cmd, env)
        warms.append(w)
    warm = float(np.median(warms))
    shutil.rmtree(env["BONDGRAPH_CACHE"], ignore_errors=True)

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, numpy {np.__version__}")
    print(f"case: pwm_braking.yaml, f_pwm = 25.6 kHz, duty 0.5; exact run over {t_exact} s = "
          f"{int(t_exact * 25600)} periods, {ex.stats['n_mode_switches']} mode switches, "
          f"{ex.stats['n_events_located']} events located; energy residual "
          f"{ex.ledger.relative_residual():.1e} relative\n")
    print(f"{'engine':<48} {'span s':>8} {'wall s':>10} {'s per sim s':>12} {'ratio':>10}")
    for name, span, wall, per in rows:
        print(f"{name:<48} {span:>8g} {wall:>10.4g} {per:>12.4g} {per / per_s_exact:>10.1f}")
    print("\n(ratio: seconds per simulated second over the exact engine's median; short spans "
          "are scaled per simulated second; medians over the rounds below)")
    print("rounds, s per simulated s: exact (median of 3) | baseline | exact | ngspice T/200 | "
          "exact")
    for r in rounds:
        print("   " + " | ".join(f"{v:.4g}" for v in r))
    print(f"exact engine vs baseline: {ratio_base:,.0f}x faster (median of per-round ratios; "
          f"target >= 2,000x); vs ngspice: {ratio_ng:,.0f}x (target >= 1,000x)")
    print(f"states vs tight Radau (rtol 1e-12) after {t_short} s: max relative difference "
          f"{rel.max():.2e} (target 1e-8)  [{', '.join(f'{s}={r:.1e}' for s, r in zip(sm.state_names, rel))}]")
    print(f"bg simulate {t_exact} s: cold {cold:.2f} s (empty mode cache; target < 3 s), warm "
          f"{warm:.2f} s (median of {', '.join(f'{w:.2f}' for w in warms)}; target < 1 s); "
          f"efficiency {doc['efficiency']['efficiency']:.4f}")
    print("(both with the compiled kernel already built: python -m solvers.build_kernel, once "
          "per machine)")


if __name__ == "__main__":
    main()
