"""Loading model files (issue 9, the front door).

- Every kind of bad input is a ModelError, and exit status 2 from ``bg check`` with one
  paragraph naming the file, the line (and column, for the file's text) and the element:
  never an internal error, a traceback or a hang. One table, ``BAD_MODEL_CASES``, over
  ``tests/bad_models/`` and cases generated here (``<name>``); add a row per new file.
- Every key the loader accepts is documented in ``docs/model-format.md``.
- Device shorthands expand to today's primitives: ``models/pwm_braking.yaml`` (devices)
  and ``tests/reference/pwm_braking_primitives.yaml`` (the file as it was) derive
  identical equations and simulate to identical numbers.
"""
from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from bondgraph import ModelError, derive, load, loads, simulate
from bondgraph import yamlio
from bondgraph.elements import ELEMENT_TYPES, SWITCH_KINDS
from tests.helpers import run_cli, nocol

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
BAD = os.path.join(HERE, "bad_models")
MODELS = os.path.join(ROOT, "models")
BRAKING = os.path.join(MODELS, "pwm_braking.yaml")
PRIMITIVES = os.path.join(HERE, "reference", "pwm_braking_primitives.yaml")
DOC = os.path.join(ROOT, "docs", "model-format.md")

HEAD = "bondgraph: 1\nname: x\n"
RC = """\
bondgraph: 1
name: rc
parameters: {E: 1.0, R: 2.0, C: 0.5}
elements:
  S: {type: Se, value: E}
  j: {type: "1"}
  R: {type: R, value: R}
  C: {type: C, value: C}
bonds: [S -> j, j -> R, j -> C]
"""


@contextlib.contextmanager
def within(seconds):
    """Fail (instead of hanging the suite) if the block takes longer than ``seconds``."""
    def expired(signum, frame):
        raise TimeoutError(f"took longer than {seconds} s")
    old = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


# -- generated cases: name -> a function of tmp_path giving the path to load ------------------
def _write(tmp_path, name, data):
    f = tmp_path / name
    (f.write_bytes if isinstance(data, bytes) else f.write_text)(data)
    return str(f)


def _fifo(tmp_path):
    f = tmp_path / "fifo.yaml"
    os.mkfifo(f)
    return str(f)


def _symlink_to_dev_zero(tmp_path):
    f = tmp_path / "zero.yaml"
    os.symlink("/dev/zero", f)
    return str(f)


GENERATED = {
    # YAML nested 10,000 deep (a RecursionError once), in flow and in block style
    "<deep_flow_nesting>": lambda p: _write(p, "deep.yaml", HEAD + "description: " +
                                            "[" * 10_000 + "]" * 10_000 + "\n"),
    "<deep_mapping_nesting>": lambda p: _write(p, "deep.yaml", HEAD + "description: " +
                                               "{a: " * 10_000 + "1" + "}" * 10_000 + "\n"),
    "<deep_block_nesting>": lambda p: _write(p, "deep.yaml", HEAD + "description:\n  " +
                                             "- " * 10_000 + "x\n"),
    # an expression nested 10,000 deep, and one of 5,000 signs
    "<deep_expression>": lambda p: _write(p, "e.yaml", RC.replace(
        "value: R}", "value: '" + "(" * 4_000 + "R" + ")" * 4_000 + "'}")),
    "<long_expression>": lambda p: _write(p, "e.yaml", RC.replace(
        "value: R}", "value: '" + "(" * 10_000 + "R" + ")" * 10_000 + "'}")),
    "<sign_run>": lambda p: _write(p, "e.yaml", RC.replace("value: R}",
                                                           "value: '" + "-" * 5_000 + "R'}")),
    "<huge_file>": lambda p: _write(p, "huge.yaml", RC + ("#" * 99 + "\n") * 60_000),
    "<dev_zero>": lambda p: "/dev/zero",
    "<symlink_to_dev_zero>": _symlink_to_dev_zero,
    "<fifo>": _fifo,
    "<directory>": lambda p: str(p),
    "<missing_file>": lambda p: str(p / "no_such_model.yaml"),
}

