"""Keep numba's on-disk cache consistent across the kernel modules.

numba keys a cached function on its own source file only, but the exact
engine's ``run`` compiles in code from several modules; after an edit to,
say, ``exact/scan.py`` the cached ``run`` would be stale. When the first of the
package's numba modules is imported (:mod:`solvers._linalg` calls :func:`refresh`;
``import solvers`` does not), we hash every module the compiled code is built from and,
when the hash changed, drop this package's numba cache files (``*.nbi``/``*.nbc`` in
``solvers/__pycache__`` and ``solvers/exact/__pycache__``; a custom ``NUMBA_CACHE_DIR``
is left alone).
The same hash names the ahead-of-time compiled kernel (:mod:`solvers.exact.aot`).

Examples
--------
>>> from solvers._jitcache import sources_digest
>>> len(sources_digest())
40
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

_HERE = Path(__file__).resolve().parent
_SOURCES = ("_linalg.py", "affine.py", "exact/layout.py", "exact/kmath.py", "exact/select.py",
            "exact/roots.py", "exact/scan.py", "exact/step.py", "exact/codes.py", "exact/eig.py",
            "exact/stats.py", "exact/kernel.py")


def sources_digest():
    """SHA-1 of the modules the compiled kernels are built from."""
    h = hashlib.sha1()
    for name in _SOURCES:
        h.update((_HERE / name).read_bytes())
    return h.hexdigest()


def refresh():
    """Drop stale numba cache files of this package (best effort, never raises)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    cache = _HERE / "__pycache__"
    stamp = cache / "numba_kernels.sha1"
    try:
        digest = sources_digest()
        if stamp.exists() and stamp.read_text() == digest:
            return
        for folder in (cache, _HERE / "exact" / "__pycache__"):
            if folder.is_dir():
                for pattern in ("*.nbi", "*.nbc"):
                    for f in folder.glob(pattern):
                        f.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        pass
