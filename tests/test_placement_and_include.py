"""Elements that place their own bonds (``at``, ``between``) and included parameter files.

- ``at`` and ``between`` make the bonds a ``bonds`` list would, in the conventional
  directions of power: the same equations as the list (checked structurally), and an RL
  circuit written with them follows its closed form with its energy balanced.
- Placements the format cannot mean are located errors.
- ``include`` reads a parameter file first: the four knee models take Table I from one
  file, and its values are the paper's (read here from ../shared/paper/EQUATIONS.md when
  it is present, else from the table in this file, copied from it by hand).
- An included file is untrusted: paths out of the folder, links out of it, a second level
  of include and every other misuse are located errors, exit status 2 from ``bg``.
"""
from __future__ import annotations

import math
import os
import re

import pytest

from bondgraph import ModelError, derive, load, loads, simulate
from tests.helpers import run_cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = os.path.join(ROOT, "models")
EQUATIONS_MD = os.path.join(ROOT, "..", "shared", "paper", "EQUATIONS.md")

RL_BONDS = """bondgraph: 1
name: rl
parameters: {V: 12.0, R: 1.6, L: 0.5}
elements:
  V:    {type: Se, value: V}
  loop: {type: "1"}
  R:    {type: R, value: R}
  L:    {type: I, value: L}
bonds: [V -> loop, loop -> R, loop -> L]
"""
RL_PLACED = """bondgraph: 1
name: rl
parameters: {V: 12.0, R: 1.6, L: 0.5}
elements:
  V:    {type: Se, value: V, at: loop}
  loop: {type: "1"}
  R:    {type: R, value: R, at: loop}
  L:    {type: I, value: L, at: loop}
"""


def _ends(spec):
    return [(b.name, b.tail, b.head) for b in spec.bonds]


# -- at and between ----------------------------------------------------------------------------
def test_at_makes_the_bonds_a_list_would_in_the_directions_of_power():
    placed, listed = loads(RL_PLACED, file="rl.yaml"), loads(RL_BONDS, file="rl.yaml")
    # into R and I, out of the source
    assert _ends(placed) == _ends(listed) == [("b1", "V", "loop"), ("b2", "loop", "R"),
                                              ("b3", "loop", "L")]
    a, b = derive(listed), derive(placed)
    assert a.x == b.x and a.rhs == b.rhs and a.E == b.E


def test_an_rl_circuit_placed_with_at_follows_its_closed_form_and_balances_energy():
    V, R, L, t_end = 12.0, 1.6, 0.5, 1.0
    res = simulate(loads(RL_PLACED, file="rl.yaml"), t_end)
    i = V / R * (1 - math.exp(-R * t_end / L))
    assert res.at(t_end)["L.f"] == pytest.approx(i, rel=1e-7)
    led = res.ledger
    supplied = led.supplied["V"]
    # supplied = V * charge: V * (V/R) * (t - L/R (1 - exp(-R t / L)))
    assert supplied == pytest.approx(V * V / R * (t_end - L / R * (1 - math.exp(-R * t_end / L))),
                                     rel=1e-7)
    assert abs(led.residual) <= 1e-9 * supplied
    assert led.stored["L"] == pytest.approx(0.5 * L * i * i, rel=1e-7)


def test_between_places_a_two_port_and_a_series_junction():
    text = """bondgraph: 1
parameters: {V: 1.0, n: 2.0, R: 3.0}
elements:
  V:  {type: Se, value: V, at: a}
  a:  {type: "0"}
  T:  {type: TF, modulus: n, between: [a, b]}
  b:  {type: "0"}
  s:  {type: "1", between: [b, ground]}     # a series branch from b to the reference
  R:  {type: R, value: R, at: s}
"""
    spec = loads(text, file="tf.yaml")
    assert _ends(spec) == [("b1", "V", "a"), ("b2", "a", "T"), ("b3", "T", "b"),
                           ("b4", "b", "s"), ("b5", "s", "R")]
    eq = derive(spec)
    # e1 = n e2, f2 = n f1: R sees V/n, the source delivers (V/n)^2/R
    e_R = eq.observed["R.e"]
    values = {"V.e": 1.0, "n": 2.0, "R": 3.0}
    assert float(e_R.subs({s: values[s.name] for s in e_R.free_symbols})) == pytest.approx(0.5)


