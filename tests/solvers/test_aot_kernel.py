"""The exact engine's ahead-of-time compiled kernel (solvers.exact.aot).

One real AOT build per session at most (~20 s; none if the user cache
already holds the kernel for the current sources). Failure, corruption and
concurrency cases use a fake builder that copies that kernel.
"""
import json
import os
import shutil
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from solvers import simulate_hybrid
from solvers.exact import aot as _aot

from .circuits import bouncing_ball, parabola, rl_freewheel

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def kernel_dir(tmp_path_factory):
    """A directory holding the AOT kernel of the current sources."""
    key = _aot.kernel_key()
    default = _aot.kernel_dir()
    try:
        _aot._load(_aot.kernel_path(key, default), key)
        return default                      # reused read-only, never modified
    except (ImportError, OSError):
        pass
    d = tmp_path_factory.mktemp("kernels")
    try:
        _aot.ensure_kernel(d)
    except Exception as exc:                # a skip would pass silently: fail
        pytest.fail(f"cannot build the AOT kernel here: {exc}")
    return d


@pytest.fixture
def kenv(monkeypatch):
    """Clean SOLVERS_KERNEL* settings and resolution memo, restored afterwards."""
    for v in ("SOLVERS_KERNEL", "SOLVERS_KERNEL_DIR", "SOLVERS_KERNEL_CPU"):
        monkeypatch.delenv(v, raising=False)
    saved = dict(_aot._MEMO)
    _aot._MEMO.clear()
    yield monkeypatch
    _aot._MEMO.clear()
    _aot._MEMO.update(saved)


def fake_builder(good, calls, delay=0.0):
    """Stands in for the compiler: copies the real kernel (without its seal)."""
    def build(out_dir, key, cpu, digest):
        calls.append(key)
        time.sleep(delay)
        dst = Path(out_dir) / good.name
        dst.write_bytes(good.read_bytes()[:-(_aot._TAIL + 32)])
        return dst
    return build


def good_kernel(kernel_dir):
    path = _aot.kernel_path(directory=kernel_dir)
    assert path.is_file()
    return path


def cases():
    """Switched systems with guard crossings, PWM edges and state resets."""
    rl, p = rl_freewheel(E=4.0)                 # discontinuous conduction: diode turn-offs
    ball, xb = bouncing_ball(e=0.5)
    par, xp = parabola()
    return [(rl, (0.0, 6 * p["T"]), np.zeros(4), dict(key0=(True, False))),
            (ball, (0.0, 2.0), xb, dict(max_events=12)),
            (par, (0.0, 1.0), xp, {})]


def run_cases():
    return [simulate_hybrid(s, span, x0, engine="exact", rtol=1e-11, atol=1e-13, **kw)
            for s, span, x0, kw in cases()]


def same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def assert_identical(r1, r2):
    for f in ("t", "x", "mode_index", "t_events"):
        assert same_bits(getattr(r1, f), getattr(r2, f)), f
    assert same_bits(r1.resets.x_before, r2.resets.x_before)
    assert same_bits(r1.resets.x_after, r2.resets.x_after)
    assert r1.modes == r2.modes
    assert [e.new_key for e in r1.events] == [e.new_key for e in r2.events]
    assert (r1.status, r1.message, r1.n_mode_switches, r1.n_events_located) == (
        r2.status, r2.message, r2.n_mode_switches, r2.n_events_located)


def check_parabola(res):
    assert res.success, res.message
    want = [(1 - np.sqrt(0.5)) / 2, (1 + np.sqrt(0.5)) / 2]
    assert np.allclose(res.t_events, want, rtol=1e-14)


def test_aot_and_jit_kernels_are_bit_identical(kernel_dir, kenv):
    kenv.setenv("SOLVERS_KERNEL_DIR", str(kernel_dir))
    aot = run_cases()
    info = _aot.kernel_info()
    assert info["kind"] == "aot" and not info["built"], info
    kenv.setenv("SOLVERS_KERNEL", "jit")
    jit = run_cases()
    assert _aot.kernel_info()["kind"] == "jit"
    from solvers.exact import kernel as _kernel
    assert _aot.kernel_run() is _kernel.run
    for a, j in zip(aot, jit):
        assert a.n_events_located > 0
        assert_identical(a, j)
    # the ball's impacts are jumps; the diode's turn-offs at zero current are not
    assert len(aot[1].resets.t) > 0 and len(aot[0].resets.t) == 0
    check_parabola(aot[2])


def test_exact_run_does_not_import_numba(kernel_dir):
    """Fresh interpreter, prebuilt kernel: the exact engine runs without numba."""
    code = """if True:
        import json, sys
        import numpy as np
        import solvers
        from solvers.exact import aot as _aot
        from tests.solvers.circuits import rl_freewheel
        system, p = rl_freewheel(E=4.0)
        res = solvers.simulate_hybrid(system, (0.0, 6 * p["T"]), np.zeros(4),
                                      key0=(True, False), engine="exact")
        print(json.dumps(dict(info=_aot.kernel_info(), success=res.success,
                              events=res.n_events_located,
                              loaded=[m for m in ("numba", "llvmlite", "scipy.integrate")
                                      if m in sys.modules])))
    """
    env = {k: v for k, v in os.environ.items() if not k.startswith("SOLVERS_KERNEL")}
    env.update(SOLVERS_KERNEL_DIR=str(kernel_dir),
               PYTHONPATH=os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]))
    p = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["info"]["kind"] == "aot" and not out["info"]["built"], out
    assert out["success"] and out["events"] > 0
    assert out["loaded"] == []


