"""Event handling: double crossings, simultaneous events, chattering, inconsistency."""
import numpy as np
import pytest

from solvers import simulate_hybrid

from .circuits import (bouncing_ball, edge_guard, parabola, push_back, rl_freewheel, series_pair,
                       with_imposed_state)

ENGINES = ["exact", "stiff"]
TIGHT = dict(rtol=1e-11, atol=1e-13)


@pytest.mark.parametrize("eng", ENGINES)
def test_two_crossings_in_one_interval(eng):
    """x = -1/2 + 4t - 4t^2 goes up through 0 and back within one interval."""
    system, x0 = parabola()
    res = simulate_hybrid(system, (0.0, 1.0), x0, engine=eng, **TIGHT)
    assert res.success, res.message
    want = [(1 - np.sqrt(0.5)) / 2, (1 + np.sqrt(0.5)) / 2]
    assert np.allclose(res.t_events, want, rtol=1e-14 if eng == "exact" else 1e-9)
    assert res.n_events_located == res.n_mode_switches == 2
    x, v, W = res.x[:, -1]
    assert x == pytest.approx(-0.5, abs=1e-12) and v == pytest.approx(-4.0, rel=1e-12)
    assert W == pytest.approx(0.5 * v ** 2 - 0.5 * x0[1] ** 2, abs=1e-10)   # work = dKE


@pytest.mark.parametrize("eng", ENGINES)
def test_diodes_that_must_turn_on_together(eng):
    """Both guards cross at t = 1; only the pair (on, on) is consistent."""
    res = simulate_hybrid(series_pair(), (0.0, 2.0), [-1.0, 0.0], engine=eng, **TIGHT)
    assert res.success, res.message
    assert res.t_events == pytest.approx([1.0], rel=1e-12)
    assert res.events[0].new_key == (True, True)
    assert res.n_events_located == res.n_mode_switches == 1
    x, P = res.x[:, -1]
    assert x == pytest.approx(0.0, abs=1e-12)
    assert P == pytest.approx(0.5 * x ** 2 - 0.5, abs=1e-12)                 # int x x' dt


@pytest.mark.parametrize("eng", ENGINES)
def test_guard_at_a_schedule_edge(eng):
    """i reaches 0 exactly when S opens at t = 0.5: one event, D off too."""
    res = simulate_hybrid(edge_guard(), (0.0, 1.0), [0.5, 0.0], key0=(True, True), engine=eng,
                          **TIGHT)
    assert res.success, res.message
    assert res.modes[res.mode_index[-1]] == (False, False)
    assert res.x[0, -1] == pytest.approx(0.0, abs=1e-12)
    assert res.x[1, -1] == pytest.approx(0.125, rel=1e-12)    # int i dt = stored 0.5 i0^2
    kinds = [e.kind for e in res.events]
    assert kinds.count("schedule") == 1 and res.t_events[-1] == pytest.approx(0.5)


@pytest.mark.parametrize("eng", ENGINES)
def test_chattering_stops_with_a_message(eng):
    """Zero restitution: after the first impact the contact chatters at one instant.

    The stiff engine sees the ball, at rest on the ground, start its next segment in a tie
    (h = 0 within noise): it locates the next crossing where h leaves its noise band
    (solvers/stiff.py), where both modes are penetrating and no reset lifts the ball out:
    no consistent mode, at the impact time. The exact engine repeats the impact at the
    same instant until the chattering watch stops it."""
    system, x0 = bouncing_ball(e=0.0)
    res = simulate_hybrid(system, (0.0, 2.0), x0, engine=eng, zeno_events=200)
    t_impact = np.sqrt(2 * 1.0 / 9.81)
    assert res.status == -1 and not res.success
    assert "'contact'" in res.message
    # stiff: where the resting ball leaves its noise band, sqrt(2 tol / g) later
    t_stop = float(res.message.split("t=")[1].split(":")[0])
    assert t_stop == pytest.approx(t_impact, rel=1e-9 if eng == "exact" else 1e-5)
    if eng == "exact":
        assert "Zeno" in res.message and len(res.events) == 201
    else:
        assert "no consistent mode" in res.message and len(res.events) == 1
        return
    # energy: work of gravity = kinetic energy + what the impacts destroyed
    W, v = res.x[2, -1], res.x[1, -1]
    lost = 0.5 * np.sum(res.resets.x_before[:, 1] ** 2 - res.resets.x_after[:, 1] ** 2)
    assert W == pytest.approx(9.81 * 1.0, rel=1e-12)
    assert W == pytest.approx(0.5 * v ** 2 + lost, rel=1e-12)


