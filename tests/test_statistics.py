"""Exact window statistics, samples and events, as a user reads them.

References are closed forms written here: an RL step, and an RL circuit whose resistance a
PWM switch changes (piecewise exponentials, integrated analytically piece by piece over any
window). Invariance: the summary does not depend on the output samples, and the command
line prints what the API returns.
"""
import json
import math

import numpy as np
import pytest

from bondgraph import Model, simulate
from bondgraph.cli import main

V, R, L = 2.0, 3.0, 0.015          # tau = 5 ms


def rl_step():
    m = Model("rl")
    m.parameters(V=V, R=R, L=L)
    m.Se("V", "V"); m.junction1("j"); m.R("R", "R"); m.I("L", "L")
    m.bonds("V -> j", "j -> R", "j -> L")
    return m.spec()


def step_integrals(t0, t1):
    """Integral of i and i^2 over [t0, t1] for i = V/R (1 - exp(-t/tau))."""
    tau, I = L / R, V / R
    e = lambda t, k=1: math.exp(-k * t / tau)  # noqa: E731
    int_i = I * ((t1 - t0) + tau * (e(t1) - e(t0)))
    int_i2 = I * I * ((t1 - t0) + 2 * tau * (e(t1) - e(t0)) - tau / 2 * (e(t1, 2) - e(t0, 2)))
    return int_i, int_i2


@pytest.mark.parametrize("window", [(0.0, 0.03), (0.0017, 0.0213), (0.02, 0.0291)])
def test_rl_step_mean_rms_min_max_closed_form(window):
    res = simulate(rl_step(), 0.03, window=window, samples=7)
    t0, t1 = window
    int_i, int_i2 = step_integrals(t0, t1)
    i = lambda t: V / R * (1 - math.exp(-t * R / L))  # noqa: E731
    assert res.mean("L.f") == pytest.approx(int_i / (t1 - t0), rel=1e-12)
    assert res.rms("L.f") == pytest.approx(math.sqrt(int_i2 / (t1 - t0)), rel=1e-12)
    assert res.mean("R.p") == pytest.approx(R * int_i2 / (t1 - t0), rel=1e-12)
    assert res.max("L.f") == pytest.approx(i(t1), rel=1e-13)
    assert res.min("L.f") == pytest.approx(i(t0), rel=1e-13, abs=1e-15)
    assert res.over().t_max["L.f"] == pytest.approx(t1, rel=1e-14)
    # the same statistics for a window asked for after the run (re-run from a sample)
    other = (0.0123, 0.0256)
    int_i, _ = step_integrals(*other)
    assert res.mean("L.f", other) == pytest.approx(int_i / (other[1] - other[0]), rel=1e-12)
    led = res.ledger_over(window)
    assert led.dissipated["R"] == pytest.approx(R * step_integrals(t0, t1)[1], rel=1e-12)
    assert abs(led.residual) <= 1e-13 * led.scale


# --- an RL circuit whose resistance a PWM switch changes --------------------------------
R1, R2, RS, F, D = 1.0, 4.0, 0.5, 1000.0, 0.3       # on: R1 + R2 || RS; off: R1 + R2


def switched_rl(phase=0.0):
    m = Model("rl_pwm")
    m.parameters(V=V, R1=R1, R2=R2, RS=RS, L=L, f=F, D=D, phi=phase)
    m.Se("V", "V"); m.junction1("loop"); m.R("R1", "R1"); m.I("L", "L")
    m.junction0("n"); m.R("R2", "R2"); m.junction1("q", switch="Q"); m.R("RS", "RS")
    m.switch("Q", "pwm", frequency="f", duty="D", phase="phi")
    m.bonds("V -> loop", "loop -> R1", "loop -> L", "loop -> n", "n -> R2", "n -> q",
            "q -> RS")
    return m.spec()


