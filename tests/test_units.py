"""Units (issue 9): conversion to SI against pint itself, dimensions of small models derived
by hand, mismatches that must fail (naming the element and both units), refused unit text,
and the shipped models, which must pass with the units a reader expects."""
from __future__ import annotations

import math
import pathlib
import subprocess
import sys
import textwrap

import pint
import pytest

from bondgraph import loads
from bondgraph.errors import ModelError, ModelErrors
from bondgraph.examples import knee_full, knee_reduced
from bondgraph.model import Model
from bondgraph.units import (DIMENSIONLESS, Dimension, apply_units, check_units, infer_units,
                             to_si)
from bondgraph.yamlio import load
from tests.helpers import model_text, nocol

ROOT = pathlib.Path(__file__).resolve().parents[1]
MODELS = sorted((ROOT / "models").glob("*.yaml"))
UREG = pint.UnitRegistry()
PINT_DIMS = {"[mass]": "kg", "[length]": "m", "[time]": "s", "[current]": "A",
             "[temperature]": "K", "[substance]": "mol", "[luminosity]": "cd"}

# hand-written SI dimensions, independent of the module
VOLT = Dimension(kg=1, m=2, s=-3, A=-1)
AMP = Dimension(A=1)
OHM = Dimension(kg=1, m=2, s=-3, A=-2)
NEWTON_METRE = Dimension(kg=1, m=2, s=-2)
PER_SECOND = Dimension(s=-1)


def pint_si(value, unit):
    """pint's own answer: the SI magnitude (rad counts as 1) and the dimension."""
    q = UREG.Quantity(value, unit)
    exps = {PINT_DIMS[k]: v for k, v in q.dimensionality.items()}
    return float(q.to_base_units().magnitude), Dimension(**exps)


def model(text, file="m.yaml"):
    return loads(textwrap.dedent(text), file=file)


# -- conversions --------------------------------------------------------------------------
@pytest.mark.parametrize("value, unit", [
    (0.15, "kg m^2"), (3.2e-4, "m/rad"), (0.329, "mH"), (470.0, "uF"), (2.2, "kohm"),
    (6.2e-5, "N m s/rad"), (3000.0, "rpm"), (6.03e-2, "N m/A"), (9.81, "m/s^2"),
    (2.0, "kg/s"), (6400.0, "Hz"), (4.0, "rad/s"), (1.0, "1/s"), (3.0, "s^-2"),
    (5.0, "kg*m**2/s"), (2.0, "m / s kg"), (90.0, "deg"), (1.5, "ms"), (3.0, "min"),
    # outside the built-in table: pint reads them
    (12.0, "inch"), (3.0, "lbf"), (2.0, "ft/s"), (1.0, "mile/hour"), (1.0, "N m/(rad/s)"),
    (0.5, "kWh"),
])
def test_to_si_agrees_with_pint(value, unit):
    got, dim = to_si(value, unit, what="parameter 'x'")
    want, want_dim = pint_si(value, unit)
    assert got == pytest.approx(want, rel=1e-12)
    assert dim == want_dim


def test_rpm_is_rad_per_second_and_rad_is_dimensionless():
    assert to_si(60.0, "rpm") == (pytest.approx(2 * math.pi), PER_SECOND)
    assert to_si(3.2e-4, "m/rad") == (pytest.approx(3.2e-4), Dimension(m=1))
    assert to_si(1.0, "N m s/rad")[1] == to_si(1.0, "N m s")[1]
    assert to_si(1.0, "rad")[1] == DIMENSIONLESS


def test_the_built_in_table_agrees_with_pint_for_every_entry():
    from bondgraph.units.convert import _TABLE
    assert {"V", "A", "ohm", "H", "F", "W", "J", "N", "m", "s", "kg", "rad", "Hz", "C",
            "Wb", "mH", "uF", "kohm"} <= set(_TABLE)
    for sym, (factor, dim) in _TABLE.items():
        want, want_dim = pint_si(1.0, sym)
        assert float(factor) == pytest.approx(want, rel=1e-12), sym
        assert dim == want_dim, sym