def test_bouncing_ball_impact_times():
    """Restitution 1/2: impacts at t1 (1 + 2e + 2e^2 + ...), closed form."""
    system, x0 = bouncing_ball(e=0.5)
    res = simulate_hybrid(system, (0.0, 2.0), x0, engine="exact", max_events=8)
    t1 = np.sqrt(2 / 9.81)
    want = t1 * (1 + 2 * np.cumsum([0] + [0.5 ** k for k in range(1, 8)]))
    assert np.allclose(res.t_events, want, rtol=1e-13)
    assert res.status == -1 and "max_events" in res.message


@pytest.mark.parametrize("eng", ENGINES)
def test_inconsistent_mode_is_reported(eng):
    res = simulate_hybrid(push_back(), (0.0, 2.0), [-1.0, 0.0], engine=eng)
    assert res.status == -1
    assert "no consistent mode" in res.message and "'relay'" in res.message
    assert "t=1" in res.message
    assert res.x[1, -1] == pytest.approx(0.5 * 0.0 - 0.5 * 1.0, abs=1e-9)   # int x x' dt


@pytest.mark.parametrize("eng", ENGINES)
def test_t_eval_records_the_same_resets(eng):
    """Dense sampling must not change the trajectory: the same resets (times, keys,
    states before and after) with and without ``t_eval``. The imposed state ``w`` is
    reset to its own value at every mode change: a jump there would be spurious. The
    diode turns off where its current reaches 0: the reset to 0 moves it by its noise
    only, which is no jump either (it was booked as one)."""
    base, p = rl_freewheel(E=4.0)
    system = with_imposed_state(base)
    x0 = np.array([0.0, 1.1, 0.0, 0.0, 0.0, 0.0])
    span = (0.0, 6 * p["T"])
    kw = dict(engine=eng, rtol=1e-11, atol=1e-13)
    plain = simulate_hybrid(system, span, x0, **kw)
    dense = simulate_hybrid(system, span, x0, t_eval=np.linspace(*span, 997), **kw)
    assert plain.success and dense.success
    for res in (plain, dense):
        assert np.all(res.x[1] == 1.1)                     # w never drifts
        assert np.all(res.resets.x_before[:, 1] == 1.1)
        assert len(res.resets) == 0
        assert sum(e.kind == "guard" for e in res.events) >= 5    # the diode's turn-offs
    assert np.array_equal(plain.resets.t, dense.resets.t)
    assert np.array_equal(plain.resets.x_before, dense.resets.x_before)
    assert np.array_equal(plain.resets.x_after, dense.resets.x_after)
    assert [r.new_key for r in plain.resets] == [r.new_key for r in dense.resets]
    # energy: supplied - Joule - EMF - stored - reset losses, and w's constant power
    L, (i0, i1) = p["L"], (plain.x[0, 0], plain.x[0, -1])
    EV, ER, EE, Ew = plain.x[2:, -1]
    jumps = 0.5 * L * np.sum(plain.resets.x_before[:, 0] ** 2 - plain.resets.x_after[:, 0] ** 2)
    assert abs(EV - ER - EE - 0.5 * L * (i1 ** 2 - i0 ** 2) - jumps) < 1e-9 * EV
    assert Ew == pytest.approx(4.55 * 1.1 ** 2 * span[1], rel=1e-13)
    assert np.allclose(dense.x[:, -1], plain.x[:, -1], rtol=1e-13, atol=0)