# file (in tests/bad_models/, or <generated>), line, column, element, a fragment of the
# message. line None: the file alone is named; column None: no column (a content error);
# column "*": some column (where the parser gives up on a deep nesting depends on the parser:
# libyaml scans a flow collection ahead).
BAD_MODEL_CASES = [
    # the file is not UTF-8 text
    ("binary.yaml", 1, 1, None, "binary file"),
    ("latin1.yaml", 3, 25, None, "not UTF-8: byte 0xfc"),
    ("utf16.yaml", 1, 1, None, "UTF-16"),
    ("utf16_no_bom.yaml", 1, 2, None, "UTF-16"),
    ("control_character.yaml", 2, 14, None, "control character U+0007"),
    ("empty.yaml", 1, None, None, "empty model file"),
    # the YAML is not plain YAML
    ("yaml_syntax.yaml", 7, 25, None, "invalid YAML"),
    ("alias_bomb.yaml", 3, 4, None, "anchors ('&a') are not allowed"),
    ("python_tag.yaml", 4, 6, None, "tags ('!!python/object/apply:os.system') are not allowed"),
    ("two_documents.yaml", 10, 1, None, "one YAML document"),
    ("duplicate_key.yaml", 7, 26, "R", "duplicate key 'value' (first at column 16)"),
    ("duplicate_section.yaml", 10, 1, None, "duplicate key 'parameters' (first at line 3)"),
    ("<deep_flow_nesting>", 3, "*", None, "nested too deeply"),
    ("<deep_mapping_nesting>", 3, "*", None, "nested too deeply"),
    ("<deep_block_nesting>", 4, "*", None, "nested too deeply"),
    # unknown keys, with a "did you mean"
    ("unknown_key.yaml", 11, None, "Q", "unknown field 'dutty' of a pwm switch (did you mean "
                                        "'duty'?"),
    ("unknown_element_field.yaml", 7, None, "R", "unknown field 'valeu' (did you mean 'value'?"),
    ("unknown_top_key.yaml", 10, None, None, "unknown top-level key 'efficency' (did you mean "
                                             "'efficiency'?"),
    ("unknown_switch_kind.yaml", 11, None, "Q", "unknown switch kind 'pwn' (did you mean 'pwm'?"),
    ("diode_switch_option.yaml", 11, None, "D", "unknown field 'duty' of a diode switch"),
    ("unknown_parameter_field.yaml", 5, None, "R", "unknown field 'unti' (did you mean 'unit'?"),
    ("unknown_signal_field.yaml", 11, None, "x", "unknown field 'integral' (did you mean "
                                                 "'integral_of'?"),
    ("unknown_bond_field.yaml", 12, None, None, "unknown field 'too' (did you mean 'to'?"),
    ("unknown_efficiency_field.yaml", 10, None, None, "unknown field 'supplied' (did you mean "
                                                      "'supplied_by'?"),
    ("unknown_device_field.yaml", 9, None, "D1", "unknown field 'Vf' of a diode (did you mean "
                                                 "'V_f'?"),
    # a value of the wrong kind
    ("switch_list.yaml", 6, None, "j", "'switch' must be a name, got a list"),
    ("table_nan.yaml", 11, None, "T", "'.nan' is not a finite number"),
    ("boolean_value.yaml", 7, None, "R", "'yes' is not a number or expression"),
    ("description_list.yaml", 3, None, None, "'description' must be text, got a list"),
    ("not_a_mapping.yaml", 1, None, None, "the model file must be a mapping"),
    ("device_missing_terminal.yaml", 9, None, "D1", "a diode needs 'cathode'"),
    ("between_on_one_port.yaml", 7, None, "R", "a one-port (R) has one bond: place it with "
                                               "'at: <junction>'"),
    ("include_outside.yaml", 3, 10, None, "the file must be in this file's folder or below it"),
    ("<deep_expression>", 7, None, "R", "nested too deeply (more than 100 parentheses"),
    ("<long_expression>", 7, None, "R", "expression too long (20001 characters"),
    ("<sign_run>", 7, None, "R", "more than 100 signs in a row"),
    # not a model file at all
    ("<huge_file>", None, None, None, "model file too large"),
    ("<dev_zero>", None, None, None, "it is a character device, not a regular file"),
    ("<symlink_to_dev_zero>", None, None, None, "character device"),
    ("<fifo>", None, None, None, "it is a FIFO (named pipe), not a regular file"),
    ("<directory>", None, None, None, "it is a directory"),
    ("<missing_file>", None, None, None, "No such file or directory"),
]


