"""Regressions from the review of the exact-statistics work, each against an independent
reference: a hand derivation, a closed form or scipy's integrator on equations written here.

1. a reset in a model with a storage slaved to a source (its energy reads the input);
2. ``signals=`` naming only signals that are constant in some mode;
3. mean squares of affine signals in models with more than 5 states;
4. a law whose inverse is defined on part of the axis only;
5. a model with no state;
6. mode selection takes the forced key when it is consistent, whatever it remembers;
7. each cached file is trusted on its own (the runtime's code too).
"""
import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bondgraph import JumpWarning, Model, load, simulate
from bondgraph.cli import main
from solvers import Guard, Mode
from solvers.selection import select_mode

E, R, L, F, D = 1.0, 1.0, 1e-3, 1e3, 0.5
TAU = L / R
I_OPEN = E / R * (1 - math.exp(-D / F / TAU))           # current at each opening
JUMP = 0.5 * L * I_OPEN ** 2                              # destroyed at each opening
CHARGE = E / R * (D / F - TAU * (1 - math.exp(-D / F / TAU)))   # int i over an on-interval


def rl_opening(slaved):
    m = Model("rl_open_review" + ("_slaved" if slaved else ""))
    m.parameters(E=E, R=R, L=L, f=F, D=D, w=2.0, J=0.5, b=0.1)
    m.Se("E", "E"); m.junction1("loop", switch="S"); m.R("R", "R"); m.I("L", "L")
    m.switch("S", "pwm", frequency="f", duty="D")
    m.bonds("E -> loop", "loop -> R", "loop -> L")
    if slaved:      # a flywheel at an imposed speed: its momentum is J w, not a state
        m.Sf("w", "w"); m.junction1("shaft"); m.I("J", "J", initial="J*w"); m.R("b", "b")
        m.bonds("w -> shaft", "shaft -> J", "shaft -> b")
    return m.spec()


# == 1 ========================================================================================
def test_jump_energy_with_a_storage_slaved_to_a_source():
    """Old: ``NameError`` (the energy function did not take the inputs)."""
    with pytest.warns(JumpWarning):
        res = simulate(rl_opening(True), 3 / F)
    assert res.success, res.message
    assert res.run.rt.state_names == ("p_L",)
    jumps = sum(res.ledger.jumps.values())
    assert jumps == pytest.approx(3 * JUMP, rel=1e-9)      # openings at 0.5, 1.5, 2.5 ms
    assert res.ledger.stored["J"] == pytest.approx(0.0, abs=1e-15)
    assert res.ledger.dissipated["b"] == pytest.approx(0.1 * 2.0 ** 2 * 3 / F, rel=1e-12)
    assert res.ledger.relative_residual() < 1e-9


# == 2 ========================================================================================
def test_signals_constant_in_a_mode_rl():
    """``signals=["L.f"]``: the current is exactly 0 in the open mode. Old: ``IndexError``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", JumpWarning)
        res = simulate(rl_opening(False), 3 / F, signals=["L.f"])
    assert res.success, res.message
    assert res.mean("L.f") == pytest.approx(3 * CHARGE / (3 / F), rel=1e-10)
    assert res.min("L.f") == 0.0
    assert res.max("L.f") == pytest.approx(I_OPEN, rel=1e-10)
    w = res.over()
    assert w.t_min["L.f"] == 0.0                   # i(0) = 0: the first time it is reached
    assert w.t_max["L.f"] == pytest.approx(D / F, rel=1e-12)
    assert res.ledger.relative_residual() < 1e-9


def test_signals_constant_in_every_mode(capsys):
    """The imposed knee speed is constant in every mode: its statistics are that value,
    first reached at the window's start. Old: ``internal error: IndexError`` from ``bg``."""
    spec = load("models/pwm_braking.yaml")
    res = simulate(spec, 0.005, signals=["omega_k.f"])
    assert res.success, res.message
    w, k = res.over(), "omega_k.f"
    assert w.mean[k] == pytest.approx(4.0, rel=1e-14)
    assert w.min[k] == w.max[k] == 4.0
    assert w.rms[k] == pytest.approx(4.0, rel=1e-14)
    assert w.t_min[k] == w.t_max[k] == 0.0          # reached at the window's start
    assert res.ledger.relative_residual() < 1e-9
    code = main(["simulate", "models/pwm_braking.yaml", "--t-end", "0.005",
                 "--signals", "omega_k.f"])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "internal error" not in out.err


