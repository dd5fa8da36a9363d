"""Ahead-of-time compiled kernel of the exact engine, loaded without numba.

Importing numba and loading a cached ``njit`` function costs most of a
second per process. :func:`kernel_run` instead returns ``run`` from a native
extension module compiled once, with ``numba.pycc``, from exactly the kernel
sources in this package (:func:`solvers._jitcache.sources_digest`) and this
toolchain (numba, numpy, Python ABI, machine, target CPU). Loading it imports
neither numba nor llvmlite.

The module is looked up in ``$SOLVERS_KERNEL_DIR``, by default
``$XDG_CACHE_HOME/bondgraph-sim/kernels`` (``~/.cache/...``). When it is
missing it is built there (in a subprocess, into a temporary directory, then
moved into place with ``os.replace``: concurrent builds are harmless and a
failed one leaves nothing behind). Each file ends with a seal (its key and a
SHA-256 of its bytes, checked before the loader maps it: a truncated shared
object would crash the process); a file that fails it, does not load, or
whose embedded key differs is rebuilt, never trusted. Prebuild with
``python -m solvers.build_kernel``.

``numba.pycc`` is deprecated upstream (pending deprecation since numba
0.57). If it disappears, or there is no C compiler, or the build fails for
any reason, :func:`kernel_run` warns once (:class:`KernelBuildWarning`, with
the reason) and returns the numba JIT ``solvers.exact.kernel.run``: results are
the same, only start-up is slower.

Environment
-----------
SOLVERS_KERNEL
    ``aot`` (default) or ``jit`` (always the numba JIT kernel).
SOLVERS_KERNEL_DIR
    Directory of the built kernels.
SOLVERS_KERNEL_CPU
    ``generic`` (default: portable x86-64/aarch64 baseline, as fast here) or
    ``host`` (this CPU's instruction set; the CPU is then part of the key).

Examples
--------
>>> from solvers.exact import aot
>>> len(aot.kernel_key())
40
>>> aot.kernel_path().name.startswith("bgkernel_")
True
"""
from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import re
import struct
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from .. import _jitcache

__all__ = ["kernel_run", "kernel_info", "kernel_dir", "kernel_key", "kernel_path", "ensure_kernel",
           "KernelBuildWarning", "KernelLoadError", "RUN_SIGNATURE"]

# Types of solvers.exact.kernel.run's arguments, as solvers.exact passes them:
# F, I, sched_t, sched_b, t_eval, SF, SI, EF, EI, RSF, RSI, ZF, ZI.
RUN_SIGNATURE = ("i8(f8[::1], i8[::1], f8[::1], i8[::1], f8[::1], f8[:, ::1], i8[::1], f8[::1], "
                 "i8[:, ::1], f8[:, ::1], i8[:, ::1], f8[::1], i8[::1])")
FORMAT = 1                  # bump when the build recipe below changes
BUILD_TIMEOUT = 1800.0      # seconds
KEEP = 8                    # kernels kept per directory (newest first)
_PKG_PARENT = str(Path(__file__).resolve().parents[2])     # holds the solvers package
_SUFFIX = importlib.machinery.EXTENSION_SUFFIXES[0]


class KernelBuildWarning(RuntimeWarning):
    """The AOT kernel could not be built or loaded; the numba JIT kernel is used."""


class KernelLoadError(ImportError):
    """A kernel file exists but is not the one these sources need."""


# ---- key and location --------------------------------------------------------------------

def kernel_dir():
    """Directory of the built kernels (``$SOLVERS_KERNEL_DIR`` or the user cache)."""
    d = os.environ.get("SOLVERS_KERNEL_DIR")
    if d:
        return Path(d).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "bondgraph-sim" / "kernels"


def _cpu():
    cpu = os.environ.get("SOLVERS_KERNEL_CPU", "generic").strip().lower() or "generic"
    if cpu not in ("generic", "host"):
        raise ValueError(f"SOLVERS_KERNEL_CPU must be 'generic' or 'host', not {cpu!r}")
    return cpu


def _host_cpu_id():
    """This CPU's model and ISA flags (cheap: no llvmlite), for host-specific keys."""
    try:
        text = Path("/proc/cpuinfo").read_text()
        fields = [ln for ln in text.splitlines()[:64]
                  if ln.split(":")[0].strip() in ("model name", "flags", "Features", "CPU part")]
        return hashlib.sha1("\n".join(fields).encode()).hexdigest()[:12]
    except OSError:
        import platform
        return platform.processor() or "unknown"


def _numba_version():
    """numba's version without importing it (importlib.metadata costs ~60 ms)."""
    spec = importlib.util.find_spec("numba")
    if spec is None or not spec.origin:
        return "none"
    try:
        text = (Path(spec.origin).parent / "_version.py").read_text()
    except OSError:
        return "unknown:" + spec.origin
    v = re.search(r'"version":\s*"([^"]*)"', text)
    rev = re.search(r'"full-revisionid":\s*"([^"]*)"', text)
    rev = rev.group(1) if rev else hashlib.sha1(text.encode()).hexdigest()
    return f"{v.group(1) if v else '?'}+{rev[:12]}"


