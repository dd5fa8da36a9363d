"""Benchmark: the full nonlinear knee (models/pwm_swing.yaml) on the stiff engine, Radau
against the compiled exponential Rosenbrock segments (``--method EXPRB``).

Measured in this one run, on this machine, in one process (warm: modes derived and the
compiled kernels loaded before timing):

- ``stats.solve_seconds`` per simulated second at 6.4 kHz, window statistics of every
  signal included: Radau as ``bg simulate --solver stiff`` runs it (rtol 1e-9, atol
  1e-11, over a shorter span, scaled) and EXPRB at the same tolerances;
- agreement with Radau at rtol 1e-12 over the short span (knee angle, knee momentum,
  capacitor energy) and the energy residual relative to the energy supplied;
- at 25.6 kHz, the cost per switching interval of EXPRB on pwm_swing beside the exact
  (linear) engine's on pwm_braking.yaml.

Usage: ``python bench/bench_nonlinear.py [--span S] [--radau-span S]``
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from bondgraph import load, simulate  # noqa: E402

SWING = os.path.join(ROOT, "models", "pwm_swing.yaml")
BRAKING = os.path.join(ROOT, "models", "pwm_braking.yaml")


def timed(spec, t_end, **kw):
    res = simulate(spec, t_end=t_end, samples=2, **kw)
    if not res.success:
        raise RuntimeError(res.message)
    return res, res.stats["solve_seconds"]


def residual(res):
    led = res.ledger
    return abs(led.residual) / sum(abs(v) for v in led.supplied.values())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--span", type=float, default=0.2, help="EXPRB span (s)")
    ap.add_argument("--radau-span", type=float, default=0.01, help="Radau span (s)")
    args = ap.parse_args()
    spec = load(SWING)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}")
    # warm: modes derived, kernels loaded
    timed(spec, 0.002, solver="stiff", method="EXPRB")
    timed(spec, 0.002, solver="stiff", method="Radau")

    rows = []
    r_rad, s_rad = timed(spec, args.radau_span, solver="stiff", method="Radau")
    r_ref, _ = timed(spec, args.radau_span, solver="stiff", method="Radau", rtol=1e-12,
                     atol=1e-15)
    r_fast_short, _ = timed(spec, args.radau_span, solver="stiff", method="EXPRB")
    r_fast, s_fast = timed(spec, args.span, solver="stiff", method="EXPRB")
    per_rad, per_fast = s_rad / args.radau_span, s_fast / args.span
    rows.append(("Radau (stiff engine today)", args.radau_span, s_rad, per_rad,
                 r_rad.stats["steps"], residual(r_rad)))
    rows.append(("EXPRB (compiled segments)", args.span, s_fast, per_fast,
                 r_fast.stats["steps"], residual(r_fast)))
    print("\npwm_swing.yaml at 6.4 kHz, rtol 1e-9, atol 1e-11, window statistics included")
    print(f"{'engine':28s} {'span s':>8s} {'solve s':>9s} {'s per s':>9s} {'steps':>7s} "
          f"{'residual':>9s}")
    for name, span, s, per, steps, res in rows:
        print(f"{name:28s} {span:8.3g} {s:9.3f} {per:9.3f} {steps:7d} {res:9.1e}")
    print(f"speed-up of EXPRB over Radau: {per_rad / per_fast:.0f}x (target 400x: "
          f"0.25 s per simulated second)")
    print(f"\nagreement with Radau at rtol 1e-12 over {args.radau_span} s:")
    for name in ("theta_k", "p_Jk", "Cuc.E"):
        ref = r_ref.final[name]
        print(f"  {name:8s} EXPRB {abs(r_fast_short.final[name] - ref) / abs(ref):.1e}   "
              f"Radau 1e-9 {abs(r_rad.final[name] - ref) / abs(ref):.1e}")

    # cost per interval at 25.6 kHz against the linear engine
    span = min(args.span, 0.05)
    over = {"f_pwm": 25600.0}
    timed(spec, 0.001, solver="stiff", method="EXPRB", overrides=over)
    r_nl, s_nl = timed(spec, span, solver="stiff", method="EXPRB", overrides=over)
    braking = load(BRAKING)
    timed(braking, 0.01, overrides=over)
    r_lin, s_lin = timed(braking, span, overrides=over)
    n_int = 2 * 25600.0 * span
    print(f"\ncost per interval at 25.6 kHz over {span} s: EXPRB on pwm_swing "
          f"{1e9 * s_nl / n_int:.0f} ns, exact engine on pwm_braking {1e9 * s_lin / n_int:.0f} ns "
          f"({s_nl / s_lin:.0f}x)")


if __name__ == "__main__":
    main()
