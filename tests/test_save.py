"""``bondgraph.save``: a model written as a file loads back to identical equations.

The five shipped models and the DSL examples, and a model with every feature (switches of
every kind, signals, efficiency, units, ``state: true``, laws, named bonds, text that YAML
would read as something else), round-trip: same structure (``structure_key``), same
numbers, same equations. The write is atomic.
"""
from __future__ import annotations

import os

import pytest

from bondgraph import Model, ModelError, derive, dumps, load, loads, save
from bondgraph.examples import knee_full, knee_reduced
from bondgraph.model import numeric_values, structure_key

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = os.path.join(ROOT, "models")
SHIPPED = sorted(f for f in os.listdir(MODELS) if f.endswith(".yaml"))


def _modes(spec):
    """The default mode and, for a switched model, each switch off alone."""
    return [{}] + [{w.name: False} for w in spec.switches[:3]]


def _same(a, b, modes=None):
    assert structure_key(a) == structure_key(b)
    assert numeric_values(a) == numeric_values(b)
    assert a.parameter_values() == b.parameter_values()
    assert a.description == b.description
    for mode in modes if modes is not None else _modes(a):
        ea, eb = derive(a, mode), derive(b, mode)
        assert ea.x == eb.x and ea.rhs == eb.rhs and ea.E == eb.E, mode
        assert dict(ea.observed) == dict(eb.observed), mode


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_models_round_trip(tmp_path, name):
    spec = load(os.path.join(MODELS, name))
    out = save(spec, tmp_path / name)
    assert out == str(tmp_path / name)
    back = load(out)
    _same(spec, back)
    assert dumps(back) == dumps(spec)                  # a fixed point


@pytest.mark.parametrize("build", [knee_full, knee_reduced])
def test_dsl_examples_round_trip(tmp_path, build):
    spec = build()
    back = load(save(spec, tmp_path / "m.yaml"))
    _same(spec, back)


def test_dsl_model_object_is_accepted(tmp_path):
    m = Model("rl", description="an RL circuit")
    m.parameters(V=1.0, R=2.0, L=0.1)
    m.Se("V", "V"); m.R("R", 3.0); m.I("L", "L", initial=0.5)
    m.junction1("j")
    m.bonds("V -> j", "j -> R", "j -> L")
    back = load(save(m, tmp_path / "rl.yaml"))
    _same(m.spec(), back)
    assert back.parameter_values()["R_value"] == 3.0


EVERYTHING = '''\
bondgraph: 1
name: "everything: at once"
description: "quotes \\" and 'single', a colon: here, # not a comment, tab\\t, \\u00e9, new\\nline"
parameters:
  V0: {value: 0.329, unit: mH}
  "yes": 2.0
  R0: 1.5 kohm
  f0: 0.5
  w: 2*pi*f0
  neg: -3.0
  big: 1.0e+300
  tiny: 5.0e-324
  lim: min(R0, yes, 3)
  t_off: 0.02
signals:
  theta: {integral_of: shaft, initial: 0.25}
switches:
  P: {kind: pwm, frequency: 1000, duty: 0.3, phase: 0.1}
  T: {kind: table, times: [0, t_off, 2*t_off], states: [1, 0, 1]}
  D: {kind: diode}
efficiency: {stored_in: L, through: G}
elements:
  V: {type: Se, value: V0*sin(w*t) + neg}
  j: {type: "1", switch: P}
  R: {type: R, law: "f = atan2(e, R0) / R0"}
  L: {type: I, value: V0, initial: V0*0.1}
  G: {type: MGY, modulus: 1 + 0.1*cos(theta)}
  shaft: {type: "1", switch: T}
  J: {type: I, value: 0.01, state: true}
  J2: {type: I, law: f = p/lim}
  n: "0"
  b: {type: R, value: "yes"}
  Dj: {type: "1", switch: D}
  Rd: {type: R, law: e = 0.1 + 0.01*f, allow_negative: true}
  C: {type: C, law: e = q/1e-3 + q^3}
bonds:
  - V -> j
  - j -> R
  - j -> L
  - {name: motor, from: j, to: G}
  - G -> shaft
  - shaft -> J
  - shaft -> J2
  - shaft -> n
  - n -> b
  - {bond: n -> Dj}
  - Dj -> Rd
  - Dj -> C
'''


def test_every_feature_round_trips(tmp_path):
    spec = loads(EVERYTHING, file="e.yaml")
    assert spec.description.startswith("quotes \" and 'single'") and "\n" in spec.description
    text = dumps(spec)
    back = loads(text, file="back.yaml")
    _same(spec, back, modes=[])
    assert [b.name for b in back.bonds][3] == "motor"
    assert back.element("J").state and back.element("Rd").allow_negative
    assert back.parameter_values()["tiny"] == 5e-324
    assert {p.name: p.unit for p in back.parameters} == {p.name: p.unit for p in spec.parameters}
    save(spec, tmp_path / "e.yaml")
    assert structure_key(load(tmp_path / "e.yaml")) == structure_key(spec)


def test_devices_are_saved_as_primitives(tmp_path):
    spec = load(os.path.join(MODELS, "pwm_braking.yaml"))
    text = dumps(spec)
    assert "mosfet" not in text and "diode, anode" not in text
    assert "  DQ1: {kind: diode}" in text and "  RdQ1: {type: R, law: e = V_f + R_d*f}" in text
    back = load(save(spec, tmp_path / "p.yaml"))
    _same(spec, back, modes=[{}, {"Q": False}])


def test_a_failed_save_leaves_nothing_and_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "m.yaml"
    target.write_text("old\n")
    spec = knee_reduced()

    def broken(src, dst):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(os, "replace", broken)
    with pytest.raises(OSError):
        save(spec, target)
    monkeypatch.undo()
    assert target.read_text() == "old\n"
    assert os.listdir(tmp_path) == ["m.yaml"]
    # a number a file cannot hold: refused before anything is written
    m = Model("bad"); m.parameters(R=float("nan"))
    with pytest.raises(ModelError, match="parameter 'R' is not finite"):
        save(m, tmp_path / "bad.yaml")
    assert os.listdir(tmp_path) == ["m.yaml"]


def test_a_saved_file_is_created_like_any_other(tmp_path):
    umask = os.umask(0o022)
    os.umask(umask)
    path = save(knee_reduced(), tmp_path / "k.yaml")
    assert os.stat(path).st_mode & 0o777 == 0o666 & ~umask


def test_a_spec_in_si_is_written_in_its_own_units():
    from bondgraph.units import apply_units
    spec = apply_units(loads(EVERYTHING, file="e.yaml"))
    text = dumps(spec)
    assert "V0: {value: 0.329, unit: mH}" in text and "R0: {value: 1.5, unit: kohm}" in text
    back = apply_units(loads(text))
    for a, b in zip(spec.parameters, back.parameters):
        if isinstance(a.value, float):
            assert b.value == pytest.approx(a.value, rel=1e-15, abs=0), a.name