def _path(name, tmp_path):
    return GENERATED[name](tmp_path) if name.startswith("<") else os.path.join(BAD, name)


def _check_message(msg, path, line, column, element, fragment):
    where = path if line is None else f"{path}:{line}" if column is None else \
        f"{path}:{line}:{column}"
    if column == "*":
        assert re.search(re.escape(f"{path}:{line}:") + r"\d+: ", msg), msg
    else:
        assert where + ":" in msg, msg
    if line is not None and column is None:             # a content error: its item's column
        assert re.search(re.escape(f"{path}:{line}:") + r"\d+: ", msg), msg
    if element is not None:
        assert f"element '{element}'" in msg, msg
    assert fragment in msg, msg


@pytest.mark.parametrize("name, line, column, element, fragment", BAD_MODEL_CASES,
                         ids=[c[0] for c in BAD_MODEL_CASES])
def test_bad_model_file_is_a_located_error(capsys, tmp_path, name, line, column, element,
                                           fragment):
    path = _path(name, tmp_path)
    with within(10), pytest.raises(ModelError) as info:
        load(path)
    assert len(str(info.value)) < 600, str(info.value)       # the head of the text only
    _check_message(str(info.value), path, line, column, element, fragment)
    with within(20):
        code, out, err = run_cli(capsys, "check", path)
    assert code == 2, (out, err)
    assert "Traceback" not in err and "internal error" not in err
    body = err.strip()
    assert body.startswith("bg check: ")
    assert "\n\n" not in body and len(body.splitlines()) <= 4      # one paragraph
    _check_message(body, path, line, column, element, fragment)


def test_every_bad_model_file_has_a_row():
    """tests/test_bad_models.py checks every file against both tables; this one only that
    the rows here name files that exist."""
    for name, *_ in BAD_MODEL_CASES:
        assert name.startswith("<") or os.path.exists(os.path.join(BAD, name)), name


def test_alias_bomb_and_deep_nesting_are_refused_at_once():
    bomb = open(os.path.join(BAD, "alias_bomb.yaml")).read()
    for text in (bomb, HEAD + "d: " + "[" * 100_000 + "]" * 100_000,
                 HEAD + "d: &x 1\ne: *x\n"):
        t = time.perf_counter()
        with within(10), pytest.raises(ModelError):
            loads(text, file="m.yaml")
        assert time.perf_counter() - t < 1.0


def test_aliases_without_anchors_and_every_tag_are_refused():
    with pytest.raises(ModelError, match=r"m.yaml:3:4: YAML aliases \('\*y'\)"):
        loads(HEAD + "d: *y\n", file="m.yaml")
    for tag in ("!!str 1.0", "!!float 1", "!custom x", "!!binary aGk="):
        with pytest.raises(ModelError, match=r"m.yaml:3:\d+: YAML tags .* are not allowed"):
            loads(RC.replace("E: 1.0", f"E: {tag}"), file="m.yaml")


def test_duplicate_keys_everywhere_are_errors_never_a_silent_override():
    cases = [
        (RC + "parameters: {E: 2.0}\n", r"m.yaml:10:1: duplicate key 'parameters'"),
        (RC.replace("{E: 1.0, R", "{E: 1.0, E: 3.0, R"),
         r"m.yaml:3:22: duplicate key 'E' in parameters \(first at column 14\)"),
        (RC.replace("R: 2.0", "R: {value: 2.0, value: 3.0}"), r"element 'R': duplicate key "
         r"'value'"),
        (RC.replace("  C: {type: C, value: C}\n", "  C: {type: C,\n      type: R, value: C}\n"),
         r"m.yaml:9:7: element 'C': duplicate key 'type' \(first at line 8\)"),
        (RC + "signals:\n  x: {integral_of: j, integral_of: R}\n", r"element 'x': duplicate"),
        (RC + "efficiency: {stored_in: C, stored_in: C, supplied_by: S}\n",
         r"duplicate key 'stored_in' in efficiency"),
    ]
    for text, pattern in cases:
        with pytest.raises(ModelError, match=pattern):
            loads(text, file="m.yaml")


