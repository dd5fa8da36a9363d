"""Benchmark: averaged models (``simulate(averaged=True)``) against the switching models.

Accuracy, on ``models/pwm_braking.yaml`` (the knee's braking circuit: theta_k = 0.6 rad,
omega_k = 1.025795 rad/s, C_uc = 10 F, R_on = 0.01 ohm, V_f = 0.7 V, R_d = 0.025 ohm),
over f_pwm from 100 Hz to 25.6 kHz, three duties and two capacitor voltages: the mean
coil current, the mean power into the capacitor and the efficiency over the window
0.05-0.1 s, averaged model against the switching model on the exact engine, tabulated
against ``f_pwm * tau_e`` (``tau_e = Lm/Rm``). ``--plot FILE.png`` draws the errors.

Speed, in the same run: 1 s of ``pwm_braking.yaml`` at 25.6 kHz (switching: exact
engine) and of ``pwm_swing.yaml`` at its 6.4 kHz (switching: the stiff engine, over a
shorter span, scaled), against their averaged models (``solve_seconds``).

Usage: ``python bench/bench_averaged.py [--quick] [--plot FILE.png]``
"""
from __future__ import annotations

import argparse
import os
import platform
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from bondgraph import load, simulate  # noqa: E402

BRAKING = dict(theta_k=0.6, omega_k=1.025795, C_uc=10.0, R_on=0.01, V_f=0.7, R_d=0.025)
WINDOW = (0.05, 0.1)


def _figures(res):
    ws = res.over()
    eff = res.efficiency()
    return ws.mean["Lm.f"], ws.mean["Cuc.p"], (eff or {}).get("efficiency")


def accuracy(freqs, duties, volts):
    spec = load(os.path.join(ROOT, "models", "pwm_braking.yaml"))
    vals = simulate(spec, 1e-6, samples=2).run.rt
    p = dict(zip(vals.parameter_names, simulate(spec, 1e-6, samples=2).run.p))
    tau_e = p["Lm"] / p["Rm"]
    rows = []
    for f in freqs:
        for d in duties:
            for v in volts:
                over = {**BRAKING, "f_pwm": f, "duty": d, "V_uc0": v}
                sw = simulate(spec, WINDOW[1], overrides=over, window=WINDOW, solver="exact")
                av = simulate(spec, WINDOW[1], overrides=over, window=WINDOW, averaged=True)
                (i_s, p_s, e_s), (i_a, p_a, e_a) = _figures(sw), _figures(av)
                dcm = "DCM" if "discontinuous" in av.run.describe(av.modes[av.mode_index[-1]]) \
                    else "CCM"
                rows.append((f, f * tau_e, d, v, i_s, i_a, p_s, p_a, e_s, e_a, dcm,
                             av.over().ledger.relative_residual()))
    return tau_e, rows


def speed(quick):
    out = []
    spec = load(os.path.join(ROOT, "models", "pwm_braking.yaml"))
    over = {"f_pwm": 25600.0}
    simulate(spec, 0.01, overrides=over, samples=2)
    simulate(spec, 0.01, overrides=over, samples=2, averaged=True)
    sw = min(simulate(spec, 1.0, overrides=over, samples=2).stats["solve_seconds"]
             for _ in range(3))
    av = min(simulate(spec, 1.0, overrides=over, samples=2, averaged=True)
             .stats["solve_seconds"] for _ in range(3))
    out.append(("pwm_braking.yaml, 25.6 kHz, 1 s", "exact", sw, av))
    spec = load(os.path.join(ROOT, "models", "pwm_swing.yaml"))
    span = 0.002 if quick else 0.01
    simulate(spec, 0.001, samples=2)
    sw = simulate(spec, span, samples=2).stats["solve_seconds"] / span
    av = min(simulate(spec, 1.0, samples=2, averaged=True).stats["solve_seconds"]
             for _ in range(2))
    out.append((f"pwm_swing.yaml, 6.4 kHz, 1 s (switching over {span:g} s, scaled)",
                "stiff", sw, av))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer cases, shorter spans")
    ap.add_argument("--plot", metavar="FILE.png", help="draw the errors against f*tau_e")
    args = ap.parse_args(argv)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, numpy {np.__version__}")
    freqs = [100.0, 1600.0, 25600.0] if args.quick else [100.0, 400.0, 1600.0, 6400.0, 25600.0]
    duties = [0.5] if args.quick else [0.25, 0.5, 0.75]
    volts = [5.0] if args.quick else [5.0, 12.0]
    tau_e, rows = accuracy(freqs, duties, volts)
    print(f"\naccuracy: pwm_braking.yaml, window {WINDOW[0]:g}-{WINDOW[1]:g} s, "
          f"tau_e = Lm/Rm = {tau_e * 1e6:.3g} us; averaged against switching (exact engine), "
          "relative errors (efficiency: absolute, in points)")
    print(f"{'f_pwm':>8} {'f*tau_e':>8} {'duty':>5} {'V_uc0':>5} {'mean i (A)':>11} "
          f"{'err i':>8} {'P into C (W)':>12} {'err P':>8} {'eff':>7} {'err eff':>8} cond. "
          "ledger")
    for f, ft, d, v, i_s, i_a, p_s, p_a, e_s, e_a, dcm, led in rows:
        print(f"{f:8.0f} {ft:8.3g} {d:5.2f} {v:5.1f} {i_s:11.5g} {(i_a - i_s) / i_s:+8.2%} "
              f"{p_s:12.5g} {(p_a - p_s) / p_s:+8.2%} {e_s:7.4f} {100 * (e_a - e_s):+8.3f} "
              f"{dcm:>5} {led:.1e}")
    top = [r for r in rows if r[0] == max(freqs)]
    worst = max(max(abs((r[5] - r[4]) / r[4]), abs((r[7] - r[6]) / r[6]),
                    abs((r[9] - r[8]) / r[8])) for r in top)
    print(f"largest relative error at {max(freqs):g} Hz (target 2 %): {worst:.3%}")
    print("\nspeed (solve_seconds per simulated second)")
    print(f"{'case':<62} {'switching':>10} {'averaged':>10} {'ratio':>8}")
    for name, eng, sw, av in speed(args.quick):
        print(f"{name:<62} {sw:10.4g} {av:10.4g} {sw / av:8.3g}x   (switching on {eng})")
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(7, 4.5))
        R = np.array([r[:10] for r in rows], dtype=float)
        for col, lab in ((5, "mean current"), (7, "power into C"), (9, "efficiency")):
            ax.loglog(R[:, 1], np.abs((R[:, col] - R[:, col - 1]) / R[:, col - 1]) + 1e-12,
                      "o", label=lab)
        ax.axhline(0.02, color="k", lw=0.8, ls="--")
        ax.set_xlabel("f_pwm * tau_e")
        ax.set_ylabel("|averaged - switching| / switching")
        ax.legend()
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