def pieces(t_end, phase=0.0):
    """The closed-form solution, piece by piece: (start, end, i0, i_inf, tau, r_series)."""
    T = 1.0 / F
    edges = sorted({t for k in range(-1, int(t_end * F) + 2)
                    for t in ((k + phase) * T, (k + phase + D) * T) if 0.0 < t < t_end})
    out, t, i = [], 0.0, 0.0
    for b in edges + [t_end]:
        on = ((t / T - phase) % 1.0) < D - 1e-12
        r = R1 + (R2 * RS / (R2 + RS) if on else R2)
        tau, i_inf = L / r, V / r
        out.append((t, b, i, i_inf, tau, r, on))
        i = i_inf + (i - i_inf) * math.exp(-(b - t) / tau)
        t = b
    return out


def exact_stats(t0, t1, t_end):
    """Integrals of i, i^2 and of the power into R2 over [t0, t1], and the extremes of i."""
    I1 = I2 = P2 = 0.0
    lo, hi = math.inf, -math.inf
    for a, b, i0, ii, tau, r, on in pieces(t_end):
        a2, b2 = max(a, t0), min(b, t1)
        if b2 <= a2:
            continue
        c = i0 - ii                                       # i = ii + c exp(-(s - a)/tau)
        ea, eb = math.exp(-(a2 - a) / tau), math.exp(-(b2 - a) / tau)
        int1 = ii * (b2 - a2) + c * tau * (ea - eb)
        int2 = (ii * ii * (b2 - a2) + 2 * ii * c * tau * (ea - eb)
                + c * c * tau / 2 * (ea * ea - eb * eb))
        I1, I2 = I1 + int1, I2 + int2
        share = (RS / (R2 + RS)) ** 2 * R2 if on else R2    # power into R2 = share * i^2
        P2 += share * int2
        for e in (ea, eb):
            lo, hi = min(lo, ii + c * e), max(hi, ii + c * e)
    return I1, I2, P2, lo, hi


@pytest.mark.parametrize("window", [(0.0, 0.012), (0.00123, 0.00987), (0.0041, 0.0043),
                                    (0.0103, 0.012)])
def test_pwm_rl_mean_rms_min_max_closed_form(window):
    t_end = 0.012
    res = simulate(switched_rl(), t_end, window=window, samples=5)
    assert res.stats["engine"] == "exact"
    assert res.stats["n_mode_switches"] == 23          # 11 on and 12 off edges
    t0, t1 = window
    I1, I2, P2, lo, hi = exact_stats(t0, t1, t_end)
    dt = t1 - t0
    assert res.mean("L.f") == pytest.approx(I1 / dt, rel=1e-12)
    assert res.rms("L.f") == pytest.approx(math.sqrt(I2 / dt), rel=1e-12)
    assert res.mean("R1.p") == pytest.approx(R1 * I2 / dt, rel=1e-12)
    assert res.mean("R2.p") == pytest.approx(P2 / dt, rel=1e-12)
    assert res.max("L.f") == pytest.approx(hi, rel=1e-13)
    assert res.min("L.f") == pytest.approx(lo, rel=1e-13)
    led = res.ledger_over(window)
    assert led.dissipated["R2"] == pytest.approx(P2, rel=1e-12)
    assert abs(led.residual) <= 1e-13 * led.scale


def test_summary_is_the_same_whatever_the_samples_and_from_the_cli(tmp_path, capsys):
    """--samples 11, 5001, events and --dt: the summary is computed from the solution,
    never from the samples; the command line prints what the API returns."""
    spec_file = tmp_path / "rl_pwm.yaml"
    spec_file.write_text(_yaml())
    window = "0.00123:0.00987"
    docs = []
    for opt in (["--samples", "11"], ["--samples", "5001"], ["--samples", "events"],
                ["--dt", "3.7e-5"]):
        assert main(["simulate", str(spec_file), "--t-end", "0.012", "--window", window,
                     "--json", *opt]) == 0
        docs.append(json.loads(capsys.readouterr().out))
    from bondgraph import load
    api = simulate(load(str(spec_file)), 0.012, window=(0.00123, 0.00987)).summary()
    for doc in docs[1:] + [api]:
        for what in ("mean", "rms", "min", "max", "final"):
            for k, v in docs[0][what].items():
                assert doc[what][k] == pytest.approx(v, rel=1e-12, abs=1e-15), (what, k)
        for k, v in docs[0]["energy"]["dissipated"].items():
            assert doc["energy"]["dissipated"][k] == pytest.approx(v, rel=1e-12)