# == 3 ========================================================================================
def ladder(k, V=1.0, Rv=1.0, Lv=1.0, Cv=1.0):
    m = Model(f"ladder{k}")
    m.parameters(V=V, R=Rv, L=Lv, C=Cv)
    m.Se("V", value="V")
    prev, bonds = "V", []
    for i in range(k):
        m.junction1(f"j{i}"); m.R(f"R{i}", value="R"); m.I(f"L{i}", value="L")
        m.junction0(f"n{i}"); m.C(f"C{i}", value="C")
        bonds += [f"{prev} -> j{i}", f"j{i} -> R{i}", f"j{i} -> L{i}", f"j{i} -> n{i}",
                  f"n{i} -> C{i}"]
        prev = f"n{i}"
    m.bonds(*bonds)
    return m.spec()


def ladder_reference(k, t_end):
    """The ladder's equations written by hand (fluxes p, charges q), with the integrals of
    i_0 and i_0^2 as extra states."""
    def rhs(t, z):
        p, q = z[:k], z[k:2 * k]
        i, v = p, q                                    # L = C = 1
        dp = np.empty(k)
        dq = np.empty(k)
        for j in range(k):
            dp[j] = (1.0 if j == 0 else v[j - 1]) - i[j] - v[j]
            dq[j] = i[j] - (i[j + 1] if j + 1 < k else 0.0)
        return np.concatenate([dp, dq, [i[0], i[0] ** 2]])
    sol = solve_ivp(rhs, (0.0, t_end), np.zeros(2 * k + 2), method="DOP853", rtol=1e-12,
                    atol=1e-14)
    return sol.y[-2, -1] / t_end, math.sqrt(sol.y[-1, -1] / t_end)


@pytest.mark.parametrize("k", [2, 3])
def test_rms_of_affine_signals_beyond_five_states(k):
    """3 sections (6 states, no degree-4 products): the RMS of a current (affine) is exact
    from the degree-2 integrals; that of a power (quadratic) is not available (NaN).
    Old: every RMS was NaN with more than 5 states."""
    res = simulate(ladder(k), 5.0, samples=11)
    assert res.success, res.message
    mean_ref, rms_ref = ladder_reference(k, 5.0)
    assert res.mean("L0.f") == pytest.approx(mean_ref, rel=1e-9)
    assert res.rms("L0.f") == pytest.approx(rms_ref, rel=1e-9)
    if k == 3:
        assert math.isnan(res.rms("R0.p"))
    else:
        assert res.rms("R0.p") > 0
    assert res.ledger.relative_residual() < 1e-9


# == 4 ========================================================================================
@pytest.mark.parametrize("R0", [1.0, 0.3])
def test_law_with_a_bounded_range(R0):
    """``e = R0 tanh(f/f0)`` driven at 0.1 V into a capacitor: the inverse ``atanh`` is
    defined for ``|e| < R0`` only. Old: refused at R0 = 0.3 (probed at 0.37 V)."""
    V, f0, C = 0.1, 1.0, 1.0
    m = Model(f"tanhR{R0}"); m.parameters(V=V, R0=R0, f0=f0, C=C)
    m.Se("V", "V"); m.junction1("j"); m.R("R", law="e = R0*tanh(f/f0)"); m.C("C", "C")
    m.bonds("V -> j", "j -> R", "j -> C")
    res = simulate(m.spec(), 1.0, samples=5)
    assert res.success, res.message

    def rhs(t, z):                   # C dv/dt = i, V = R0 tanh(i/f0) + v
        i = f0 * math.atanh((V - z[0]) / R0)
        return [i / C, i * V, (V - z[0]) * i]
    ref = solve_ivp(rhs, (0.0, 1.0), [0.0, 0.0, 0.0], method="LSODA", rtol=1e-11, atol=1e-14)
    assert res.final["C.e"] == pytest.approx(ref.y[0, -1], rel=1e-6)
    assert res.ledger.supplied["V"] == pytest.approx(ref.y[1, -1], rel=1e-6)
    assert res.ledger.dissipated["R"] == pytest.approx(ref.y[2, -1], rel=1e-6)
    assert res.ledger.relative_residual() < 1e-6


