"""Bad input: one test per validation error, each naming the element and the line.

Also checks that all problems are reported at once, and the CLI contract
(exit status 2, message with file:line, no traceback).
"""
import textwrap

import pytest

from bondgraph import ModelErrors, CausalityConflict, loads
from bondgraph.cli import main
from bondgraph.graph import build_graph
from bondgraph.causality import assign_causality
from tests.helpers import nocol

GOOD = """\
bondgraph: 1
name: rc
parameters:
  E: 1.0
  R: 2.0
  C: 0.5
elements:
  E: {type: Se, value: E}
  R: {type: R, value: R}
  C: {type: C, value: C}
  j: {type: "1"}
bonds:
  - E -> j
  - j -> R
  - j -> C
"""


def errors_of(text):
    with pytest.raises(ModelErrors) as info:
        build_graph(loads(textwrap.dedent(text), file="m.yaml"))
    return info.value


def test_good_model_is_valid():
    build_graph(loads(GOOD, file="m.yaml"))


def test_unknown_element_type_names_element_and_line():
    err = errors_of(GOOD.replace("C: {type: C, value: C}", "C: {type: Q, value: C}"))
    assert "m.yaml:10: element 'C': unknown element type 'Q'" in nocol(str(err))


def test_dangling_port_names_element_and_line():
    err = errors_of(GOOD.replace("  - j -> C\n", ""))
    assert "m.yaml:10: element 'C': dangling port" in nocol(str(err))


def test_doubly_connected_port():
    err = errors_of(GOOD + "  - E -> R\n")
    msg = str(err)
    assert "m.yaml:8: element 'E': doubly connected port" in nocol(msg)
    assert "m.yaml:9: element 'R': doubly connected port" in nocol(msg)


def test_duplicate_name():
    text = GOOD.replace("  j: {type: \"1\"}\n", "  j: {type: \"1\"}\n  R: {type: R, value: R}\n")
    err = errors_of(text)
    assert "m.yaml:12: element 'R': duplicate name (first defined at line 9)" in nocol(str(err))


def test_bond_to_unknown_element():
    err = errors_of(GOOD.replace("  - j -> C\n", "  - j -> C\n  - j -> Cx\n"))
    assert "m.yaml:16: element 'Cx': bond 'b4' (j -> Cx) names an unknown element" in nocol(str(err))


def test_missing_parameter():
    err = errors_of(GOOD.replace("R: {type: R, value: R}", "R: {type: R, value: R*k}"))
    assert "m.yaml:9: element 'R': value uses 'k': missing parameter" in nocol(str(err))


def test_junction_with_fewer_than_two_bonds():
    text = GOOD.replace("  j: {type: \"1\"}\n", "  j: {type: \"1\"}\n  lonely: {type: \"0\"}\n")
    text = text.replace("  - E -> j\n", "  - E -> j\n  - lonely -> j\n")
    err = errors_of(text)
    assert "m.yaml:12: element 'lonely': junction with fewer than two bonds (1)" in nocol(str(err))


def test_signal_that_names_nothing():
    err = errors_of(GOOD + "signals:\n  x: {integral_of: nowhere}\n")
    assert "m.yaml:17: element 'x': signal 'x' names nothing: no element 'nowhere'" in nocol(str(err))


def test_all_problems_reported_at_once():
    text = GOOD.replace("C: {type: C, value: C}", "C: {type: Q, value: C}")
    text = text.replace("R: {type: R, value: R}", "R: {type: R, value: R*k}")
    text += "signals:\n  x: {integral_of: nowhere}\n"
    err = errors_of(text)
    assert len(err.errors) == 3
    assert str(err).startswith("3 problems in the model:")


def test_bad_expression_syntax_is_located():
    err = errors_of(GOOD.replace("value: R}", "value: \"R*(2+\"}"))
    assert "m.yaml:9: element 'R': value:" in nocol(str(err))


def test_yaml_syntax_error_has_line():
    with pytest.raises(Exception) as info:
        loads("bondgraph: 1\nelements: {a: [\n", file="bad.yaml")
    assert "bad.yaml:" in str(info.value) and "invalid YAML" in str(info.value)


def test_unsupported_format_version():
    with pytest.raises(ModelErrors, match=r"m.yaml:1:\d+: unsupported format version '7'"):
        loads(GOOD.replace("bondgraph: 1", "bondgraph: 7"), file="m.yaml")


def test_yaml_tags_are_refused_by_safe_loader():
    evil = GOOD.replace("E: 1.0", "E: !!python/object/apply:os.system ['true']")
    with pytest.raises(Exception) as info:
        loads(evil, file="m.yaml")
    assert "m.yaml" in str(info.value)


def test_two_effort_sources_on_one_zero_junction_is_a_conflict():
    text = """\
    bondgraph: 1
    parameters: {E1: 1.0, E2: 2.0, R: 1.0}
    elements:
      E1: {type: Se, value: E1}
      E2: {type: Se, value: E2}
      R: {type: R, value: R}
      n: {type: "0"}
    bonds: [E1 -> n, E2 -> n, n -> R]
    """
    bg = build_graph(loads(textwrap.dedent(text), file="m.yaml"))
    with pytest.raises(CausalityConflict) as info:
        assign_causality(bg)
    assert set(info.value.elements) >= {"E1", "E2", "n"}
    assert "m.yaml:5: element 'E2'" in nocol(str(info.value))


@pytest.mark.parametrize("command", ["check", "equations", "simulate"])
def test_cli_bad_model_exit_2_no_traceback(tmp_path, capsys, command):
    f = tmp_path / "bad.yaml"
    f.write_text(GOOD.replace("C: {type: C, value: C}", "C: {type: Q, value: C}"))
    out = tmp_path / "out.csv"
    extra = ["--out", str(out)] if command == "simulate" else []
    assert main([command, str(f), *extra]) == 2
    err = capsys.readouterr().err
    assert f"{f}:10: element 'C': unknown element type 'Q'" in nocol(err)
    assert "Traceback" not in err
    assert not out.exists()


def test_cli_bad_set_value_exit_2(tmp_path, capsys):
    f = tmp_path / "m.yaml"
    f.write_text(GOOD)
    assert main(["simulate", str(f), "--set", "R=abc"]) == 2
    assert main(["simulate", str(f), "--set", "nope=1"]) == 2
    err = capsys.readouterr().err
    assert "R=abc" in err and "nope" in err
