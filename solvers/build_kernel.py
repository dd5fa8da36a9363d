"""Prebuild the exact engine's ahead-of-time compiled kernel, and the nonlinear segments'.

``python -m solvers.build_kernel`` compiles the kernel for the current
sources and toolchain (40-110 s on a 2-core VM) into the kernel cache
(``$SOLVERS_KERNEL_DIR`` or ``~/.cache/bondgraph-sim/kernels``), or finds it
there, and prints where and how long it took; then it compiles the stiff engine's
``EXPRB`` segments (:mod:`solvers.nonlinear`) into numba's cache (about 20 s, once). Options: ``--dir DIR``,
``--cpu generic|host``, ``--force`` (rebuild), ``--check`` (exit 1 if it is
missing, build nothing). Exit status 1 also means the build failed: the
exact engine then falls back to numba's JIT (see :mod:`solvers.exact.aot`).

Examples
--------
>>> from solvers.build_kernel import main
>>> import tempfile
>>> main(["--check", "--dir", tempfile.mkdtemp()])  # doctest: +ELLIPSIS
kernel missing: ...
1
"""
from __future__ import annotations

import argparse
import sys
import time

from .exact import aot as _aot


def main(argv=None):
    """Command-line entry point; returns the exit status."""
    ap = argparse.ArgumentParser(prog="python -m solvers.build_kernel", description=__doc__
                                 .split("\n\n")[0])
    ap.add_argument("--dir", help="kernel directory (default: $SOLVERS_KERNEL_DIR or the "
                    "user cache)")
    ap.add_argument("--cpu", choices=("generic", "host"), help="target CPU (default: "
                    "$SOLVERS_KERNEL_CPU or generic)")
    ap.add_argument("--force", action="store_true", help="rebuild even if present")
    ap.add_argument("--check", action="store_true", help="only check that it is present")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if args.check:
        key = _aot.kernel_key(args.cpu)
        path = _aot.kernel_path(key, args.dir)
        try:
            _aot._load(path, key)
        except (ImportError, OSError):
            print(f"kernel missing: {path}")
            return 1
        print(f"kernel present: {path}")
        return 0
    try:
        _, path, built = _aot.ensure_kernel(args.dir, cpu=args.cpu, force=args.force)
    except Exception as exc:
        print(f"kernel build failed ({type(exc).__name__}: {exc}); the exact engine will use "
              "numba's JIT kernel", file=sys.stderr)
        return 1
    what = "built" if built else "up to date"
    print(f"kernel {what}: {path} ({time.perf_counter() - t0:.1f} s)")
    t0 = time.perf_counter()
    from .nonlinear import warm_up
    warm_up()
    print(f"nonlinear segments (EXPRB) compiled or loaded: {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
