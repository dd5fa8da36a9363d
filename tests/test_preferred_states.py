"""'state: true': the storage that carries the state when storages are rigidly coupled.

SCAP gives a preferred storage integral causality (and the storages coupled to it
derivative causality) when a causal assignment allows it; when none does, the model is
rejected with its file, line and element. The physics does not depend on the choice.
"""
import os
from dataclasses import replace

import numpy as np
import pytest

from bondgraph import ModelError, derive, load, loads, simulate
from bondgraph.causality import assign_causality
from bondgraph.cli import main
from bondgraph.graph import build_graph
from bondgraph.model import Model
from tests.helpers import model_text, nocol

MODELS = os.path.join(os.path.dirname(__file__), "..", "models")
FULL = os.path.join(MODELS, "knee_full.yaml")
FULL_TEXT = model_text("knee_full")       # Table I written in: the tests load copies
JK_LINE = "  Jk:      {type: I, value: Jk, initial: Jk*omega0, state: true}"
assert JK_LINE in FULL_TEXT


def line_of(text, start):
    """1-based line number of the first line of ``text`` starting with ``start``."""
    return next(k for k, x in enumerate(text.splitlines(), 1) if x.startswith(start))


COUPLED = ("Jm", "ml", "Jk")


def with_state(spec, **flags):
    """``spec`` with ``state`` set from ``flags``; a coupled inertia that does not carry the
    state loses its initial value (unused: an error), the knee starts at rest either way."""
    def edit(e):
        if e.type not in ("I", "C"):
            return e
        keep = e.initial if e.name not in COUPLED or flags.get(e.name) else None
        return replace(e, state=flags.get(e.name, False), initial=keep)
    return replace(spec, elements=tuple(edit(e) for e in spec.elements))


def test_without_preference_scap_keeps_model_order():
    """No 'state: true': the first of the coupled inertias in model order (Jm) is the state."""
    spec = with_state(load(FULL))
    assert [s.name for s in derive(spec).states] == ["p_Lm", "p_Jm", "theta_k"]


@pytest.mark.parametrize("name", ["Jm", "ml", "Jk"])
def test_any_coupled_storage_can_be_preferred(name):
    eq = derive(with_state(load(FULL), **{name: True}))
    assert [s.name for s in eq.states] == ["p_Lm", f"p_{name}", "theta_k"]
    assert set(eq.derivative_storages) == {"Jm", "ml", "Jk"} - {name}


def test_the_choice_of_state_does_not_change_the_physics():
    """The knee's trajectories and the energy ledger are the same whichever inertia
    carries the state (its initial value is the same rest)."""
    over = {"V": 6.0, "tau_ext": -4.0, "theta0": 1.0}
    runs = [simulate(with_state(load(FULL), **{name: True}), 0.3, overrides=over, samples=31)
            for name in ("Jk", "Jm")]
    for key in ("Jk.f", "Lm.f", "theta_k", "Jm.f", "ml.E"):
        np.testing.assert_allclose(runs[0][key], runs[1][key], rtol=1e-6, atol=1e-9)
    a, b = (r.ledger for r in runs)
    for part in ("supplied", "dissipated", "stored"):
        for k, v in getattr(a, part).items():
            assert getattr(b, part)[k] == pytest.approx(v, rel=1e-6, abs=1e-12), (part, k)
    assert abs(a.residual) < 1e-8 * max(abs(v) for v in a.supplied.values())


def test_the_preference_is_part_of_the_structure():
    """Two models that differ only in 'state: true' never share compiled structure."""
    from bondgraph.model import structure_key
    spec = load(FULL)
    assert structure_key(spec) != structure_key(with_state(spec, Jm=True))
    assert structure_key(spec) == structure_key(with_state(spec, Jk=True))


@pytest.mark.parametrize("value", ["1", "'true'", "[true]", "maybe"])
def test_state_must_be_a_boolean(value):
    text = FULL_TEXT.replace(JK_LINE, JK_LINE.replace("state: true", f"state: {value}"))
    with pytest.raises(ModelError) as info:
        load_text(text)
    line = line_of(text, "  Jk:      {type")
    assert f"m.yaml:{line}: element 'Jk': 'state' must be true or false" in nocol(str(info.value))


def test_state_only_on_storages():
    text = FULL_TEXT.replace("  bk:      {type: R, value: bk}",
                             "  bk:      {type: R, value: bk, state: true}")
    with pytest.raises(ModelError) as info:
        build_graph(load_text(text))
    line = line_of(text, "  bk:      {type")
    assert f"m.yaml:{line}: element 'bk': only C and I take 'state'" in nocol(str(info.value))


