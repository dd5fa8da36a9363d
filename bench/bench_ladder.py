"""Benchmark: the exact engine against the stiff engine as the state count grows.

A PWM-chopped source drives an R-L-C ladder of ``k`` sections (``2k`` states). The exact
engine propagates the quadratic basis ``vech([x, 1][x, 1]^T)`` for the ledger and the
statistics, ``(n + 1)(n + 2)/2`` entries, so its cost grows like a power of ``n`` that the
stiff engine's does not. Both run the same model, in this process, over two spans; the
difference of the two spans gives the cost per simulated second (the slope), the rest is
set-up (mode derivation excluded: every mode is compiled before the timing).

Prints, per size: seconds per simulated second and set-up of each engine, their ratio, and
the crossover, which ``solvers.hybrid.EXACT_MAX_STATES`` (``engine="auto"``) follows.

Usage: ``python bench/bench_ladder.py [--sizes 2,4,8,12,16,20,24] [--f 10000] [--periods 120]``
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from bondgraph import Model, simulate  # noqa: E402
from bondgraph.compiler import Compiler  # noqa: E402


def pwm_ladder(k, f=1e4, duty=0.5):
    """A PWM-switched source into ``k`` R-L-C sections, with a load resistor at the end."""
    m = Model(f"pwm_ladder{k}")
    m.parameters(V=10.0, R=0.5, L=1e-3, C=1e-5, Rl=5.0, f=f, d=duty)
    m.switch("Q", "pwm", frequency="f", duty="d")
    m.Se("V", "V", at="src")
    m.junction0("src")
    m.junction1("Q", switch="Q", between=("src", "n"))
    m.junction0("n")
    m.R("Rs", "R", at="n")                   # keeps the chopped node defined when Q is off
    prev = "n"
    for i in range(k):
        m.junction1(f"j{i}", between=(prev, f"c{i}"))
        m.R(f"R{i}", "R", at=f"j{i}")
        m.I(f"L{i}", "L", at=f"j{i}")
        m.junction0(f"c{i}")
        m.C(f"C{i}", "C", at=f"c{i}")
        prev = f"c{i}"
    m.R("Rl", "Rl", at=prev)
    return m.spec()


def timed(spec, t_end, solver, compiler):
    t0 = time.perf_counter()
    res = simulate(spec, t_end, solver=solver, samples=3, compiler=compiler)
    wall = time.perf_counter() - t0
    assert res.success, res.message
    assert res.stats["engine"] == solver, res.stats["engine"]
    led = res.ledger
    return res.stats["solve_seconds"], wall, abs(led.residual) / led.scale


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="1,2,3,4,6,8,10,12,16")
    ap.add_argument("--f", type=float, default=1e4, help="PWM frequency (Hz)")
    ap.add_argument("--periods", type=int, default=120, help="the longer span, in periods")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    T = 1.0 / args.f
    short, long_ = T * args.periods / 4, T * args.periods
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, numpy {np.__version__}")
    print(f"case: PWM-chopped source into an R-L-C ladder, {args.f:g} Hz, spans "
          f"{short:g} s and {long_:g} s, statistics of every signal included\n")
    print(f"{'states':>6} {'exact s/s':>10} {'set-up':>8} {'stiff s/s':>10} {'set-up':>8} "
          f"{'stiff/exact':>11} {'residual exact':>15} {'stiff':>8}")
    rows = []
    for k in sizes:
        spec = pwm_ladder(k, f=args.f)
        comp = Compiler(disk=False)
        simulate(spec, 2 * T, solver="exact", samples=3, compiler=comp)   # derive every mode
        simulate(spec, 2 * T, solver="stiff", samples=3, compiler=comp)
        out = {}
        for solver in ("exact", "stiff"):
            a = min(timed(spec, short, solver, comp)[0] for _ in range(2))
            b, _, resid = min(timed(spec, long_, solver, comp) for _ in range(2))
            slope = max((b - a) / (long_ - short), 0.0)
            out[solver] = (slope, max(a - slope * short, 0.0), resid)
        n = 2 * k
        ratio = out["stiff"][0] / out["exact"][0] if out["exact"][0] > 0 else float("inf")
        rows.append((n, ratio))
        print(f"{n:>6} {out['exact'][0]:>10.3g} {out['exact'][1]:>8.3g} {out['stiff'][0]:>10.3g} "
              f"{out['stiff'][1]:>8.3g} {ratio:>11.3g} {out['exact'][2]:>15.2g} "
              f"{out['stiff'][2]:>8.2g}", flush=True)
    faster = [n for n, r in rows if r >= 1.0]
    slower = [n for n, r in rows if r < 1.0]
    print()
    if slower and faster:
        print(f"the exact engine is faster per simulated second up to {max(faster)} "
              f"states; the stiff engine from {min(slower)} states")
    elif slower:
        print(f"the stiff engine is faster at every size measured (from {min(slower)} states)")
    else:
        print(f"the exact engine is faster at every size measured (up to {max(faster)} states)")
    from solvers.hybrid import EXACT_MAX_STATES
    print(f"solvers.hybrid.EXACT_MAX_STATES = {EXACT_MAX_STATES} (auto picks stiff above it)")


if __name__ == "__main__":
    main()
