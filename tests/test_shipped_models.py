"""Every shipped model runs with its own defaults (``bg simulate MODEL``, 1 s), on every
engine that claims it, and closes its energy balance.

The exact engine claims the models whose modes are all affine; on the others it refuses
with exit status 2 and says why. ``pwm_swing.yaml`` runs its whole swing by default (the
stiff engine's compiled EXPRB segments, about 10 s); the stiff engine forced on the
switched models (5-15 s each) is behind ``--runslow``; ``tests/test_switching.py`` runs
``pwm_swing.yaml`` through the diode threshold where it used to stop.
"""
import json
import os

import pytest

from tests.helpers import run_cli

MODELS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models")
SHIPPED = sorted(n[:-5] for n in os.listdir(MODELS) if n.endswith(".yaml"))
NONLINEAR = {"knee_full", "pwm_swing"}          # a modulated transformer: not affine
# the stiff engine forced on a switched model, 1 s: 12,800 to 60,000 PWM intervals, 5-15 s
# each (pwm_swing's default run is the same engine: it stays in)
SLOW = {(m, "stiff") for m in ("boost", "buck", "pwm_braking", "pwm_swing")}

CASES = [pytest.param(m, e, marks=pytest.mark.slow if (m, e) in SLOW else ())
         for m in SHIPPED for e in ("auto", "exact", "stiff")]


def test_the_shipped_models_are_the_ones_this_file_knows():
    assert SHIPPED == ["boost", "buck", "knee_full", "knee_reduced", "pwm_braking", "pwm_swing"]


@pytest.mark.parametrize("model, engine", CASES)
def test_every_shipped_model_runs_with_its_defaults(capsys, model, engine):
    code, out, err = run_cli(capsys, "simulate", os.path.join(MODELS, f"{model}.yaml"),
                             "--solver", engine, "--json", "--quiet")
    if engine == "exact" and model in NONLINEAR:
        assert code == 2 and "needs every mode to be affine" in err, err
        return
    assert code == 0, err
    summary = json.loads(out)
    energy = summary["energy"]
    scale = max(energy["total_supplied"], abs(energy["total_stored"]),
                energy["total_dissipated"], 1e-300)
    exact_or_compiled = summary["stats"]["engine"] == "exact" or \
        summary["stats"]["segments_compiled"] > 0
    tol = 1e-9 if exact_or_compiled else 1e-7
    assert abs(energy["residual"]) <= tol * scale, energy
    assert summary["stats"].get("n_resets", 0) == 0 or model not in ("pwm_braking", "pwm_swing")