def toolchain(cpu=None):
    """Everything besides the sources that the built module depends on."""
    cpu = cpu or _cpu()
    machine = os.uname().machine if hasattr(os, "uname") else sys.platform
    return {"format": str(FORMAT), "signature": RUN_SIGNATURE, "numba": _numba_version(),
            "numpy": np.__version__, "python": sys.implementation.cache_tag, "abi": _SUFFIX,
            "machine": machine, "cpu": cpu if cpu == "generic" else f"host-{_host_cpu_id()}"}


def kernel_key(cpu=None, digest=None):
    """SHA-1 naming the kernel built from these sources with this toolchain."""
    parts = dict(toolchain(cpu), sources=digest or _jitcache.sources_digest())
    return hashlib.sha1(repr(sorted(parts.items())).encode()).hexdigest()


def _name(key):
    return "bgkernel_" + key[:16]


def _kernel_id(key):
    """Integer the module returns from ``kernel_id()`` (other digits than its name)."""
    return int(key[16:31], 16)


def kernel_path(key=None, directory=None):
    """Path of the extension module for ``key`` (default: the current sources)."""
    key = key or kernel_key()
    return Path(directory or kernel_dir()) / (_name(key) + _SUFFIX)


# ---- seal, load, build ---------------------------------------------------------------

_MAGIC = b"BGKERNEL"
_TAIL = len(_MAGIC) + 40 + 8            # magic, key, payload length; then the SHA-256


def _sealed(data, key):
    """True if ``data`` ends with a valid seal for ``key``."""
    if len(data) < _TAIL + 32:
        return False
    body, tail = data[:-32], data[-32 - _TAIL:-32]
    return (tail[:8] == _MAGIC and tail[8:48] == key.encode()
            and struct.unpack("<Q", tail[48:])[0] == len(body) - _TAIL
            and hashlib.sha256(body).digest() == data[-32:])


def _seal(path, key):
    """Append the seal to a freshly built module (loaders ignore trailing bytes)."""
    data = Path(path).read_bytes()
    if not _sealed(data, key):
        body = data + _MAGIC + key.encode() + struct.pack("<Q", len(data))
        Path(path).write_bytes(body + hashlib.sha256(body).digest())


def _load(path, key):
    """Import the extension at ``path`` after checking that it was built for ``key``."""
    if not _sealed(Path(path).read_bytes(), key):
        raise KernelLoadError(f"{path} is truncated, corrupt or not built for these sources")
    spec = importlib.util.spec_from_file_location(_name(key), str(path))
    if spec is None or spec.loader is None:
        raise KernelLoadError(f"{path} is not an extension module")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    kid = getattr(mod, "kernel_id", None)
    if kid is None or not hasattr(mod, "run") or kid() != _kernel_id(key):
        raise KernelLoadError(f"{path} was built for other sources or another toolchain")
    return mod


def _build(out_dir, key, cpu, digest):
    """Compile the kernel into ``out_dir`` in a fresh interpreter; return the file.

    The child imports the sources afresh and checks they still hash to ``digest``
    (so the module holds exactly the code ``key`` names).
    """
    import subprocess
    code = (f"import sys; sys.path.insert(0, {_PKG_PARENT!r}); "
            "from solvers.exact.aot import _compile_main; _compile_main(sys.argv[1:])")
    args = [sys.executable, "-c", code, str(out_dir), key, cpu, digest]
    p = subprocess.run(args, capture_output=True, text=True, timeout=BUILD_TIMEOUT,
                       stdin=subprocess.DEVNULL)
    path = Path(out_dir) / (_name(key) + _SUFFIX)
    if p.returncode != 0 or not path.is_file():
        lines = [ln for ln in (p.stderr or p.stdout or "").strip().splitlines() if ln.strip()]
        raise RuntimeError(f"kernel build failed (exit {p.returncode}): "
                           + (lines[-1] if lines else "no output"))
    return path


def _compile_main(argv):
    """Child side of :func:`_build`: ``out_dir key cpu digest`` (imports numba)."""
    import inspect
    import tempfile
    out_dir, key, cpu, digest = argv
    if _jitcache.sources_digest() != digest:
        raise RuntimeError("kernel sources changed before the build started")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PendingDeprecationWarning)   # pycc is deprecated
        from numba.core.sigutils import normalize_signature
        from numba.pycc import CC
    from . import kernel
    py_run = kernel.run.py_func
    n_args = len(normalize_signature(RUN_SIGNATURE)[0])
    if len(inspect.signature(py_run).parameters) != n_args:
        raise RuntimeError(f"solvers.exact.kernel.run does not take the {n_args} arguments of "
                           "RUN_SIGNATURE (update solvers/exact/aot.py)")
    kid = _kernel_id(key)

    def kernel_id():
        return kid

    cc = CC(_name(key), source_module=kernel)
    cc.output_dir = out_dir
    cc.target_cpu = "host" if cpu == "host" else ""
    cc.verbose = False
    cc.export("run", RUN_SIGNATURE)(py_run)
    cc.export("kernel_id", "i8()")(kernel_id)
    tempfile.tempdir = out_dir          # pycc's scratch files go (and are removed) with it
    cc.compile()
    if _jitcache.sources_digest() != digest:
        raise RuntimeError("kernel sources changed during the build")


