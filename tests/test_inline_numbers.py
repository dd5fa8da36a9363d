"""A bare number on an element field is a parameter named ``<element>_<field>`` (README), in
YAML and in the DSL, and it can be overridden. Reference: Ohm's law and the RC step."""
import math

import pytest

from bondgraph import loads, simulate
from bondgraph.cli import main
from bondgraph.errors import ModelError
from bondgraph.model import Model

RC = """bondgraph: 1
name: rc
parameters: {E: 3.0}
elements:
  E: {type: Se, value: E}
  j: {type: "1"}
  R: {type: R, value: 2.0}
  C: {type: C, value: 0.5, initial: 0.0}
bonds: [E -> j, j -> R, j -> C]
"""


def _charge(res, E=3.0, R=2.0, C=0.5, t=1.0):
    return float(res["C.e"][-1]), E * (1.0 - math.exp(-t / (R * C)))


def test_yaml_numbers_become_parameters_that_can_be_overridden(tmp_path):
    spec = loads(RC)
    assert {p.name for p in spec.parameters} >= {"R_value", "C_value", "C_initial"}
    got, want = _charge(simulate(spec, t_end=1.0))
    assert got == pytest.approx(want, rel=1e-9)
    res = simulate(spec, t_end=1.0, overrides={"R_value": 4.0})
    assert res.ledger.relative_residual() < 1e-9
    got, want = _charge(res, R=4.0)
    assert got == pytest.approx(want, rel=1e-9)


def test_cli_set_on_an_inline_number(tmp_path, capsys):
    path = tmp_path / "rc.yaml"
    path.write_text(RC)
    assert main(["simulate", str(path), "--set", "R_value=4", "--t-end", "1"]) == 0
    out = capsys.readouterr().out
    assert f"C.e          final  {3.0 * (1 - math.exp(-0.5)):.6g}" in out


def test_dsl_numbers_become_parameters():
    m = Model("rc"); m.parameters(E=3.0)
    m.Se("E", "E"); m.junction1("j"); m.R("R", 2.0); m.C("C", 0.5, initial=0.0)
    m.bonds("E -> j", "j -> R", "j -> C")
    got, want = _charge(simulate(m.spec(), t_end=1.0))
    assert got == pytest.approx(want, rel=1e-9)


def test_inline_number_clashing_with_a_parameter_is_an_error():
    with pytest.raises(ModelError, match="would become parameter 'R_value'"):
        loads(RC.replace("parameters: {E: 3.0}", "parameters: {E: 3.0, R_value: 1.0}"))
    m = Model("rc"); m.parameters(R_value=1.0)
    with pytest.raises(ModelError, match="would become parameter 'R_value'"):
        m.R("R", 2.0)