def test_unknown_keys_are_still_rejected():
    text = FULL_TEXT.replace("state: true", "stat: true")
    with pytest.raises(ModelError, match=r"m.yaml:\d+:\d+: element 'Jk': unknown field 'stat'"):
        load_text(text)


def test_dsl_state_must_be_a_boolean_and_on_a_storage():
    m = Model("j")
    with pytest.raises(ModelError, match="'state' must be True or False"):
        m.I("J", "J", state="yes")
    m.parameters(R=1.0, E=1.0)
    m.Se("E", "E"); m.R("R", "R", state=True); m.bonds("E -> R")
    with pytest.raises(ModelError, match="element 'R': only C and I take 'state'"):
        build_graph(m.spec())


def load_text(text):
    return loads(text, file="m.yaml")


def test_off_switch_may_still_slave_a_preferred_storage():
    """A mode whose open switch forces the preferred inductor's current to zero slaves it
    there (a state jump), as any storage: not an error. With the switch on it is a state."""
    m = Model("sw"); m.parameters(E=1.0, R=1.0, L=1.0)
    m.switch("S", "table", times=(0.0,), states=(1,))
    m.Se("E", "E"); m.junction1("j", switch="S"); m.R("R", "R"); m.I("L", "L", state=True)
    m.bonds("E -> j", "j -> R", "j -> L")
    bg = build_graph(m.spec())
    assert assign_causality(bg, {"S": True}).storage["L"].value == "integral"
    assert assign_causality(bg, {"S": False}).storage["L"].value == "derivative"


# -- the preference cannot be honoured: exit 2, file, line, element, no traceback ---------------

def run_cli(capsys, tmp_path, text, command):
    path = tmp_path / "knee.yaml"
    path.write_text(text)
    code = main([command, str(path)])
    err = capsys.readouterr().err
    return code, err, str(path)


@pytest.mark.parametrize("command", ["check", "equations", "simulate"])
def test_two_preferred_storages_rigidly_coupled(capsys, tmp_path, command):
    text = FULL_TEXT.replace("  Jm:      {type: I, value: Jm}",
                             "  Jm:      {type: I, value: Jm, state: true}")
    code, err, path = run_cli(capsys, tmp_path, text, command)
    assert code == 2 and "Traceback" not in err
    line = line_of(text, "  Jk:      {type")
    assert f"{path}:{line}: element 'Jk': 'state: true' on I 'Jk' cannot be honoured" in nocol(err)
    assert "rigidly coupled to I 'Jm'" in err


def test_preferred_storage_forced_by_a_source(capsys, tmp_path):
    """The knee driven at an imposed speed (Sf): Jk cannot carry a state."""
    text = FULL_TEXT.replace("  tau_ext: {type: Se, value: tau_ext}",
                             "  tau_ext: {type: Sf, value: tau_ext}").replace(
        "tau_ext: {value: 10.0, unit: N m}", "tau_ext: {value: 10.0, unit: rad/s}")
    code, err, path = run_cli(capsys, tmp_path, text, "check")
    assert code == 2 and "Traceback" not in err
    assert f"{path}:{line_of(text, '  Jk:      {type')}: element 'Jk'" in nocol(err)
    assert "Sf 'tau_ext' imposes its flow" in err


def test_an_initial_value_on_a_slaved_storage_is_an_error_not_ignored(tmp_path, capsys):
    """Without switches a storage in derivative causality never carries a state: an
    'initial' on it would be silently dropped (pwm_swing.yaml's Jm had one)."""
    from bondgraph.cli import main
    text = model_text("knee_full")
    assert "  Jm:      {type: I, value: Jm}\n" in text
    path = tmp_path / "k.yaml"
    path.write_text(text.replace("  Jm:      {type: I, value: Jm}\n",
                                 "  Jm:      {type: I, value: Jm, initial: Jm*omega0}\n"))
    line = path.read_text().splitlines().index(
        "  Jm:      {type: I, value: Jm, initial: Jm*omega0}") + 1
    for cmd in ("check", "simulate", "equations"):
        assert main([cmd, str(path)]) == 2
        err = capsys.readouterr().err
        assert f"k.yaml:{line}: element 'Jm'" in nocol(err) and "never used" in nocol(err)
        assert "Traceback" not in err
