"""``import solvers`` has no side effects: no numba, no file touched; the stale-cache
check runs when the package's first numba module is imported."""
from __future__ import annotations

import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PROBE = ("import sys, json\n"
         "import solvers\n"
         "before = sorted(m for m in ('numba', 'solvers._jitcache', 'scipy.integrate')"
         " if m in sys.modules)\n"
         "import solvers._linalg\n"
         "print(json.dumps({'before': before, 'after': 'solvers._jitcache' in sys.modules}))\n")


def test_import_solvers_loads_no_numba_and_checks_no_cache():
    proc = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                          cwd=ROOT, env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"})
    assert proc.returncode == 0, proc.stderr
    probe = json.loads(proc.stdout.strip().splitlines()[-1])
    assert probe == {"before": [], "after": True}