def _prune(directory, current):
    """Drop old kernels (all but the ``KEEP`` newest) and scratch dirs over a day old."""
    import shutil
    try:
        files = sorted(directory.glob("bgkernel_*" + _SUFFIX), key=lambda f: f.stat().st_mtime,
                       reverse=True)
        for f in files[KEEP:]:
            if f != current:
                f.unlink(missing_ok=True)
        for d in directory.glob(".build-*"):
            if time.time() - d.stat().st_mtime > 86400:
                shutil.rmtree(d, ignore_errors=True)
    except OSError:
        pass


def ensure_kernel(directory=None, *, cpu=None, force=False):
    """Load the kernel for the current sources, building it first if needed.

    Parameters
    ----------
    directory : path, optional
        Default :func:`kernel_dir`.
    cpu : {"generic", "host"}, optional
        Default ``$SOLVERS_KERNEL_CPU`` or ``"generic"``.
    force : bool
        Rebuild even if a valid kernel exists.

    Returns
    -------
    module, Path, bool
        The loaded extension (``run``, ``kernel_id``), its path, whether it was built now.

    Raises
    ------
    Exception
        Whatever made the build fail (no ``numba.pycc``, no C compiler, ...).
    """
    import shutil
    import tempfile
    cpu = cpu or _cpu()
    digest = _jitcache.sources_digest()
    key = kernel_key(cpu, digest)
    directory = Path(directory or kernel_dir())
    path = kernel_path(key, directory)
    if path.exists() and not force:
        try:
            return _load(path, key), path, False
        except (ImportError, OSError):      # corrupt, truncated, foreign: rebuild it
            path.unlink(missing_ok=True)
    directory.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=directory))
    try:
        if sys.stderr is not None:          # said, never hidden inside a first run
            print(f"solvers: compiling the exact-engine kernel into {directory} (once per "
                  "kernel version and machine, about a minute; `python -m "
                  "solvers.build_kernel` does it ahead)", file=sys.stderr, flush=True)
        built = _build(tmp, key, cpu, digest)
        _seal(built, key)
        # load the file we built (not whatever sits at `path`), then publish it
        mod = _load(built, key)
        os.replace(built, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    _prune(directory, path)
    return mod, path, True


# ---- the entry point ---------------------------------------------------------------------

_MEMO = {}


def _resolve(mode):
    if mode == "jit":
        from .kernel import run
        return run, {"kind": "jit", "path": None, "built": False, "reason": "SOLVERS_KERNEL=jit"}
    if mode != "aot":
        raise ValueError(f"SOLVERS_KERNEL must be 'aot' or 'jit', not {mode!r}")
    try:
        mod, path, built = ensure_kernel()
        return mod.run, {"kind": "aot", "path": str(path), "built": built, "reason": None}
    except Exception as exc:      # any failure: the JIT kernel computes the same thing
        reason = f"{type(exc).__name__}: {exc}"
    warnings.warn(f"solvers: no ahead-of-time compiled exact-engine kernel ({reason}); using "
                  "the numba JIT kernel instead (same results, slower start-up). Set "
                  "SOLVERS_KERNEL=jit to choose it explicitly.", KernelBuildWarning, stacklevel=4)
    from .kernel import run
    return run, {"kind": "jit", "path": None, "built": False, "reason": reason}


def _memo_key():
    mode = os.environ.get("SOLVERS_KERNEL", "aot").strip().lower() or "aot"
    return mode, os.environ.get("SOLVERS_KERNEL_DIR"), os.environ.get("SOLVERS_KERNEL_CPU")


def kernel_run():
    """The exact engine's ``run``: AOT-compiled if possible, else the numba JIT one.

    Resolved once per process (and per setting of the ``SOLVERS_KERNEL*`` variables).

    Examples
    --------
    >>> run = kernel_run()          # builds the kernel the first time (about a minute)
    >>> kernel_info()["kind"] in ("aot", "jit")
    True
    """
    mk = _memo_key()
    hit = _MEMO.get(mk)
    if hit is None:
        hit = _MEMO[mk] = _resolve(mk[0])
    return hit[0]


def kernel_info():
    """How :func:`kernel_run` resolved (``kind``: ``aot``/``jit``, ``path``, ``built``,
    ``reason`` for the JIT), or None before the first call."""
    hit = _MEMO.get(_memo_key())
    return None if hit is None else dict(hit[1])