def _yaml():
    return f"""bondgraph: 1
name: rl_pwm
parameters: {{V: {V}, R1: {R1}, R2: {R2}, RS: {RS}, L: {L}, f: {F}, D: {D}}}
switches:
  Q: {{kind: pwm, frequency: f, duty: D}}
elements:
  V: {{type: Se, value: V}}
  loop: {{type: "1"}}
  R1: {{type: R, value: R1}}
  L: {{type: I, value: L}}
  n: {{type: "0"}}
  R2: {{type: R, value: R2}}
  q: {{type: "1", switch: Q}}
  RS: {{type: R, value: RS}}
bonds: [V -> loop, loop -> R1, loop -> L, loop -> n, n -> R2, n -> q, q -> RS]
"""


def test_event_samples_are_tagged_and_show_the_jump():
    """--samples events: two samples at every mode change, tagged -1 (before) and +1
    (after); the voltage across R2 jumps there by R2 (1 - RS/(R2+RS)) i (hand-derived)."""
    res = simulate(switched_rl(), 0.004, samples="events")
    pre = np.flatnonzero(res.side == -1)
    assert pre.size == 7 and np.all(res.side[pre + 1] == 1)      # 3 on and 4 off edges
    assert np.all(res.t[pre] == res.t[pre + 1])
    np.testing.assert_allclose(res.t[pre], res.t_events, rtol=0, atol=1e-15)
    for k in pre:
        i = res["L.f"][k]
        assert res["L.f"][k + 1] == i                             # the current is continuous
        e_on, e_off = i * R2 * RS / (R2 + RS), i * R2
        before, after = res["R2.e"][k], res["R2.e"][k + 1]
        assert {round(before / e_on, 9), round(after / e_off, 9)} == {1.0} or \
            {round(before / e_off, 9), round(after / e_on, 9)} == {1.0}


def test_at_gives_both_sides_of_an_edge_exactly():
    res = simulate(switched_rl(), 0.004, samples=3)
    t_edge = 1.0 / F + D / F                    # the switch opens: R2 || RS -> R2
    left, right = res.at(t_edge, side="left"), res.at(t_edge)
    i = [p for p in pieces(0.004) if p[1] == pytest.approx(t_edge, abs=1e-15)][0]
    a, b, i0, ii, tau, r, on = i
    i_edge = ii + (i0 - ii) * math.exp(-(b - a) / tau)
    assert left["L.f"] == pytest.approx(i_edge, rel=1e-13)
    assert right["L.f"] == pytest.approx(i_edge, rel=1e-13)
    assert left["R2.e"] == pytest.approx(i_edge * R2 * RS / (R2 + RS), rel=1e-12)
    assert right["R2.e"] == pytest.approx(i_edge * R2, rel=1e-12)
    mid = res.at(0.0017)
    a, b, i0, ii, tau, r, on = [p for p in pieces(0.004) if p[0] <= 0.0017 < p[1]][0]
    assert mid["L.f"] == pytest.approx(ii + (i0 - ii) * math.exp(-(0.0017 - a) / tau),
                                       rel=1e-13)


@pytest.mark.parametrize("n1", [2, 4, 6])
@pytest.mark.parametrize("degree", [2, 4])
def test_lift_maps_monomials_of_a_linear_map(n1, degree):
    """``lift(A, d) w(y) = w(A y)``, ``w`` the monomials of degree ``d`` written out here."""
    import itertools

    from solvers.statistics import lift
    rng = np.random.default_rng(n1 * 10 + degree)
    A, y = rng.normal(size=(n1, n1)), rng.normal(size=n1)

    def w(v):
        return np.array([np.prod(v[list(c)])
                         for c in itertools.combinations_with_replacement(range(n1), degree)])
    assert np.allclose(lift(A, degree) @ w(y), w(A @ y), rtol=1e-12, atol=1e-12)