def test_the_bond_list_may_name_a_placed_element_to_put_its_bonds_there():
    text = RL_PLACED + "bonds: [L, R]\n"
    assert _ends(loads(text, file="rl.yaml")) == [("b1", "loop", "L"), ("b2", "loop", "R"),
                                                  ("b3", "V", "loop")]
    with pytest.raises(ModelError, match=r"rl.yaml:11:\d+: element 'L': the bonds of 'L' are "
                                         r"already placed \(at line 10, column 5\)"):
        loads(RL_PLACED + "bonds:\n  - L\n  - L\n", file="rl.yaml")


PLACEMENT_ERRORS = [
    ("R: {type: R, value: 1, between: [a, b]}", "R", "a one-port (R) has one bond"),
    ("T: {type: TF, modulus: 1, at: a}", "T", "a two-port (TF) is placed with 'between"),
    ("j: {type: \"1\", at: a}", "j", "a junction (1) is placed with 'between"),
    ("R: {type: R, value: 1, at: ground}", "R", "'at: ground'"),
    ("R: {type: R, value: 1, at: a, between: [a, b]}", "R", "give 'at' or 'between', not both"),
    ("T: {type: TF, modulus: 1, between: [a]}", "T", "a list of two names, [from, to], got 1"),
    ("T: {type: TF, modulus: 1, between: a}", "T", "a list of two names"),
    ("T: {type: TF, modulus: 1, between: [a, ground]}", "T", "'ground' is not a junction"),
    ("j: {type: \"0\", between: [ground, ground]}", "j", "both ends of 'between' are 'ground'"),
    ("R: {type: R, value: 1, at: [a]}", "R", "'at' must be a name"),
]


@pytest.mark.parametrize("line, element, fragment", PLACEMENT_ERRORS,
                         ids=[f"{i}-{e}" for i, (_, e, _) in enumerate(PLACEMENT_ERRORS)])
def test_a_placement_the_format_cannot_mean_is_a_located_error(line, element, fragment):
    text = "bondgraph: 1\nelements:\n  a: {type: \"0\"}\n  b: {type: \"0\"}\n  " + line + "\n"
    with pytest.raises(ModelError) as info:
        loads(text, file="p.yaml")
    msg = str(info.value)
    assert re.search(rf"p.yaml:5:\d+: element '{element}': ", msg), msg
    assert fragment in msg, msg


def test_pwm_braking_is_placed_by_its_elements_and_has_no_bond_list():
    text = open(os.path.join(MODELS, "pwm_braking.yaml"), encoding="utf-8").read()
    assert "\nbonds:" not in text and "include: tucker_fite/table1.yaml" in text


# -- include -----------------------------------------------------------------------------------
TABLE_I = {"L1": 0.303, "L2": 0.064, "alpha_o": 2.21, "kt": 6.03e-2, "kl": 3.2e-4,
           "Lm": 3.29e-4, "Rm": 1.6, "Jm": 1.46e-5, "ml": 1.04, "Jk": 0.15, "bm": 6.2e-5,
           "bl": 0.0, "bk": 0.0}


def _paper_table_i():
    """Table I as EQUATIONS.md writes it (``| symbol | value | unit |`` rows)."""
    if not os.path.exists(EQUATIONS_MD):
        return TABLE_I
    text = open(EQUATIONS_MD, encoding="utf-8").read()
    table = text[text.index("## Table I"):].split("\n\n")[0]
    rows = re.findall(r"^\|\s*(\w+)\s*\|\s*([-+0-9.eE]+)\s*\|", table, re.M)
    return {name: float(value) for name, value in rows}


def test_table_i_as_copied_here_is_the_papers():
    assert _paper_table_i() == TABLE_I


@pytest.mark.parametrize("model", ["knee_full", "knee_reduced", "pwm_swing", "pwm_braking"])
def test_the_knee_models_take_the_papers_table_i_from_one_file(model):
    path = os.path.join(MODELS, f"{model}.yaml")
    assert "include: tucker_fite/table1.yaml" in open(path, encoding="utf-8").read()
    spec = load(path)
    values = spec.parameter_values()
    for name, value in _paper_table_i().items():
        assert values[name] == pytest.approx(value, rel=1e-15, abs=0), name
        assert spec.source_of(None) is not None
    table = os.path.realpath(os.path.join(MODELS, "tucker_fite", "table1.yaml"))
    ours = [p.name for p in spec.parameters if p.source.file == table]
    assert ours == list(TABLE_I)                     # first, in the table's order


def _model(tmp_path, include, extra_params="  R: 1.0\n", name="m.yaml"):
    path = tmp_path / name
    path.write_text("bondgraph: 1\n"
                    f"include: {include}\n"
                    f"parameters:\n{extra_params}"
                    "elements:\n"
                    "  S:    {type: Se, value: V, at: loop}\n"
                    "  loop: {type: \"1\"}\n"
                    "  R:    {type: R, value: R, at: loop}\n"
                    "  C:    {type: C, value: Cap, at: loop}\n", encoding="utf-8")
    return str(path)