# == 5 ========================================================================================
def test_model_without_states():
    """A source into a resistor. Old: ``ShapeError`` from the Hessian of no variables."""
    m = Model("r_only"); m.parameters(V=2.0, R1=0.5)
    m.Se("V", "V"); m.R("R1", "R1"); m.bonds("V -> R1")
    res = simulate(m.spec(), 0.01, samples=5)
    assert res.success, res.message
    assert res.mean("R1.f") == pytest.approx(4.0, rel=1e-14)
    assert res.ledger.supplied["V"] == pytest.approx(8.0 * 0.01, rel=1e-12)
    assert res.ledger.dissipated["R1"] == pytest.approx(8.0 * 0.01, rel=1e-12)
    assert res.ledger.relative_residual() < 1e-12


# == 6 ========================================================================================
def test_selection_prefers_forced_over_a_remembered_key():
    """Two keys consistent at once (no guards): the search's answer is ``forced``; a memory
    of the other key from an earlier event must not change it."""
    idle = Mode((False,), lambda t, z: np.zeros(1), None, (), affine=(np.zeros((1, 1)),
                                                                      np.zeros(1)))
    busy = Mode((True,), lambda t, z: np.zeros(1), None, (), affine=(np.zeros((1, 1)),
                                                                     np.zeros(1)))
    modes = {0: idle, 1: busy}
    x = np.array([0.0])
    assert select_mode(modes.__getitem__, 1, 0, 1, 0.0, x, 1) == 0
    assert select_mode(modes.__getitem__, 1, 0, 1, 0.0, x, 1, memo={(1, 0): 1}) == 0
    # forced inconsistent: the remembered key is used (and is the search's answer too)
    g = Guard(0, lambda t, z: 1.0, +1, c=np.zeros(1), d=1.0, name="on")
    blocked = Mode((False,), lambda t, z: np.zeros(1), None, (g,),
                   affine=(np.zeros((1, 1)), np.zeros(1)))
    modes = {0: blocked, 1: busy}
    assert select_mode(modes.__getitem__, 1, 0, 1, 0.0, x, 1, memo={(1, 0): 1}) == 1
    assert select_mode(modes.__getitem__, 1, 0, 1, 0.0, x, 1) == 1


# == 7 ========================================================================================
@pytest.mark.parametrize("loosen", [None, "runtime.json", ".py", ".json"])
def test_each_cached_file_must_be_private(tmp_path, loosen):
    """The cached runtime (executed code) and each mode's files are used only when private:
    loosening one file alone is enough to have it ignored."""
    import os

    from bondgraph import Compiler
    from bondgraph.cache import DiskCache
    from bondgraph.model import structure_key
    m = Model("rc_trust_each"); m.parameters(E=1.0, R=1.0, C=1.0)
    m.Se("E", "E"); m.R("R", "R"); m.C("C", "C"); m.junction1("j")
    m.bonds("E -> j", "j -> R", "j -> C")
    spec, root = m.spec(), str(tmp_path / "cache")
    res = simulate(spec, 1.0, compiler=Compiler(cache_dir=root), samples=3)
    assert res.final["C.e"] == pytest.approx(1 - math.exp(-1.0), rel=1e-12)
    disk = DiskCache(structure_key(spec), root)
    names = sorted(os.listdir(disk.dir))
    if loosen is not None:
        for f in names:
            if f == loosen or (loosen != "runtime.json" and f != "runtime.json"
                               and f.endswith(loosen)):
                os.chmod(os.path.join(disk.dir, f), 0o666)
    assert (disk.load_runtime() is None) == (loosen == "runtime.json")
    again = simulate(spec, 1.0, compiler=Compiler(cache_dir=root), samples=3)
    assert again.final["C.e"] == pytest.approx(1 - math.exp(-1.0), rel=1e-12)
    derived = again.stats["n_modes_derived"]
    assert derived == (1 if loosen in (".py", ".json") else 0), names
