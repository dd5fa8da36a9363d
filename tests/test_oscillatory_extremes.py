"""Interior extremes of an oscillating, badly scaled PWM circuit, against a second
derivation written here.

A PWM-chopped source drives a series R-L into a capacitor with a load resistor
(L = 1 mH, C = 10 uF: the state's scales differ by 1e5; the capacitor's effort has
interior extremes). The reference is the circuit's ODE written by
hand, solved interval by interval with scipy's ``expm``, the extremes located by
``brentq`` on the exact rate. It checks the exact engine's extreme search in the
coordinates it balances (an unbalanced search left the Taylor range for a Pade
exponential per point, 6x slower on this circuit).
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

from bondgraph import Model, simulate

V, R, RS, L, C, RL, F, D = 10.0, 0.5, 0.5, 1e-3, 1e-5, 5.0, 1e4, 0.5
T_END = 2e-3
WINDOW = (0.00037, 0.00163)


def chopped_rlc():
    m = Model("chopped_rlc")
    m.parameters(V=V, R=R, Rs=RS, L=L, C=C, Rl=RL, f=F, d=D)
    m.switch("Q", "pwm", frequency="f", duty="d")
    m.Se("V", "V", at="src")
    m.junction0("src")
    m.junction1("Q", switch="Q", between=("src", "n"))
    m.junction0("n")
    m.R("Rs", "Rs", at="n")
    m.junction1("j", between=("n", "c"))
    m.R("R", "R", at="j")
    m.I("L", "L", at="j")
    m.junction0("c")
    m.C("C", "C", at="c")
    m.R("Rl", "Rl", at="c")
    return m.spec()


def generator(on):
    """``d[p, q, 1]/dt`` of the hand-written ODE: flux ``p`` of L, charge ``q`` of C."""
    r = R if on else R + RS
    return np.array([[-r / L, -1.0 / C, V if on else 0.0],
                     [1.0 / L, -1.0 / (C * RL), 0.0],
                     [0.0, 0.0, 0.0]])


def intervals():
    edges = np.arange(0.0, T_END + 1e-12, 0.5 / F)
    y = np.array([0.0, 0.0, 1.0])
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        G = generator(k % 2 == 0)
        yield a, b, G, y
        y = expm(G * (b - a)) @ y


def reference():
    """Mean, min and max of the current and of the capacitor's effort over the window,
    with the times of the extremes, and the final state."""
    sig = {"L.f": np.array([1.0 / L, 0.0, 0.0]), "C.e": np.array([0.0, 1.0 / C, 0.0])}
    integ = {k: 0.0 for k in sig}
    ext = {k: [np.inf, None, -np.inf, None] for k in sig}
    t0, t1 = WINDOW
    for a, b, G, y in intervals():
        lo, hi = max(a, t0), min(b, t1)
        if hi <= lo:
            continue
        ya = expm(G * (lo - a)) @ y
        h = hi - lo
        B = np.zeros((6, 6))
        B[:3, :3], B[:3, 3:] = G * h, np.eye(3) * h
        S = expm(B)[:3, 3:] @ ya                           # int_0^h y(s) ds (Van Loan)
        grid = np.linspace(0.0, h, 65)
        Y = np.array([expm(G * s) @ ya for s in grid])
        for k, c in sig.items():
            integ[k] += c @ S
            vals = Y @ c
            rate = lambda s, c=c: c @ G @ expm(G * s) @ ya      # noqa: E731
            cands = [(vals[0], lo), (vals[-1], hi)]
            for j in range(len(grid) - 1):
                if rate(grid[j]) * rate(grid[j + 1]) < 0.0:
                    s = brentq(rate, grid[j], grid[j + 1], xtol=1e-20, rtol=1e-15)
                    cands.append((c @ expm(G * s) @ ya, lo + s))
            for v, t in cands:
                if v < ext[k][0]:
                    ext[k][:2] = [v, t]
                if v > ext[k][2]:
                    ext[k][2:] = [v, t]
    *_, (a, b, G, y) = intervals()
    y_end = expm(G * (b - a)) @ y
    mean = {k: v / (t1 - t0) for k, v in integ.items()}
    return mean, ext, y_end


def test_interior_extremes_of_an_oscillating_badly_scaled_circuit():
    res = simulate(chopped_rlc(), T_END, window=WINDOW, samples=3)
    assert res.stats["engine"] == "exact"
    mean, ext, y_end = reference()
    assert res.final["p_L"] == pytest.approx(y_end[0], rel=1e-11)
    assert res.final["q_C"] == pytest.approx(y_end[1], rel=1e-11)
    for k in ("L.f", "C.e"):
        lo, t_lo, hi, t_hi = ext[k]
        scale = max(abs(lo), abs(hi))
        assert res.mean(k, WINDOW) == pytest.approx(mean[k], rel=1e-11)
        assert abs(res.max(k, WINDOW) - hi) <= 1e-12 * scale
        assert abs(res.min(k, WINDOW) - lo) <= 1e-12 * scale
        ws = res.over(WINDOW)
        assert abs(ws.t_max[k] - t_hi) <= 1e-10
        assert abs(ws.t_min[k] - t_lo) <= 1e-10
    # the capacitor's extremes are interior ones (where the current crosses zero)
    edges = np.arange(0.0, T_END + 1e-12, 0.5 / F)
    assert min(np.min(np.abs(edges - ext["C.e"][j])) for j in (1, 3)) > 1e-6
    led = res.ledger_over(WINDOW)
    assert abs(led.residual) <= 1e-12 * led.scale