def test_a_name_must_be_a_scalar_where_a_name_is_expected():
    cases = [
        (RC.replace("type: R, value: R", "type: [R], value: R"), "'type' must be a name"),
        (RC + "signals:\n  x: {integral_of: {a: 1}}\n", "'integral_of' must be a name"),
        (RC + "efficiency: {stored_in: [C], supplied_by: S}\n", "'stored_in' must be a name"),
        (RC.replace("bonds: [S -> j, j -> R, j -> C]", "bonds: [S -> j, j -> R, {from: j, "
                    "to: [C]}]"), "bond: 'to' must be a name"),
        (RC.replace("name: rc", "name: [rc]"), "'name' must be a name"),
        (RC.replace("bondgraph: 1", "bondgraph: [1]"), "unsupported format version"),
        (RC + "switches:\n  Q: {kind: [pwm]}\n", "'kind' must be a name"),
        (RC.replace("C: 0.5}", "C: {value: 0.5, unit: [F]}}"), "'unit' must be text"),
    ]
    for text, fragment in cases:
        with pytest.raises(ModelError) as info:
            loads(text, file="m.yaml")
        assert fragment in str(info.value) and "m.yaml:" in str(info.value), str(info.value)


def test_switch_options_are_checked_per_kind():
    sw = RC.replace('j: {type: "1"}', 'j: {type: "1", switch: W}') + "switches:\n  W: %s\n"
    cases = [
        ("{kind: pwm, duty: 0.5}", "pwm switch needs 'frequency'"),
        ("{kind: pwm, frequency: [1, 2]}", "'frequency' must be a number or an expression"),
        ("{kind: table, times: [0, 1]}", "table switch needs 'times' and 'states'"),
        ("{kind: table, times: [0, 1], states: [1]}", "table switch needs 'times' and "
         "'states' of equal length (got 2 and 1)"),
        ("{kind: table, times: 0, states: 1}", "'times' must be a list of numbers"),
        ("{kind: table, times: [0, .inf], states: [1, 0]}", "'times': '.inf' is not a finite number"),
        ("{kind: table, times: [0, 1e999], states: [1, 0]}", "'times': '1e999' is not a finite number"),
        ("{kind: diode, frequency: 1}", "unknown field 'frequency' of a diode switch"),
        ("{frequency: 1}", "switch needs 'kind'"),
    ]
    for opts, fragment in cases:
        with pytest.raises(ModelError) as info:
            loads(sw % opts, file="m.yaml")
        assert "m.yaml:11: element 'W': " + fragment in nocol(str(info.value)), str(info.value)
    ok = loads(sw % "{kind: pwm, frequency: 100, description: the gate}", file="m.yaml")
    assert ok.switches[0].options == (("frequency", 100.0),)


def test_content_errors_are_all_reported_at_once():
    text = RC.replace("R: {type: R, value: R}", "R: {type: R, valeu: R}").replace(
        "C: {type: C, value: C}", "C: {type: C, value: C, stat: true}") + "efficency: {}\n"
    with pytest.raises(ModelError) as info:
        loads(text, file="m.yaml")
    assert len(info.value.errors) == 3
    assert str(info.value).startswith("3 problems in the model:")