def test_every_unit_of_the_shipped_models_is_in_the_table_and_agrees_with_pint():
    from bondgraph.units.convert import _from_table, _tokens
    units = {p.unit for f in MODELS for p in load(f).parameters if p.unit}
    assert {"ohm", "N m/A", "m/rad", "kg m^2", "N m s/rad", "rad/s", "m/s^2"} <= units
    for unit in units | {"N m", "V s", "A s", "m/s", "N s/m", "kg m^2/s", "1/s", "s^-1",
                         "N*m/A", "kg m**2"}:
        hit = _from_table(_tokens(unit))
        assert hit is not None, unit
        want, want_dim = pint_si(1.0, unit)
        assert float(hit[0]) == pytest.approx(want, rel=1e-12) and hit[1] == want_dim, unit


def test_common_units_do_not_import_pint_nor_sympy():
    code = ("import sys, bondgraph.units as u; u.to_si(1, 'N m s/rad'); u.to_si(2, 'mH');"
            "u.check_units(u.apply_units(__import__('bondgraph').load('models/knee_full.yaml')));"
            "print('pint' in sys.modules, 'sympy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout.split()
    assert out == ["False", "False"]


@pytest.mark.parametrize("unit", ["__import__('os')", "m; import os", "os.system", "m\nimport",
                                  "eval (1)", "exec(m)", "{m}", "m $x", "kg'", "m:s", "",
                                  "   ", "m" * 101, "_m"])
def test_unit_text_that_is_not_plainly_a_unit_never_reaches_pint(unit, monkeypatch):
    import bondgraph.units.convert as units
    units._convert.cache_clear()

    def no_pint():
        raise AssertionError("pint reached")
    monkeypatch.setattr(units, "_registry", no_pint)
    with pytest.raises(ModelError, match="parameter 'x'"):
        to_si(1.0, unit, what="parameter 'x'")
    units._convert.cache_clear()


def test_every_pint_error_is_a_model_error():
    for unit in ("bogus", "m ** s", "1e-3 m", "m^(", "m/", "dimensionless_of_nothing"):
        with pytest.raises(ModelError, match=r"parameter 'x'.*unit"):
            to_si(1.0, unit, what="parameter 'x'")


def test_the_expression_grammar_is_the_one_of_expr():
    from bondgraph import expr
    from bondgraph.units import exprdim as units
    assert units._TOKEN.pattern == expr._TOKEN.pattern
    assert units._TOKEN.flags == expr._TOKEN.flags
    assert units._FUNCTIONS == set(expr.FUNCTIONS)


# -- Dimension ----------------------------------------------------------------------------
def test_dimension_algebra_and_names():
    watt = VOLT * AMP
    assert watt == Dimension(kg=1, m=2, s=-3) and watt.pretty() == "W"
    assert (VOLT / AMP).pretty() == "ohm" and (VOLT / AMP) == OHM
    assert (VOLT * Dimension(s=1) / AMP).pretty() == "H"
    assert (AMP * Dimension(s=1) / VOLT).pretty() == "F"
    assert NEWTON_METRE.pretty() == "N m" and (NEWTON_METRE / Dimension(m=1)).pretty() == "N"
    assert Dimension(kg=1, m=2).pretty() == "kg m^2"
    assert (Dimension(m=1) ** 2) ** Dimension(m=1).exponents[1] == Dimension(m=2)
    assert (Dimension(m=2) ** 0.5) == Dimension(m=1)
    assert DIMENSIONLESS.pretty() == "1" and PER_SECOND.pretty() == "1/s"
    assert Dimension(kg=1, m=1, s=-2, K=-1).pretty() == "kg m s^-2 K^-1"
    assert hash(VOLT) == hash(Dimension(kg=1, m=2, s=-3, A=-1))
    with pytest.raises(AttributeError):
        VOLT.exponents = ()


@pytest.mark.parametrize("exps", [(1, 2, -3, -1, 0, 0, 0), (0, 1, -2, 0, 0, 0, 0),
                                  (2, -1, 3, 1, 1, -1, 0), (-1, -2, 4, 2, 0, 0, 0),
                                  (0, 3, -1, 0, 0, 0, 0), (1, 0, 0, 0, -1, 0, 1)])
def test_pretty_reads_back_as_the_same_dimension_in_pint(exps):
    d = Dimension(*exps)
    assert pint_si(1.0, d.pretty()) == (pytest.approx(1.0), d)
    assert to_si(1.0, d.pretty())[1] == d


# -- apply_units --------------------------------------------------------------------------
RL = """\
bondgraph: 1
name: rl
parameters:
  V: {value: 12, unit: V}
  R: {value: 2.2, unit: kohm}
  L: {value: 0.329, unit: mH}
  i0: {value: 5, unit: mA}
elements:
  V: {type: Se, value: V}
  j: {type: "1"}
  R: {type: R, value: R}
  L: {type: I, value: L, initial: L*i0}
bonds: [V -> j, j -> R, j -> L]
"""


def test_apply_units_converts_to_si_and_keeps_the_unit_for_display():
    spec = apply_units(model(RL))
    values = spec.parameter_values()
    assert values["R"] == pytest.approx(pint_si(2.2, "kohm")[0], rel=1e-15)
    assert values["L"] == pytest.approx(pint_si(0.329, "mH")[0], rel=1e-15)
    assert values["i0"] == pytest.approx(5e-3, rel=1e-15)
    assert [p.unit for p in spec.parameters] == ["V", "kohm", "mH", "mA"]


def test_apply_units_is_idempotent_and_keeps_overrides_in_si():
    once = apply_units(model(RL))
    assert apply_units(once) == once
    overridden = once.with_parameters({"L": 0.5})
    assert apply_units(overridden).parameter_values()["L"] == 0.5


def test_plain_numbers_are_si_and_unchanged():
    spec = model(RL.replace("{value: 2.2, unit: kohm}", "2200.0"))
    assert apply_units(spec).parameter_values()["R"] == 2200.0


def test_bogus_unit_names_the_parameter_file_and_line():
    with pytest.raises(ModelErrors) as info:
        apply_units(model(RL.replace("unit: kohm", "unit: bogus"), file="bad.yaml"))
    msg = str(info.value)
    assert "bad.yaml:5" in msg and "parameter 'R'" in msg and "bogus" in msg


def test_injection_in_a_unit_is_refused_with_file_and_line():
    text = RL.replace("unit: kohm", "unit: \"__import__('os').system('true')\"")
    with pytest.raises(ModelErrors, match=r"bad.yaml:5:\d+: .*parameter 'R'.*unexpected character"):
        apply_units(model(text, file="bad.yaml"))


def test_an_expression_parameter_needs_an_si_unit():
    text = RL.replace("  i0: {value: 5, unit: mA}", "  i0: {value: 5, unit: mA}\n"
                      "  w: {value: 2*pi*50, unit: rpm}")
    with pytest.raises(ModelErrors, match=r"parameter 'w'.*SI unit.*rpm"):
        apply_units(model(text))
    ok = RL.replace("  i0: {value: 5, unit: mA}", "  i0: {value: 5, unit: mA}\n"
                    "  w: {value: 2*pi*50, unit: rad/s}")
    assert apply_units(model(ok)).parameter_values()["w"] == "2*pi*50"


# -- inference on small models, derived by hand -------------------------------------------
def test_rl_circuit_units_by_hand():
    """Se in V drives a 1-junction with R in ohm and I in H: every bond carries V and A;
    L's momentum p = e*t is V s; the powers are W, the energy J."""
    um = check_units(apply_units(model(RL)))
    for b in ("b1", "b2", "b3"):
        assert um.bonds[b] == (VOLT, AMP)
    assert um.signal_unit("L.f") == "A" and um.signal_unit("R.e") == "V"
    assert um.signal_unit("j.f") == "A" and um.signal_unit("b3.e") == "V"
    assert um.signal_unit("p_L") == "V s"
    assert um.dimension("p_L") == VOLT * Dimension(s=1)
    assert um.signal_unit("R.p") == "W" and um.signal_unit("L.E") == "J"
    assert um.signal_unit("L") == "mH" and um.signal_unit("t") == "s"
    assert um.signal_unit("nothing.e") is None


GY = """\
bondgraph: 1
name: motor
parameters:
  V: {value: 12, unit: V}
  Rm: {value: 1.6, unit: ohm}
  kt: {value: 0.06, unit: N m/A}
  b: 0.001
  x0: 0.0
signals:
  theta: {integral_of: shaft, initial: x0}
elements:
  V: {type: Se, value: V}
  coil: {type: "1"}
  Rm: {type: R, value: Rm}
  kt: {type: GY, modulus: kt}
  shaft: {type: "1"}
  b: {type: R, value: b}
bonds:
  - V -> coil
  - coil -> Rm
  - coil -> kt
  - kt -> shaft
  - shaft -> b
"""


def test_gyrator_between_electrical_and_mechanical_by_hand():
    """e1 = r f2: V = (N m/A) f2, so f2 is V A/(N m) = W/J = 1/s (rad/s); e2 = r f1 =
    (N m/A) A = N m. The friction b, given without a unit, is then N m s; the shaft's
    angle (an integral of its flow) is dimensionless, shown as rad."""
    um = check_units(apply_units(model(GY)))
    assert um.bonds["b3"] == (VOLT, AMP)
    assert um.bonds["b4"] == (NEWTON_METRE, PER_SECOND)
    assert um.signal_unit("shaft.f") == "rad/s" and um.signal_unit("kt.e2") == "N m"
    assert um.signal_unit("kt.f1") == "A" and um.signal_unit("kt.e1") == "V"
    assert um.parameters["b"] == NEWTON_METRE / PER_SECOND
    assert um.signal_unit("b") == "N m s"
    assert um.signal_unit("theta") == "rad" and um.parameters["x0"] == DIMENSIONLESS


def test_unit_kg_on_a_resistance_fails_naming_the_element_and_both_units():
    text = RL.replace("{value: 2.2, unit: kohm}", "{value: 1.6, unit: kg}")
    with pytest.raises(ModelError) as info:
        check_units(apply_units(model(text, file="r.yaml")))
    msg = str(info.value)
    assert nocol(msg).startswith("r.yaml:11: element 'R': ")
    assert "'R' is in kg" in msg and "must be in ohm (V/A)" in msg


def test_the_shipped_knee_with_a_resistance_in_kg_fails():
    text = model_text("knee_full").replace(
        "Rm: {value: 1.6, unit: ohm}", "Rm: {value: 1.6, unit: kg}")
    with pytest.raises(ModelError, match=r"knee.yaml:\d+:\d+: element 'Rm': .*kg.*ohm"):
        check_units(apply_units(loads(text, file="knee.yaml")))


@pytest.mark.parametrize("old, new, blamed, units", [
    ("Jm: {value: 1.46e-5, unit: kg m^2}", "Jm: {value: 1.46e-5, unit: kg}", "Jm",
     ("in kg", "must be in kg m^2")),
    ("kt: {value: 6.03e-2, unit: N m/A}", "kt: {value: 6.03e-2, unit: N m}", "kt",
     ("in N m", "must be in V s")),
    ("V: {value: 0.0, unit: V}", "V: {value: 0.0, unit: A}", "V", ("in A", "is in V")),
    ("kl: {value: 3.2e-4, unit: m/rad}", "kl: {value: 3.2e-4, unit: rad}", "kl",
     ("in rad", "must be in m")),
])
def test_the_element_that_disagrees_with_its_neighbours_is_blamed(old, new, blamed, units):
    """A rotor inertia in kg contradicts the gyrator, the screw and the friction beside it:
    one error, on the inertia, not one on each neighbour."""
    text = model_text("knee_full")
    assert old in text
    with pytest.raises(ModelError) as info:
        check_units(apply_units(loads(text.replace(old, new), file="knee.yaml")))
    assert not isinstance(info.value, ModelErrors)
    assert info.value.element == blamed and all(u in info.value.message for u in units)


def test_a_wrong_gyrator_modulus_fails():
    """The shaft's units come from its inertia, the coil's from the source: the gyrator
    between them is blamed, with both units."""
    text = GY.replace("unit: N m/A", "unit: kg").replace(
        "  b: 0.001\n", "  b: 0.001\n  J: {value: 0.01, unit: kg m^2}\n").replace(
        "  b: {type: R, value: b}\n", "  b: {type: R, value: b}\n  J: {type: I, value: J}\n") \
        + "  - shaft -> J\n"
    with pytest.raises(ModelError, match=r"m.yaml:\d+:\d+: element 'kt': GY modulus 'kt' is in "
                                         r"kg, but the modulus here must be in V s"):
        check_units(model(text))
    # with nothing on the shaft, the gyrator sets its units (no contradiction to find)
    assert check_units(model(GY.replace("unit: N m/A", "unit: kg"))).parameters["b"] is not None


def test_a_transformer_modulus_is_e1_over_e2():
    text = GY + "  - shaft -> tf\n  - tf -> nut\n  - nut -> m\n"
    text = text.replace("  b: {type: R, value: b}\n", "  b: {type: R, value: b}\n"
                        "  tf: {type: TF, modulus: kl}\n  nut: {type: \"1\"}\n"
                        "  m: {type: I, value: m}\n")
    text = text.replace("  b: 0.001\n", "  b: 0.001\n  kl: {value: 3.2e-4, unit: m/rad}\n"
                        "  m: {value: 1.0, unit: kg}\n")
    um = check_units(model(text))
    assert um.signal_unit("nut.f") == "m/s" and um.signal_unit("tf.e2") == "N"
    bad = text.replace("m: {value: 1.0, unit: kg}", "m: {value: 1.0, unit: kg m^2}")
    with pytest.raises(ModelError, match=r"element 'tf': TF modulus 'kl' is in m/rad \(= m\), "
                                         r"but the modulus here must be in 1 .*from 'kt', 'm'"):
        check_units(model(bad))


def test_sin_of_a_dimensional_argument_fails():
    text = RL.replace("V: {type: Se, value: V}", "V: {type: Se, value: V*sin(L)}")
    with pytest.raises(ModelError, match=r"element 'V'.*sin\(\) needs a dimensionless "
                                         r"argument, but 'L' is in H"):
        check_units(model(text))


def test_time_in_a_source_infers_a_frequency_and_a_bare_literal_frequency_fails():
    text = RL.replace("V: {type: Se, value: V}", "V: {type: Se, value: V*sin(w*t)}").replace(
        "  i0:", "  w: 314.0\n  i0:")
    assert check_units(model(text)).parameters["w"] == PER_SECOND
    literal = RL.replace("V: {type: Se, value: V}", "V: {type: Se, value: V*sin(2*pi*50*t)}")
    with pytest.raises(ModelError, match=r"sin\(\).*'2\*pi\*50\*t' is in s"):
        check_units(model(literal))


def test_a_sum_of_two_units_fails_and_powers_scale_exponents():
    text = RL.replace("  i0:", "  x: V + R\n  i0:")
    with pytest.raises(ModelError, match=r"parameter 'x'.*'R' in ohm and 'V' in V"):
        check_units(model(text))
    ok = RL.replace("  i0:", "  y: sqrt(R^2 + (V/i0)^2)\n  z: L^(1/2)*L^0.5\n  i0:")
    um = check_units(model(ok))
    assert um.parameters["y"] == OHM and um.parameters["z"] == um.parameters["L"]
    bad = RL.replace("  i0:", "  k: 2.0\n  y: R^k\n  i0:")
    with pytest.raises(ModelError, match=r"the base 'R' of 'R\^k' is in ohm"):
        check_units(model(bad))


def test_laws_are_checked_through_their_expression():
    text = """\
    bondgraph: 1
    parameters:
      V: {value: 12, unit: V}
      V_f: {value: 0.7, unit: V}
      R_d: {value: 0.01, unit: ohm}
      C0: 2.0
    elements:
      V: {type: Se, value: V}
      j: {type: "1"}
      D: {type: R, law: e = V_f + R_d*f}
      C2: {type: C, law: e = q/C0}
    bonds: [V -> j, j -> D, j -> C2]
    """
    um = check_units(model(text))
    assert um.signal_unit("C0") == "F" and um.signal_unit("q_C2") == "A s"
    with pytest.raises(ModelError, match=r"element 'D': R law 'e = V_f \+ R_d\*f'.*V s.*V"):
        check_units(model(text.replace("unit: ohm", "unit: H")))


def test_expression_parameter_with_a_unit_is_checked():
    text = RL.replace("  i0:", "  tau: {value: L/R, unit: s}\n  i0:")
    assert check_units(apply_units(model(text))).signal_unit("tau") == "s"
    with pytest.raises(ModelError, match=r"parameter 'tau' is declared in A, but its value "
                                         r"'L/R' is in s"):
        check_units(apply_units(model(text.replace("unit: s}", "unit: A}"))))


def test_switch_options_and_several_errors_at_once():
    text = RL.replace("  i0:", "  f_pwm: {value: 1, unit: kHz}\n  duty: 0.5\n  i0:") + \
        "switches:\n  Q: {kind: pwm, frequency: f_pwm, duty: duty, phase: 0}\n"
    um = check_units(apply_units(model(text)))
    assert um.parameters["duty"] == DIMENSIONLESS and um.signal_unit("f_pwm") == "kHz"
    bad = text.replace("unit: kHz", "unit: m").replace("unit: mH", "unit: kg")
    with pytest.raises(ModelErrors) as info:
        check_units(model(bad))
    assert {e.element for e in info.value.errors} == {"L", "Q"}
    assert "a frequency must be in 1/s" in str(info.value)


def test_unknowns_may_stay_unknown():
    m = Model("free")
    m.parameters(E=1.0, R=2.0, C=0.5)
    for add, name in ((m.Se, "E"), (m.R, "R"), (m.C, "C")):
        add(name, name)
    m.junction1("j")
    m.bonds("E -> j", "j -> R", "j -> C")
    um = check_units(m.spec())
    assert um.errors == () and um.signal_unit("C.e") is None and um.signal_unit("R") is None
    assert um.signal_unit("C.p") == "W" and um.signal_unit("C.E") == "J"


def test_a_cycle_of_parameters_does_not_hang():
    text = RL.replace("  i0:", "  a: b*2\n  b: a/2\n  i0:")
    infer_units(model(text))


# -- the shipped models -------------------------------------------------------------------
@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.name)
def test_shipped_models_pass_and_every_bond_is_known(path):
    um = check_units(apply_units(load(path)))
    assert all(e is not None and f is not None for e, f in um.bonds.values())
    assert all(e * f == VOLT * AMP for e, f in um.bonds.values())