def _params(path, text):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)


def test_an_included_file_gives_its_parameters_first_in_si(tmp_path):
    _params(tmp_path / "lib" / "p.yaml", "bondgraph: 1\ndescription: an RC\nparameters:\n"
                                         "  V: 5 V\n  Cap: {value: 2.0, unit: mF}\n")
    spec = load(_model(tmp_path, "lib/p.yaml"))
    assert [p.name for p in spec.parameters] == ["V", "Cap", "R"]
    assert spec.parameter_values()["Cap"] == pytest.approx(2e-3)
    assert spec.parameters[1].source.file == os.path.realpath(tmp_path / "lib" / "p.yaml")
    assert spec.parameters[1].source.line == 5
    # the RC charges to V: what the source supplies is stored plus dissipated
    res = simulate(spec, 0.02)
    assert res.at(0.02)["C.e"] == pytest.approx(5 * (1 - math.exp(-0.02 / (1.0 * 2e-3))),
                                                rel=1e-7)
    led = res.ledger
    assert abs(led.residual) <= 1e-9 * led.supplied["S"]


def test_a_list_of_includes_and_set_on_an_included_parameter(tmp_path, capsys):
    _params(tmp_path / "a.yaml", "bondgraph: 1\nparameters: {V: 5.0}\n")
    _params(tmp_path / "b.yaml", "bondgraph: 1\nparameters: {Cap: 0.01}\n")
    path = _model(tmp_path, "[a.yaml, b.yaml]")
    assert [p.name for p in load(path).parameters] == ["V", "Cap", "R"]
    code, out, err = run_cli(capsys, "simulate", path, "--t-end", "0.05", "--set", "V=2",
                             "--json", "--quiet")
    assert code == 0, err
    import json
    final = json.loads(out)["final"]["C.e"]
    assert final == pytest.approx(2 * (1 - math.exp(-0.05 / 0.01)), rel=1e-7)


def test_an_error_in_an_included_file_is_located_in_it(tmp_path, capsys):
    _params(tmp_path / "p.yaml", "bondgraph: 1\nparameters:\n  V: 5.0\n  Cap: 1 blorp\n")
    path = _model(tmp_path, "p.yaml")
    code, out, err = run_cli(capsys, "check", path)
    assert code == 2 and "Traceback" not in err
    assert re.search(r"p\.yaml:4:\d+: .*blorp. is not understood", err), err


INCLUDE_ERRORS = [
    # include text, files to make (relative path -> text), message fragment
    ("/etc/passwd.yaml", {}, "relative to this file's folder"),
    ("../p.yaml", {}, "no '..'"),
    ("sub/../p.yaml", {"p.yaml": "bondgraph: 1\n"}, "no '..'"),
    ("p.txt", {"p.txt": "bondgraph: 1\n"}, "named '<name>.yaml'"),
    ("missing.yaml", {}, "'missing.yaml': no such file in this file's folder"),
    ('"p\\0.yaml"', {}, "a file name has no control characters"),
    ('"p\\e[2J.yaml"', {}, "include 'p\\x1b[2J.yaml': a file name has no control"),
    ("x" * 300 + ".yaml", {}, "'" + "x" * 57 + "...'"),
    ("dir.yaml", {"dir.yaml/x": ""}, "a directory, not a regular file"),
    ("p.yaml", {"p.yaml": "bondgraph: 1\nelements: {R: {type: R}}\n"},
     "'elements' in an included file"),
    ("p.yaml", {"p.yaml": "bondgraph: 1\ninclude: q.yaml\n", "q.yaml": "bondgraph: 1\n"},
     "an included file cannot include another"),
    ("p.yaml", {"p.yaml": "parameters: {V: 1}\n"}, "missing 'bondgraph: 1'"),
    ("p.yaml", {"p.yaml": ""}, "empty included file"),
    ("p.yaml", {"p.yaml": "bondgraph: 1\nparameters: {R: 2.0}\n"},
     "parameter 'R' is already defined in"),
    ("[p.yaml, p.yaml]", {"p.yaml": "bondgraph: 1\n"}, "'p.yaml' is already included"),
    ("[p.yaml, q.yaml]", {"p.yaml": "bondgraph: 1\nparameters: {V: 1}\n",
                          "q.yaml": "bondgraph: 1\nparameters: {V: 2}\n"},
     "parameter 'V' is defined in two included files"),
    ("{a: b}", {}, "'include' must be a name"),
    ("[" + ", ".join(f"p{i}.yaml" for i in range(17)) + "]", {}, "too many included files"),
    ("p.yaml", {"p.yaml": "bondgraph: 1\nparameters: {V: &a 1}\n"}, "anchors"),
]