def test_a_bond_to_nothing_and_unknown_names_are_checked_by_the_graph(capsys, tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text(RC.replace("j -> C]", "j -> C, j -> ghost]"))
    code, _, err = run_cli(capsys, "check", str(f))
    assert code == 2 and f"{f}:9: element 'ghost': bond 'b4' (j -> ghost) names an unknown " \
                         "element 'ghost'" in nocol(err)
    f.write_text(RC.replace('j: {type: "1"}', 'j: {type: "1", switch: nowhere}'))
    code, _, err = run_cli(capsys, "check", str(f))
    assert code == 2 and "element 'j': names an unknown switch 'nowhere'" in err


def test_value_unit_text_and_bare_numbers():
    spec = loads(RC.replace("{E: 1.0, R: 2.0, C: 0.5}", "{E: 1.0, R: 1.6 ohm, C: 0.15 kg m^2}")
                 .replace("R: {type: R, value: R}", "R: {type: R, value: 2.5}"), file="m.yaml")
    p = {q.name: q for q in spec.parameters}
    assert (p["R"].value, p["R"].unit) == (1.6, "ohm")
    assert (p["C"].value, p["C"].unit) == (0.15, "kg m^2")
    assert spec.element("R").value == "R_value" and p["R_value"].value == 2.5
    # "2 * x" and "twelve ohms" are expressions (the latter a bad one, found later)
    spec = loads(RC.replace("R: 2.0", "R: 2 * E").replace("C: 0.5", "C: twelve ohms"))
    assert spec.parameter_values()["R"] == "2 * E"
    assert spec.parameter_values()["C"] == "twelve ohms"


def test_text_and_bytes_load_alike_and_a_utf8_bom_is_accepted():
    a = loads(RC, file="m.yaml")
    assert loads(RC.encode(), file="m.yaml") == a
    assert loads(b"\xef\xbb\xbf" + RC.encode(), file="m.yaml") == a
    assert loads("\ufeff" + RC, file="m.yaml") == a


def test_the_limits_are_those_of_expr():
    from bondgraph import expr
    assert yamlio.MAX_EXPRESSION_LENGTH == expr.MAX_LENGTH
    assert yamlio.MAX_EXPRESSION_DEPTH == expr.MAX_DEPTH


def test_loading_imports_neither_sympy_nor_networkx():
    """The warm path loads a model without sympy (bondgraph.expr is not imported)."""
    code = ("import sys; from bondgraph.yamlio import load; load(sys.argv[1]); "
            "print(sorted(m for m in ('sympy', 'networkx', 'numpy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code, BRAKING], capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == "[]"


# -- the documentation covers every key --------------------------------------------------------
def _documented():
    return set(re.findall(r"`([^`\s]+)`", open(DOC, encoding="utf-8").read()))


def test_every_key_the_loader_accepts_is_documented():
    keys = set(yamlio.TOP_KEYS) | set(yamlio.PARAMETER_KEYS) | set(yamlio.SIGNAL_KEYS) | \
        set(yamlio.ELEMENT_KEYS) | set(yamlio.EFFICIENCY_KEYS) | set(yamlio.BOND_KEYS)
    for kind, ks in yamlio.SWITCH_KEYS.items():
        keys |= {kind, *ks}
    for device, ks in yamlio.DEVICE_KEYS.items():
        keys |= {device, *ks}
    keys |= set(ELEMENT_TYPES) | set(SWITCH_KINDS) | {yamlio.GROUND}
    missing = sorted(keys - _documented())
    assert not missing, f"docs/model-format.md does not name: {missing}"
    assert set(SWITCH_KINDS) == set(yamlio.SWITCH_KEYS)


def test_every_function_of_the_grammar_is_documented():
    from bondgraph.expr import FUNCTIONS
    text = open(DOC, encoding="utf-8").read()
    listed = next(i for i, l in enumerate(text.splitlines()) if "sin cos tan" in l)
    words = " ".join(text.splitlines()[listed:listed + 2]).replace("`", " ").split()
    assert set(FUNCTIONS) <= set(words), sorted(set(FUNCTIONS) - set(words))


# -- device shorthands ------------------------------------------------------------------------
def _without_source(x):
    return {k: v for k, v in vars(x).items() if k != "source"}


def _by_ends(spec, signals):
    """``signals`` with a bond's (``b6.e``) named by its ends (``B->coil.e``): the two files
    number their bonds in other orders."""
    ends = {bd.name: f"{bd.tail}->{bd.head}" for bd in spec.bonds}
    out = {}
    for key, value in dict(signals).items():
        owner, dot, var = key.rpartition(".")
        out[f"{ends.get(owner, owner)}{dot}{var}" if dot else key] = value
    return out


def test_pwm_braking_devices_are_exactly_the_primitives():
    new, old = load(BRAKING), load(PRIMITIVES)
    assert {e.name: _without_source(e) for e in new.elements} == \
        {e.name: _without_source(e) for e in old.elements}
    assert [_without_source(w) for w in new.switches] == [_without_source(w) for w in old.switches]
    # Table I comes from the included file, first, as the old file listed it
    assert new.parameters == tuple(p.__class__(p.name, p.value, q.source, p.unit)
                                   for p, q in zip(old.parameters, new.parameters))
    table1 = os.path.join(MODELS, "tucker_fite", "table1.yaml")
    assert [p.name for p in new.parameters if p.source.file == table1] == \
        ["L1", "L2", "alpha_o", "kt", "kl", "Lm", "Rm", "Jm", "ml", "Jk", "bm", "bl", "bk"]
    # the same bonds; at/between place them in the order of the elements
    assert sorted((b.tail, b.head) for b in new.bonds) == \
        sorted((b.tail, b.head) for b in old.bonds)
    assert [(b.tail, b.head) for b in new.bonds][5:9] == \
        [("B", "coil"), ("coil", "A"), ("coil", "Rm"), ("coil", "Lm")]
    assert new.efficiency == old.efficiency.__class__(**{**vars(old.efficiency),
                                                        "source": new.efficiency.source})
    # and the file is half as long as it was (117 lines), its circuit part too
    def circuit(path):
        lines = open(path).read().splitlines()
        return len(lines) - next(i for i, l in enumerate(lines) if l.startswith("switches:"))
    assert circuit(BRAKING) <= 0.5 * circuit(PRIMITIVES)
    assert len(open(BRAKING).readlines()) <= 0.5 * len(open(PRIMITIVES).readlines())


@pytest.mark.parametrize("mode", [{}, {"Q": False}, {"Q": False, "DQ1": False, "DQ2": False},
                                  {"D3": False, "D4": False}, {"Q": False, "D3": False,
                                                               "DQ2": False}],
                         ids=["all_on", "Q_off", "channels_and_body_diodes_off", "D3_D4_off",
                              "mixed"])
def test_pwm_braking_devices_derive_identical_equations(mode):
    new, old = load(BRAKING), load(PRIMITIVES)
    a, b = derive(old, mode), derive(new, mode)
    assert a.x == b.x and a.u == b.u
    assert a.rhs == b.rhs and a.E == b.E and a.f == b.f
    assert _by_ends(old, a.observed) == _by_ends(new, b.observed)
    assert a.supplies == b.supplies and a.dissipators == b.dissipators
    assert a.storages == b.storages


def _flat(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}/"))
        elif isinstance(v, (int, float)):
            out[prefix + k] = v
    return out


def test_pwm_braking_devices_simulate_to_identical_numbers():
    new, old = load(BRAKING), load(PRIMITIVES)
    a, b = simulate(old, 0.002).summary(), simulate(new, 0.002).summary()
    assert a["success"] and b["success"]
    for key in ("final", "mean", "rms", "min", "max", "t_min", "t_max"):
        assert _by_ends(old, a[key]) == pytest.approx(_by_ends(new, b[key]), rel=1e-12,
                                                      abs=1e-15), key
    assert _flat(a["energy"]) == pytest.approx(_flat(b["energy"]), rel=1e-12, abs=1e-15)
    assert _flat(a["efficiency"]) == pytest.approx(_flat(b["efficiency"]), rel=1e-12)
    assert a["efficiency"]["definition"] == b["efficiency"]["definition"]
    for key in ("n_mode_switches", "n_events_located", "n_modes"):
        assert a["stats"][key] == b["stats"][key]
    for name in ("Lm.f", "Cuc.e", "Ron1.p", "Rd3.p", "RdQ1.p", "DQ2.f"):
        assert name in b["mean"]


BOOST_DEVICES = {
    """  D: {kind: diode}\n""": "",
    """  Q:     {type: "1", switch: Q}                     # low-side switch channel ...
  Ron:   {type: R, value: R_on}                     # ... and its on-resistance
  D:     {type: "1", switch: D}                     # diode X -> out ...
  Rd:    {type: R, law: e = V_f + R_d*f}            # ... forward drop and on-resistance
""": """  Q:     {type: mosfet, drain: X, source: ground, gate: Q, R_on: R_on, resistor: Ron}
  D:     {type: diode, anode: X, cathode: out, V_f: V_f, R_d: R_d, resistor: Rd}
""",
    "  - X -> Q\n  - Q -> Ron\n  - X -> D\n  - D -> Rd\n  - D -> out\n": "  - Q\n  - D\n",
}


@pytest.mark.parametrize("mode", [{}, {"Q": False}, {"D": False}])
def test_a_mosfet_without_body_diode_and_a_named_resistor_give_boost_yaml(mode):
    text = open(os.path.join(MODELS, "boost.yaml")).read()
    for old, new in BOOST_DEVICES.items():
        assert old in text
        text = text.replace(old, new)
    spec, ref = loads(text, file="b.yaml"), load(os.path.join(MODELS, "boost.yaml"))
    assert [e.name for e in spec.elements] == [e.name for e in ref.elements]
    a, b = derive(ref, mode), derive(spec, mode)
    assert a.rhs == b.rhs and a.E == b.E


DIODE = RC.replace("  C: {type: C, value: C}\n", "  C: {type: C, value: C}\n%s") \
    .replace("C: 0.5}", "C: 0.5, V0: 0.3, Rd: 0.01}")


def test_device_parts_numbers_and_placement():
    spec = loads(DIODE % "  D1: {type: diode, anode: j, cathode: ground, V_f: 0.7, "
                         "R_d: 2*Rd}\n", file="m.yaml")
    assert [e.name for e in spec.elements][-2:] == ["D1", "Rd1"]
    assert spec.element("Rd1").law == "e = D1_V_f + (2*Rd)*f"
    assert spec.parameter_values()["D1_V_f"] == 0.7
    assert [(w.name, w.kind) for w in spec.switches] == [("D1", "diode")]
    assert [(b.name, b.tail, b.head) for b in spec.bonds][-2:] == [("b4", "j", "D1"),
                                                                   ("b5", "D1", "Rd1")]
    assert spec.element("D1").source.line == 9
    # placed in the list: the bonds after it are numbered after the device's
    spec = loads((DIODE % "  D1: {type: diode, anode: j, cathode: ground, V_f: V0, R_d: Rd, "
                          "resistor: RD}\n").replace("bonds: [S -> j, j -> R, j -> C]",
                                                     "bonds: [S -> j, D1, j -> R, j -> C]"))
    assert [(b.name, b.tail, b.head) for b in spec.bonds] == [
        ("b1", "S", "j"), ("b2", "j", "D1"), ("b3", "D1", "RD"), ("b4", "j", "R"),
        ("b5", "j", "C")]
    derive(spec)
    # a MOSFET: gate names a switch of the model; parts named from its name
    spec = loads((DIODE % "  M1: {type: mosfet, drain: j, source: ground, gate: G, R_on: 0.1, "
                          "V_f: V0, R_d: Rd}\n") +
                 "switches:\n  G: {kind: pwm, frequency: 1000}\n", file="m.yaml")
    assert [e.name for e in spec.elements][-4:] == ["M1", "Ron1", "DM1", "RdM1"]
    assert spec.element("M1").switch == "G" and spec.element("Ron1").value == "M1_R_on"
    assert [w.name for w in spec.switches] == ["G", "DM1"]
    assert [(b.tail, b.head) for b in spec.bonds][-4:] == [("j", "M1"), ("M1", "Ron1"),
                                                          ("DM1", "j"), ("DM1", "RdM1")]
    # the body diode is a device of its own in the bonds list: placed apart, or after the
    # MOSFET's bonds where the list names only the MOSFET
    text = (DIODE % "  M1: {type: mosfet, drain: j, source: ground, gate: G, R_on: 0.1, "
                     "V_f: V0, R_d: Rd}\n") + "switches:\n  G: {kind: pwm, frequency: 1000}\n"
    for bonds, order in (("[M1, S -> j, DM1, j -> R, j -> C]",
                          ["j-M1", "M1-Ron1", "S-j", "DM1-j", "DM1-RdM1", "j-R", "j-C"]),
                         ("[S -> j, M1, j -> R, j -> C]",
                          ["S-j", "j-M1", "M1-Ron1", "DM1-j", "DM1-RdM1", "j-R", "j-C"]),
                         ("[S -> j, DM1, j -> R, j -> C]",
                          ["S-j", "DM1-j", "DM1-RdM1", "j-R", "j-C", "j-M1", "M1-Ron1"])):
        spec = loads(text.replace("bonds: [S -> j, j -> R, j -> C]", f"bonds: {bonds}"))
        assert [f"{b.tail}-{b.head}" for b in spec.bonds] == order, bonds
        assert [b.name for b in spec.bonds] == [f"b{i}" for i in range(1, 8)]


@pytest.mark.parametrize("device, fragment", [
    ("{type: diode, anode: j, cathode: ground, V_f: V0}", "a diode needs 'R_d'"),
    ("{type: diode, anode: ground, cathode: ground, V_f: V0, R_d: Rd}",
     "both terminals of the diode (anode and cathode) are 'ground'"),
    ("{type: diode, anode: [j], cathode: ground, V_f: V0, R_d: Rd}", "'anode' must be a name"),
    ("{type: diode, anode: j, cathode: ground, V_f: V0, R_d: Rd, gate: Q}",
     "unknown field 'gate' of a diode"),
    ("{type: mosfet, drain: j, source: ground, gate: ground, R_on: Rd}",
     "'gate' names a switch"),
    ("{type: mosfet, drain: j, source: ground, gate: G, R_on: Rd, V_f: V0}",
     "a mosfet's body diode needs both 'V_f' and 'R_d'"),
    ("{type: mosfet, drain: j, source: ground, gate: G, R_on: Rd, body_diode: DB}",
     "'body_diode' names the body diode"),
    ("{type: mosfet, drain: j, source: ground, gate: G, Ron: Rd}",
     "unknown field 'Ron' of a mosfet (did you mean 'R_on'?"),
    ("{type: diode, anode: j, cathode: ground, V_f: .nan, R_d: Rd}",
     "'V_f': '.nan' is not a finite number"),
])
def test_device_errors_name_the_device(device, fragment):
    text = (DIODE % f"  D1: {device}\n") + "switches:\n  G: {kind: pwm, frequency: 1000}\n"
    with pytest.raises(ModelError) as info:
        loads(text, file="m.yaml")
    assert "m.yaml:9: element 'D1': " + fragment in nocol(str(info.value)), str(info.value)


def test_device_clashes_are_errors(capsys, tmp_path):
    f = tmp_path / "m.yaml"
    # its diode switch clashes with a switch of the model
    f.write_text((DIODE % "  D1: {type: diode, anode: j, cathode: ground, V_f: V0, R_d: Rd}\n")
                 + "switches:\n  D1: {kind: diode}\n")
    code, _, err = run_cli(capsys, "check", str(f))
    assert code == 2 and "element 'D1': the diode switch 'D1' of a device clashes with " \
                         "switch 'D1'" in err
    # a part clashes with an element
    f.write_text(DIODE % "  D1: {type: diode, anode: j, cathode: ground, V_f: V0, R_d: Rd}\n"
                         "  Rd1: {type: R, value: Rd}\n")
    code, _, err = run_cli(capsys, "check", str(f))
    assert code == 2 and f"{f}:10: element 'Rd1': duplicate name" in nocol(err)
    # placed twice
    f.write_text((DIODE % "  D1: {type: diode, anode: j, cathode: ground, V_f: V0, R_d: Rd}\n")
                 .replace("j -> C]", "j -> C, D1, D1]"))
    code, _, err = run_cli(capsys, "check", str(f))
    assert code == 2 and "element 'D1': the bonds of 'D1' are already placed" in err


def test_the_expansion_functions_are_the_loaders():
    els, sws, bonds = yamlio.expand_diode("D3", "A", "rail", "V_f", "R_d")
    spec = load(BRAKING)
    assert [_without_source(e) for e in els] == [_without_source(spec.element(n))
                                                 for n in ("D3", "Rd3")]
    assert yamlio.diode_resistor_name("D") == "RdD"
    assert yamlio.mosfet_resistor_name("Q") == "RonQ"
    assert yamlio.body_diode_name("Q2") == "DQ2"


def test_shipped_models_still_load_and_check(capsys):
    for name in sorted(n for n in os.listdir(MODELS) if n.endswith(".yaml")):
        code, out, err = run_cli(capsys, "check", os.path.join(MODELS, name))
        assert code == 0, (name, err)


def test_description_of_textwrap_models_in_other_tests_still_loads():
    """The loader's strictness does not refuse what the suite's inline models write."""
    text = textwrap.dedent("""\
        bondgraph: 1
        name: rl
        description: an RL circuit
        parameters:
          V: {value: 12, unit: V, description: the supply}
          R: 1.6
        signals:
          x: {integral_of: j, initial: 0.5, description: a displacement}
        elements:
          V: {type: Se, value: V, description: supply}
          j: "1"
          R: {type: R, value: R}
        bonds:
          - V -> j
          - {bond: j -> R, name: bR}
        """)
    spec = loads(text, file="m.yaml")
    assert spec.signals[0].initial == "x_initial" and spec.bonds[1].name == "bR"