def test_build_failure_falls_back_to_jit_with_a_warning(kernel_dir, kenv, tmp_path):
    def broken(*args):
        raise RuntimeError("no C compiler (simulated)")

    kenv.setattr(_aot, "_build", broken)
    kenv.setenv("SOLVERS_KERNEL_DIR", str(tmp_path / "k"))
    system, x0 = parabola()
    with pytest.warns(_aot.KernelBuildWarning, match="no C compiler"):
        res = simulate_hybrid(system, (0.0, 1.0), x0, engine="exact", rtol=1e-11, atol=1e-13)
    info = _aot.kernel_info()
    assert info["kind"] == "jit" and "no C compiler" in info["reason"]
    check_parabola(res)
    assert list((tmp_path / "k").iterdir()) == []          # nothing half-built left
    with warnings.catch_warnings():                         # warned once per process
        warnings.simplefilter("error", _aot.KernelBuildWarning)
        again = simulate_hybrid(system, (0.0, 1.0), x0, engine="exact", rtol=1e-11, atol=1e-13)
    assert_identical(res, again)
    kenv.setenv("SOLVERS_KERNEL_DIR", str(kernel_dir))       # and it equals the AOT result
    assert_identical(res, simulate_hybrid(system, (0.0, 1.0), x0, engine="exact", rtol=1e-11,
                                          atol=1e-13))
    assert _aot.kernel_info()["kind"] == "aot"


def test_failing_build_subprocess_reports_its_reason(kenv, tmp_path):
    """The real builder: the child refuses sources that do not hash as expected."""
    kenv.setattr(_aot._jitcache, "sources_digest", lambda: "0" * 40)
    with pytest.raises(RuntimeError, match="sources changed"):
        _aot.ensure_kernel(tmp_path)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("damage", ["garbage", "truncated", "bit flip", "empty"])
def test_corrupt_kernel_is_rebuilt(kernel_dir, kenv, tmp_path, damage):
    good = good_kernel(kernel_dir)
    data = good.read_bytes()
    bad = {"garbage": b"\x7fELF" + bytes(4096), "truncated": data[:len(data) // 2],
           "bit flip": data[:4096] + bytes([data[4096] ^ 1]) + data[4097:], "empty": b""}[damage]
    path = tmp_path / good.name
    path.write_bytes(bad)
    calls = []
    kenv.setattr(_aot, "_build", fake_builder(good, calls))
    kenv.setenv("SOLVERS_KERNEL_DIR", str(tmp_path))
    run = _aot.kernel_run()                 # a truncated file, if mapped, would crash here
    assert len(calls) == 1
    assert _aot.kernel_info() == {"kind": "aot", "path": str(path), "built": True,
                                  "reason": None}
    assert path.read_bytes() == data
    assert run is not None and [f.name for f in tmp_path.iterdir()] == [good.name]
    system, x0 = parabola()
    check_parabola(simulate_hybrid(system, (0.0, 1.0), x0, engine="exact", rtol=1e-11,
                                   atol=1e-13))


def test_kernel_for_other_sources_is_not_trusted(kernel_dir, kenv, tmp_path):
    good = good_kernel(kernel_dir)
    key = _aot.kernel_key()
    other = key[:16] + ("0" if key[16] != "0" else "1") + key[17:]    # same file name
    with pytest.raises(_aot.KernelLoadError):
        _aot._load(good, other)
    # at the path of `other`: its seal names another key, so it is dropped and rebuilt
    shutil.copy(good, tmp_path / good.name)
    calls = []
    kenv.setattr(_aot, "_build", fake_builder(good, calls))
    kenv.setattr(_aot, "kernel_key", lambda cpu=None, digest=None: other)
    with pytest.raises(_aot.KernelLoadError):      # (the fake build is not for `other`)
        _aot.ensure_kernel(tmp_path)
    assert calls == [other] and list(tmp_path.iterdir()) == []


def test_source_edit_changes_the_kernel(kernel_dir, kenv, tmp_path):
    good = good_kernel(kernel_dir)
    shutil.copy(good, tmp_path / good.name)
    kenv.setattr(_aot._jitcache, "sources_digest", lambda: "f" * 40)
    assert _aot.kernel_path(directory=tmp_path) != tmp_path / good.name
    calls = []
    kenv.setattr(_aot, "_build", fake_builder(good, calls))
    with pytest.raises(ImportError):               # the copy's init symbol has the old name
        _aot.ensure_kernel(tmp_path)
    assert len(calls) == 1


def test_concurrent_builds_both_succeed(kernel_dir, kenv, tmp_path):
    good = good_kernel(kernel_dir)
    calls, results, errors = [], [], []
    kenv.setattr(_aot, "_build", fake_builder(good, calls, delay=0.3))

    def worker():
        try:
            results.append(_aot.ensure_kernel(tmp_path))
        except Exception as exc:    # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=worker) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(calls) == 2
    assert all(built for _, _, built in results)
    assert [f.name for f in tmp_path.iterdir()] == [good.name]
    assert (tmp_path / good.name).read_bytes() == good.read_bytes()
    mod, _, built = _aot.ensure_kernel(tmp_path)
    assert not built and mod.kernel_id() == results[0][0].kernel_id()


def test_prebuild_command(kernel_dir, tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("SOLVERS_KERNEL")}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    cmd = [sys.executable, "-m", "solvers.build_kernel"]
    ok = subprocess.run(cmd + ["--dir", str(kernel_dir)], env=env, capture_output=True,
                        text=True, timeout=600)
    assert ok.returncode == 0 and "up to date" in ok.stdout and str(kernel_dir) in ok.stdout
    missing = subprocess.run(cmd + ["--check", "--dir", str(tmp_path)], env=env,
                             capture_output=True, text=True, timeout=60)
    assert missing.returncode == 1 and "missing" in missing.stdout
