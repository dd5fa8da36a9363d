"""Micro-benchmark: the exact engine's compiled kernel alone, on the PWM braking case.

Runs ``models/pwm_braking.yaml`` (25.6 kHz, duty 0.5) once over ``--span`` seconds,
records the arguments of the kernel's last call (every mode is derived by then, so it
runs to the end without returning to Python), and replays that call ``--reps`` times
on fresh copies. Prints the minimum and median time per call and per PWM interval:
no mode derivation, schedule or table set-up, only the hot loop (``solve_seconds`` of
a run adds those). The machine is shared: compare minima taken in the same minute.

Usage: ``python bench/bench_kernel.py [--span 1.0] [--reps 30]``
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from bondgraph import load, simulate  # noqa: E402
from solvers.exact import engine as exact  # noqa: E402

MODEL = os.path.join(ROOT, "models", "pwm_braking.yaml")
OVER = {"f_pwm": 25600.0, "duty": 0.5}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--span", type=float, default=1.0, help="simulated seconds")
    ap.add_argument("--reps", type=int, default=30, help="replays of the last kernel call")
    args = ap.parse_args(argv)
    model = load(MODEL)
    simulate(model, t_end=0.01, overrides=OVER, solver="exact")   # warm
    run = exact.kernel_run()
    last = {}

    def recording(*a):
        last["args"] = [x.copy() for x in a]
        return run(*a)

    get = exact.kernel_run
    exact.kernel_run = lambda: recording
    try:
        res = simulate(model, t_end=args.span, overrides=OVER, solver="exact")
    finally:
        exact.kernel_run = get
    times = []
    for _ in range(args.reps):
        a = [x.copy() for x in last["args"]]
        t0 = time.perf_counter()
        run(*a)
        times.append(time.perf_counter() - t0)
    n = int(res.stats["steps"])
    tmin, tmed = min(times), float(np.median(times))
    print(f"kernel replay over {args.span:g} s ({n} intervals), {args.reps} reps: "
          f"min {1e3 * tmin:.2f} ms, median {1e3 * tmed:.2f} ms; "
          f"{1e9 * tmin / n:.0f} ns per interval (min)")


if __name__ == "__main__":
    main()