def test_shipped_models_signals_have_the_units_a_reader_expects():
    def units(name, *signals):
        um = check_units(apply_units(load(ROOT / "models" / name)))
        return [um.signal_unit(s) for s in signals]
    assert units("knee_full.yaml", "Lm.f", "V.e", "Jk.f", "p_Lm", "p_Jk", "theta_k",
                 "nut.f", "kl.e2", "k_theta.e2", "Rm.p", "Jk.E") == \
        ["A", "V", "rad/s", "V s", "N m s", "rad", "m/s", "N", "N m", "W", "J"]
    assert units("knee_reduced.yaml", "keq", "Jeq", "beq", "k_theta", "alpha", "Jeq.f",
                 "keq.e2") == ["N m/A", "kg m^2", "N m s/rad", "1/m", "rad", "rad/s", "N m"]
    assert units("pwm_braking.yaml", "Cuc.e", "Lm.f", "omega_k.f", "keq.e1", "keq.e2",
                 "q_Cuc", "duty", "A.e") == \
        ["V", "A", "rad/s", "N m", "V", "A s", "1", "V"]
    assert units("pwm_swing.yaml", "gravity.e", "Jk.f", "Cuc.e", "k_theta.f2") == \
        ["N m", "rad/s", "V", "m/s"]
    assert units("boost.yaml", "L.f", "C.e", "X.e", "Vin.p") == ["A", "V", "V", "W"]


@pytest.mark.parametrize("build", [knee_full, knee_reduced])
def test_the_dsl_examples_pass(build):
    um = check_units(build())
    assert um.errors == ()
    if build is knee_full:     # theta_k in cos(alpha_o - theta_k): the knee turns in rad/s
        assert um.signal_unit("Jk.f") == "rad/s" and um.signal_unit("theta_k") == "rad"
