#!/usr/bin/env python3
"""Time ngspice on the PWM-braking reference circuit (tests/reference/ngspice.py).

Default case: 25.6 kHz, 50 % duty, 0.1 s simulated, emf = 15 V, V_uc0 = 12 V, other parameters at
the harness defaults (Rm = 1.6 ohm, Lm = 3.29e-4 H, R_on = 0.05 ohm, V_f = 0.7 V, R_d = 0.01 ohm,
C_uc = 10 F).  Prints ngspice's wall time (subprocess, including start-up and raw-file writing),
the time per simulated second, ngspice's own analysis time and step counts, and the window means.

    python bench/bench_ngspice.py [--f-pwm 25600] [--duty 0.5] [--t-end 0.1] [--repeat 3]

Standalone: does not import ``bondgraph``.  Other bench scripts can reuse the harness with
``sys.path.insert(0, repo_root); from tests.reference.ngspice import run_braking``.
"""

from __future__ import annotations

import argparse
import os
import sys

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO_ROOT not in sys.path:
    sys.path.insert(0, REPO_ROOT)

from tests.reference.ngspice import run_braking  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--f-pwm", type=float, default=25600.0, help="PWM frequency, Hz")
    ap.add_argument("--duty", type=float, default=0.5)
    ap.add_argument("--t-end", type=float, default=0.1, help="simulated time, s")
    ap.add_argument("--emf", type=float, default=15.0, help="back-EMF keq*omega, V")
    ap.add_argument("--vuc0", type=float, default=12.0, help="initial capacitor voltage, V")
    ap.add_argument("--repeat", type=int, default=3, help="runs per variant (best is reported)")
    ap.add_argument("--max-step-div", type=float, default=None,
                    help="also time a run with max_step = T/N (harness default: T/200)")
    args = ap.parse_args(argv)

    case = dict(emf=args.emf, f_pwm=args.f_pwm, duty=args.duty, V_uc0=args.vuc0,
                t_end=args.t_end)
    print(f"ngspice PWM-braking benchmark: f_pwm = {args.f_pwm:g} Hz, duty = {args.duty:g}, "
          f"t_end = {args.t_end:g} s, emf = {args.emf:g} V, V_uc0 = {args.vuc0:g} V")
    variants = [("minimal netlist", dict(probes=False)), ("with current probes", dict(probes=True))]
    if args.max_step_div:
        variants.append((f"minimal netlist, max_step = T/{args.max_step_div:g}",
                         dict(probes=False, max_step=1.0 / (args.f_pwm * args.max_step_div))))
    for label, extra in variants:
        runs = [run_braking(**extra, **case) for _ in range(max(1, args.repeat))]
        best = min(runs, key=lambda r: r["wall_seconds"])
        st = best["ngspice_stats"]
        walls = ", ".join(f"{r['wall_seconds']:.3f}" for r in runs)
        print(f"\n[{label}]")
        print(f"  wall time          : {best['wall_seconds']:.3f} s (best of {len(runs)}: {walls})")
        print(f"  per simulated s    : {best['wall_seconds'] / args.t_end:.3f} s/s")
        if "tran_seconds" in st:
            print(f"  ngspice tran time  : {st['tran_seconds']:.3f} s (rusage)")
        if "accepted_points" in st:
            print(f"  time points        : {st['accepted_points']:.0f} accepted, "
                  f"{st.get('rejected_points', 0):.0f} rejected, "
                  f"{st.get('tran_iterations', 0):.0f} Newton iterations, "
                  f"{st.get('equations', 0):.0f} equations")
        t0, t1 = best["window"]
        print(f"  window [{t0:.6g}, {t1:.6g}] s: mean i = {best['mean_current']:.6f} A, "
              f"P_emf = {best['mean_power_emf']:.6f} W, P_cap = {best['mean_power_cap']:.6f} W, "
              f"efficiency = {best['efficiency']:.6f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
