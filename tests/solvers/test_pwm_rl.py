"""PWM-driven R-L-EMF load with an ideal freewheeling diode, against hand-derived
closed forms (continuous and discontinuous conduction)."""
import numpy as np
import pytest

from solvers import simulate_hybrid

from .circuits import rl_freewheel

N_PER = 6


def closed_forms(p):
    V, R, L, E, T, Ton, Toff = (p[k] for k in ("V", "R", "L", "E", "T", "Ton", "Toff"))
    tau = L / R
    a, bq = np.exp(-Ton / tau), np.exp(-Toff / tau)
    i_on, i_off = (V - E) / R, -E / R            # asymptotes with S on / freewheeling
    i1_dcm = i_on * (1 - a)                      # end of the on time from i = 0
    t_zero = tau * np.log(1 + R * i1_dcm / E)    # freewheel time until i = 0
    i0_ccm = (i_off * (1 - bq) + bq * i_on * (1 - a)) / (1 - a * bq)   # periodic start
    return dict(tau=tau, a=a, i_on=i_on, i1_dcm=i1_dcm, t_zero=t_zero, i0_ccm=i0_ccm)


def balance(res, p):
    """Supplied - dissipated - absorbed by the EMF - stored - reset losses."""
    i0, i1 = res.x[0, 0], res.x[0, -1]
    EV, ER, EE = res.x[1:, -1]
    jumps = 0.5 * p["L"] * np.sum(res.resets.x_before[:, 0] ** 2 - res.resets.x_after[:, 0] ** 2)
    return EV - ER - EE - 0.5 * p["L"] * (i1 ** 2 - i0 ** 2) - jumps, EV


@pytest.fixture(scope="module")
def dcm():
    system, p = rl_freewheel(E=4.0)
    cf = closed_forms(p)
    assert cf["t_zero"] < p["Toff"]              # the parameters are discontinuous
    out = {}
    for eng in ("exact", "stiff"):
        out[eng] = simulate_hybrid(system, (0.0, N_PER * p["T"]), np.zeros(4),
                                   key0=(True, False), engine=eng, rtol=1e-11, atol=1e-13)
    return p, cf, out


@pytest.mark.parametrize("eng", ["exact", "stiff"])
def test_dcm_turn_off_times(dcm, eng):
    p, cf, out = dcm
    res = out[eng]
    assert res.success, res.message
    assert res.engine == eng
    guard_t = res.t_events[res.events.kind_code == 1]
    want = np.arange(N_PER) * p["T"] + p["Ton"] + cf["t_zero"]
    tol = 1e-14 if eng == "exact" else 1e-9
    assert np.allclose(guard_t, want, rtol=tol, atol=0)
    # peak current at the off edges
    off = np.isclose(res.t, p["Ton"]) & (res.mode_index == res.modes.index((True, False)))
    assert res.x[0, off][0] == pytest.approx(cf["i1_dcm"], rel=1e-13 if eng == "exact" else 1e-9)


@pytest.mark.parametrize("eng", ["exact", "stiff"])
def test_dcm_counts_energy_and_resets(dcm, eng):
    p, cf, out = dcm
    res = out[eng]
    # per period: on edge (not at t0), off edge (S off, D on), diode turn-off
    assert res.n_events_located == N_PER
    assert len(res.events) == 3 * N_PER - 1
    assert res.n_mode_switches == 3 * N_PER - 1
    assert sorted(res.modes) == [(False, False), (False, True), (True, False)]
    assert res.n_modes_derived == 3            # (True, True) is never reached: not derived
    resid, ev = balance(res, p)
    assert abs(resid) < (1e-13 if eng == "exact" else 1e-9) * ev
    # energy supplied per period, closed form (each period starts at i = 0)
    ev_closed = p["V"] * (cf["i_on"] * p["Ton"] - cf["i_on"] * cf["tau"] * (1 - cf["a"]))
    assert ev == pytest.approx(N_PER * ev_closed, rel=1e-12 if eng == "exact" else 1e-8)
    # every recorded reset zeroes a (round-off sized) current at a diode turn-off
    for r in res.resets:
        assert r.old_key == (False, True) and r.new_key == (False, False)
        assert abs(r.x_before[0]) < 1e-12 and r.x_after[0] == 0.0
        assert r.t in set(res.t_events)


def test_dcm_engines_agree(dcm):
    p, cf, out = dcm
    ex, st = out["exact"], out["stiff"]
    assert np.allclose(ex.t_events, st.t_events, rtol=1e-9, atol=0)
    assert np.allclose(ex.x[:, -1], st.x[:, -1], rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("eng", ["exact", "stiff"])
def test_ccm_periodic_steady_state(eng):
    system, p = rl_freewheel(E=0.5)
    cf = closed_forms(p)
    i0 = cf["i0_ccm"]
    assert i0 > 0                                # continuous conduction
    res = simulate_hybrid(system, (0.0, N_PER * p["T"]), [i0, 0, 0, 0], engine=eng,
                          rtol=1e-11, atol=1e-13)
    assert res.success, res.message
    tol = 1e-12 if eng == "exact" else 1e-8
    ends = [np.flatnonzero(np.isclose(res.t, k * p["T"], rtol=0, atol=1e-15))[-1]
            for k in range(1, N_PER)]
    assert np.allclose(res.x[0, ends], i0, rtol=tol)
    assert res.x[0, -1] == pytest.approx(i0, rel=tol)
    assert res.n_events_located == 0
    assert len(res.events) == res.n_mode_switches == 2 * N_PER - 1
    resid, ev = balance(res, p)
    assert abs(resid) < 10 * tol * ev


def test_callable_reset_matches_affine_reset():
    sa, p = rl_freewheel(reset="affine")
    sc, _ = rl_freewheel(reset="callable")
    span = (0.0, 3 * p["T"])
    ra = simulate_hybrid(sa, span, np.zeros(4), engine="exact")
    rc = simulate_hybrid(sc, span, np.zeros(4), engine="exact")
    assert ra.engine == rc.engine == "exact"
    assert np.array_equal(ra.t_events, rc.t_events)
    assert np.array_equal(ra.x, rc.x)
    assert len(ra.resets) == len(rc.resets)


def test_dense_output_t_eval():
    system, p = rl_freewheel(E=4.0)
    cf = closed_forms(p)
    te = np.linspace(0.0, p["Ton"], 7)          # inside the first on time (from i = 0)
    closed = cf["i_on"] * (1 - np.exp(-te / cf["tau"]))
    for eng in ("exact", "stiff"):
        res = simulate_hybrid(system, (0.0, 2 * p["T"]), np.zeros(4), engine=eng,
                              t_eval=te, rtol=1e-11, atol=1e-13)
        assert np.array_equal(res.t, te)
        assert np.allclose(res.x[0], closed, rtol=1e-12 if eng == "exact" else 1e-8,
                           atol=1e-14)


def test_auto_falls_back_to_stiff_for_non_affine_modes():
    system, p = rl_freewheel()
    table = {k: system.mode(k) for k in [(True, False), (True, True), (False, True),
                                         (False, False)]}
    from dataclasses import replace

    system.mode = lambda key: replace(table[key], affine=None)
    res = simulate_hybrid(system, (0.0, 2 * p["T"]), np.zeros(4))
    assert res.success and res.engine == "stiff"
    bad = simulate_hybrid(system, (0.0, 2 * p["T"]), np.zeros(4), engine="exact")
    assert bad.status == -1 and "affine" in bad.message
