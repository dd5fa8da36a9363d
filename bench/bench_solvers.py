"""Benchmark of the hybrid engines on a 2-state affine PWM circuit.

Circuit: source V with series R and L; a PWM-driven switch S shorts the
node after L to ground; when S is open the inductor current charges the
capacitor C through a diode D (a boost stage, like PWM braking of a DC
motor into an ultracapacitor). States ``[i_L, v_C, E_src, E_R]``: the two
dynamic states plus the integrals of the source power ``V i`` and the Joule
loss ``R i^2``.

Two cases: ``v0 = 0`` (the diode conducts in every off phase: only PWM
edges) and ``v0 = 30 V`` (discontinuous conduction: the diode turns off
once per period, a located guard crossing).

Timed, in one run: the exact engine over the full span, the stiff engine
and the baseline (``scipy.integrate.solve_ivp(Radau)`` restarted at every
PWM edge, with an event for the diode) over a shorter span, scaled per
simulated second.

Usage::

    python bench/bench_solvers.py [--t-end 1.0] [--short 0.02]
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from solvers import Guard, HybridSystem, Mode, pwm_schedule, simulate_hybrid  # noqa: E402

P = dict(L=3.29e-4, R=1.6, V=10.0, C=1.0, f=25.6e3, duty=0.5)


def boost_system(p=P):
    """HybridSystem of the benchmark circuit (switch 0: S controlled, 1: D diode)."""
    L, R, V, C = p["L"], p["R"], p["V"], p["C"]
    Q = np.zeros((2, 2, 2))
    Q[1, 0, 0] = R
    Lk = np.array([[V, 0.0], [0.0, 0.0]])
    quad = (Q, Lk, np.zeros(2))

    def mode(key, A, b, guards):
        A, b = np.asarray(A, float), np.asarray(b, float)

        def rhs(t, z):
            x = z[:2]
            return np.array([*(A @ x + b), V * x[0], R * x[0] ** 2])

        def jac(t, z):
            J = np.zeros((4, 4))
            J[:2, :2] = A
            J[2, 0] = V
            J[3, 0] = 2 * R * z[0]
            return J
        return Mode(key, rhs, jac, tuple(guards), affine=(A, b), quadratic=quad)

    def g(c, d, direction, name):
        c = np.asarray(c, float)
        return Guard(1, lambda t, z: float(c @ z[:2] + d), direction, c=c, d=d, name=name)

    modes = {
        (True, False): mode((True, False), [[-R / L, 0], [0, 0]], [V / L, 0],
                            [g([0, -1], 0.0, +1, "D forward (v_C < 0)")]),
        (True, True): mode((True, True), [[-R / L, 0], [0, 0]], [V / L, 0],
                           [g([0, 0], -1.0, -1, "D would short C")]),
        (False, True): mode((False, True), [[-R / L, -1 / L], [1 / C, 0]], [V / L, 0],
                            [g([1, 0], 0.0, -1, "D off at i=0")]),
        (False, False): mode((False, False), [[0, 0], [0, 0]], [0, 0],
                             [g([1, 0], 0.0, +1, "D on: current"),
                              g([0, -1], V, +1, "D on: V > v_C")]),
    }
    return HybridSystem(n_states=4, n_dynamic=2, controlled=[True, False], mode=modes,
                        schedule=pwm_schedule(p["f"], p["duty"]), switch_names=["S", "D"])


def baseline(system, t_end, x0, p=P):
    """solve_ivp(Radau) restarted at every PWM edge, diode events located by scipy."""
    times, states = system.schedule(0.0, t_end)
    times = np.append(times[1:], t_end)
    key = (bool(states[0][0]), False)
    t, x, n_ev = 0.0, np.array(x0, float), 0
    sw = np.array([bool(s[0]) for s in states[1:]] + [bool(states[-1][0])])
    for k, t_next in enumerate(times):
        while t < t_next:
            mode = system.mode(key)
            evs = []
            for gd in mode.guards:
                def ev(tt, z, gd=gd):
                    return gd.fun(tt, z)
                ev.terminal, ev.direction = True, gd.direction
                evs.append(ev)
            sol = solve_ivp(mode.rhs, (t, t_next), x, method="Radau", jac=mode.jac,
                            rtol=1e-8, atol=1e-10, events=evs)
            t, x = sol.t[-1], sol.y[:, -1]
            hit = [j for j, te in enumerate(sol.t_events) if te.size]
            if sol.status == 1 and hit:
                n_ev += 1
                key = (key[0], not key[1])
                # the guard may fire again at once from the new mode (scipy's own
                # restart handling); nudge past it like a typical hand-written loop
            else:
                break
        key = (bool(sw[k]), key[1])
        # make the diode consistent after the edge (same rule as the engines)
        if key == (True, True):
            key = (True, False)
        elif key == (False, False) and x[0] > 0:
            key = (False, True)
    return x, n_ev


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=1.0, help="exact engine span (s)")
    ap.add_argument("--short", type=float, default=0.02,
                    help="span for the stiff engine and the baseline (s), scaled to 1 s")
    ap.add_argument("--repeat", type=int, default=5, help="exact engine: best of N runs")
    args = ap.parse_args()
    system = boost_system()
    n_int = int(round(args.t_end * P["f"] * 2))
    print(f"circuit: L={P['L']} H, R={P['R']} ohm, V={P['V']} V, C={P['C']} F, "
          f"{P['f'] / 1e3:g} kHz, duty {P['duty']:.0%}; exact span {args.t_end} s "
          f"= {n_int} switching intervals")
    # JIT warm-up (numba compilation, cached on disk after the first run)
    t = time.perf_counter()
    simulate_hybrid(system, (0.0, 1e-4), np.zeros(4), engine="exact")
    print(f"warm-up (JIT compile or cache load): {time.perf_counter() - t:.2f} s\n")
    rows = []
    for v0 in (0.0, 30.0):
        x0 = np.array([0.0, v0, 0.0, 0.0])
        t_exact = np.inf
        for _ in range(args.repeat):               # best of a few (shared machines)
            t = time.perf_counter()
            rx = simulate_hybrid(system, (0.0, args.t_end), x0, engine="exact")
            t_exact = min(t_exact, (time.perf_counter() - t) / args.t_end)
        assert rx.success, rx.message
        t = time.perf_counter()
        rs = simulate_hybrid(system, (0.0, args.short), x0, engine="stiff")
        t_stiff = (time.perf_counter() - t) / args.short
        assert rs.success, rs.message
        t = time.perf_counter()
        xb, _ = baseline(system, args.short, x0)
        t_base = (time.perf_counter() - t) / args.short
        # cross-check at the end of the short span
        rq = simulate_hybrid(system, (0.0, args.short), x0, engine="exact")
        dev = np.max(np.abs(rq.x[:2, -1] - xb[:2]) / (np.abs(xb[:2]) + 1e-3))
        devs = np.max(np.abs(rq.x[:2, -1] - rs.x[:2, -1]) / (np.abs(rs.x[:2, -1]) + 1e-3))
        E_src, E_R = rx.x[2, -1], rx.x[3, -1]
        i, v = rx.x[0, -1], rx.x[1, -1]
        stored = 0.5 * P["L"] * i ** 2 + 0.5 * P["C"] * (v ** 2 - v0 ** 2)
        bal = abs(E_src - E_R - stored) / max(E_src, 1e-300)
        rows.append((v0, rx, t_exact, t_stiff, t_base, dev, devs, bal))
    print(f"{'case':>12} {'events':>8} {'located':>8} {'exact s/s':>10} {'stiff s/s':>10} "
          f"{'baseline s/s':>12} {'base/exact':>10} {'stiff/exact':>11}")
    for v0, rx, te, ts, tb, dev, devs, bal in rows:
        print(f"{'v0=%g V' % v0:>12} {len(rx.events):>8} {rx.n_events_located:>8} {te:>10.4f} "
              f"{ts:>10.2f} {tb:>12.2f} {tb / te:>9.0f}x {ts / te:>10.0f}x")
    print("\ntimes are wall seconds per simulated second; the stiff engine and the baseline ran "
          f"once over {args.short} s and were scaled by {1 / args.short:g}; the exact engine ran "
          f"the full {args.t_end} s (best of {args.repeat}), including all Python-side work "
          "(schedule, tables, result assembly).")
    for v0, rx, te, ts, tb, dev, devs, bal in rows:
        print(f"v0={v0:g} V: exact vs baseline rel. dev {dev:.1e}, exact vs stiff {devs:.1e}, "
              f"energy balance residual {bal:.1e} (relative to supplied), "
              f"{rx.n_expm} matrix exponentials")


if __name__ == "__main__":
    main()