@pytest.mark.parametrize("include, files, fragment", INCLUDE_ERRORS,
                         ids=[f"{i}" for i in range(len(INCLUDE_ERRORS))])
def test_a_misused_include_is_a_located_error_with_status_2(tmp_path, capsys, include, files,
                                                            fragment):
    for rel, text in files.items():
        _params(tmp_path / rel, text)
    path = _model(tmp_path, include)
    code, out, err = run_cli(capsys, "check", path)
    assert code == 2, (out, err)
    assert "Traceback" not in err and "internal error" not in err
    assert fragment in err, err
    assert re.search(r"\.(yaml|txt):\d+:\d+: ", err), err          # file:line:column


def test_a_symbolic_link_out_of_the_folder_is_refused(tmp_path):
    outside = tmp_path / "outside.yaml"
    _params(outside, "bondgraph: 1\nparameters: {V: 1.0, Cap: 1.0}\n")
    os.makedirs(tmp_path / "m")
    os.symlink(outside, tmp_path / "m" / "p.yaml")
    with pytest.raises(ModelError, match="outside this file's folder"):
        load(_model(tmp_path / "m", "p.yaml"))
    # a link that stays inside the folder is fine
    _params(tmp_path / "m" / "real.yaml", "bondgraph: 1\nparameters: {V: 1.0, Cap: 1.0}\n")
    os.symlink(tmp_path / "m" / "real.yaml", tmp_path / "m" / "alias.yaml")
    assert load(_model(tmp_path / "m", "alias.yaml", name="n.yaml")).parameter_values()["V"] == 1


def test_a_file_swapped_after_the_check_is_refused(tmp_path):
    from bondgraph.modelfile_text import read_bytes
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text("bondgraph: 1\n")
    b.write_text("bondgraph: 1\n")
    st = os.stat(b)
    assert read_bytes(str(b), (st.st_dev, st.st_ino)) == b"bondgraph: 1\n"
    with pytest.raises(ModelError, match="it changed after it was checked"):
        read_bytes(str(a), (st.st_dev, st.st_ino))


def test_include_needs_a_file_to_be_relative_to():
    with pytest.raises(ModelError, match="needs the model to be read from a file"):
        loads("bondgraph: 1\ninclude: p.yaml\n")


def test_save_writes_the_included_parameters_in(tmp_path):
    from bondgraph import save
    _params(tmp_path / "p.yaml", "bondgraph: 1\nparameters: {V: 5.0, Cap: 0.01}\n")
    spec = load(_model(tmp_path, "p.yaml"))
    out = tmp_path / "saved" / "m.yaml"
    os.makedirs(out.parent)
    save(spec, str(out))
    text = out.read_text()
    assert "include" not in text
    again = load(str(out))
    assert again.parameter_values() == spec.parameter_values()
    assert derive(again).rhs == derive(spec).rhs


def test_the_dsl_places_bonds_as_the_file_does():
    from bondgraph import Model
    m = Model("rl")
    m.parameters(V=12.0, R=1.6, L=0.5)
    m.Se("V", "V", at="loop")
    m.junction1("loop")
    m.R("R", "R", at="loop")
    m.I("L", "L", at="loop")
    spec, placed = m.spec(), loads(RL_PLACED, file="rl.yaml")
    assert _ends(spec) == _ends(placed)
    assert derive(spec).rhs == derive(placed).rhs
    m2 = Model("tf")
    m2.junction0("a")
    m2.TF("T", "n", between=("a", "b"))
    assert [(b.tail, b.head) for b in m2.spec().bonds] == [("a", "T"), ("T", "b")]
    with pytest.raises(ModelError, match="element 'T': a two-port \\(TF\\) is placed with"):
        Model("x").TF("T", "n", at="a")


def test_the_dsl_wants_a_pair_of_names_for_between():
    from bondgraph import Model
    with pytest.raises(ModelError, match="'between' must be a pair of names"):
        Model("x").TF("T", "n", between="ab")


def test_bg_check_names_the_included_file(capsys):
    code, out, err = run_cli(capsys, "check", os.path.join(MODELS, "pwm_braking.yaml"))
    assert code == 0, err
    assert "included: tucker_fite/table1.yaml (13 parameters)" in out.splitlines()[1]
