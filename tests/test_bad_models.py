"""The corpus of broken model files, ``tests/bad_models/``: each is refused as a user
meets it, with exit status 2 and one paragraph that names the file, the line and the
element, and no traceback.

Structural problems are found by ``bg check``; problems of the numbers (signs, schedules,
singular loops at the file's values) by ``bg simulate``. Each row says which.
"""
import os
import re

import pytest

from tests.helpers import run_cli

HERE = os.path.join(os.path.dirname(__file__), "bad_models")

# file, command, line, element, a fragment of the message
CASES = [
    ("conflicting_sources.yaml", "check", 7, "S2", "causality conflict"),
    ("missing_parameter.yaml", "check", 6, "R", "missing parameter"),
    ("non_numeric_parameter.yaml", "check", 3, "R", "unexpected token"),
    ("non_finite_parameter.yaml", "check", 3, "R", "not a finite number"),
    ("negative_capacitance.yaml", "check", 8, "C", "must be > 0"),
    ("zero_inductance.yaml", "simulate", 8, "L", "must be > 0"),
    ("negative_resistance.yaml", "check", 7, "R", "must be >= 0"),
    ("zero_modulus.yaml", "check", 6, "T", "non-zero"),
    ("unknown_element_type.yaml", "check", 6, "X", "unknown element type 'Q'"),
    ("bond_to_nothing.yaml", "check", 7, "ghost", "unknown element"),
    ("doubly_connected_port.yaml", "check", 8, "T", "doubly connected"),
    ("duplicate_element.yaml", "check", 7, "R", "duplicate"),
    ("expression_call.yaml", "check", 3, "E", "unexpected character"),
    ("expression_attribute.yaml", "check", 3, "R", "unexpected character '.'"),
    ("expression_unknown_function.yaml", "check", 3, "R", "unknown function 'eval'"),
    ("expression_deep.yaml", "check", 3, "R", "nested too deeply"),
    ("division_by_zero.yaml", "check", 3, "R", "not a finite real number"),
    ("pwm_bad_duty.yaml", "simulate", 8, "Q", "duty must be in [0, 1]"),
    ("table_unsorted.yaml", "simulate", 8, "T", "must be sorted"),
    ("singular_loop.yaml", "simulate", 8, "a", "loop through a, R1, n, R2 is singular"),
    ("unit_mismatch.yaml", "check", 10, "R", "kg"),
    ("non_monotone_law.yaml", "simulate", 7, "R", "not monotone"),
]


@pytest.mark.parametrize("name, command, line, element, fragment", CASES,
                         ids=[c[0] for c in CASES])
def test_each_broken_file_is_refused_with_a_located_paragraph(capsys, name, command, line,
                                                              element, fragment):
    path = os.path.join(HERE, name)
    argv = [command, path] + (["--t-end", "1e-3", "--quiet"] if command == "simulate" else [])
    code, out, err = run_cli(capsys, *argv)
    assert code == 2, (out, err)
    assert "Traceback" not in err and "internal error" not in err
    body = err.strip()
    assert "\n\n" not in body and len(body.splitlines()) <= 4      # one paragraph
    m = re.search(rf"{re.escape(name)}:{line}:(\d+): ", body)
    assert m, body                                     # file:line:column
    text = open(path, encoding="utf-8").read().splitlines()[line - 1]
    if text.lstrip().startswith(f"{element}:"):        # the column of the element's key
        assert int(m.group(1)) == len(text) - len(text.lstrip()) + 1, (body, text)
    assert f"element '{element}'" in body, body
    assert fragment in body, body


def test_every_file_in_the_corpus_is_in_a_table():
    """A file added to tests/bad_models/ without a row here would prove nothing."""
    from tests.test_loader import BAD_MODEL_CASES
    tabled = {c[0] for c in CASES} | {c[0] for c in BAD_MODEL_CASES}
    assert sorted(os.listdir(HERE)) == sorted(f for f in tabled if not f.startswith("<"))
