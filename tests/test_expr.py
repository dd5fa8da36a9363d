"""bondgraph.expr: the safe expression parser for untrusted model text."""
import ast
import builtins
import re
import time
from pathlib import Path

import pytest
import sympy as sp
import sympy.parsing.sympy_parser

from bondgraph import expr as expr_module
from bondgraph.errors import ExpressionError, ModelError, Source
from bondgraph.expr import FUNCTIONS, names_in, parse_assignment, parse_expression
from tests.helpers import nocol

a, b, c, d, x, y = sp.symbols("a b c d x y")
NAMES = {"a": a, "b": b, "c": c, "d": d, "x": x, "y": y}


def P(text, names=NAMES, **kw):
    return parse_expression(text, names, **kw)


def raises_at(text, message, column, parse=P):
    """Assert ``parse(text)`` fails with ``message`` (a literal) at 0-based ``column``."""
    pattern = re.escape(message) + ".*" + re.escape(f"at column {column + 1}")
    with pytest.raises(ExpressionError, match=pattern) as info:
        parse(text)
    assert info.value.column == column
    return info.value


# -- precedence and associativity ---------------------------------------------------

@pytest.mark.parametrize("text, expected", [
    ("a + b*c", a + b * c),
    ("a*b + c", a * b + c),
    ("a - b - c", (a - b) - c),
    ("a - (b - c)", a - b + c),
    ("a / b / c", (a / b) / c),
    ("a / (b / c)", a * c / b),
    ("a / b * c", (a / b) * c),
    ("-a^2", -(a ** 2)),
    ("(-a)^2", a ** 2),
    ("-a**2", -(a ** 2)),
    ("2^3^2", sp.Integer(512)),
    ("(2^3)^2", sp.Integer(64)),
    ("a^b^c", sp.Pow(a, sp.Pow(b, c))),
    ("a**b**c", sp.Pow(a, sp.Pow(b, c))),
    ("a^b**c", sp.Pow(a, sp.Pow(b, c))),
    ("a^-b", sp.Pow(a, -b)),
    ("a^-b^2", sp.Pow(a, -(b ** 2))),
    ("-a*b", -(a * b)),
    ("a*-b", a * (-b)),
    ("+a - -b", a + b),
    ("--a", a),
    ("a^2*b", (a ** 2) * b),
    ("a*b^2", a * (b ** 2)),
    ("2*a^2/3", sp.Rational(2, 3) * a ** 2),
    ("a - b*c^d/x + y", a - b * c ** d / x + y),
    ("(a + b)*(c - d)", (a + b) * (c - d)),
    (" \ta\n+  b\r\n", a + b),
    ("sin(a)^2", sp.sin(a) ** 2),
    ("-sin(a + b*c)", -sp.sin(a + b * c)),
])
def test_precedence_and_associativity(text, expected):
    assert P(text) == expected


@pytest.mark.parametrize("text, expected", [
    ("42", sp.Integer(42)), ("007", sp.Integer(7)), ("0", sp.Integer(0)),
    ("3.2e-4", sp.Float("3.2e-4", 17)), (".5", sp.Float("0.5", 17)),
    ("1E3", sp.Float("1000", 17)), ("5.", sp.Float("5", 17)),
    ("2.5E+2", sp.Float("250", 17)), ("0.1", sp.Float("0.1", 17)),
])
def test_numbers(text, expected):
    got = P(text)
    assert type(got) is type(expected) and got == expected
    if isinstance(got, sp.Float):
        assert got._prec == sp.Float("1", 17)._prec      # 17 significant digits
        assert float(got) == float(text)                  # exact to double precision


def test_pi_is_builtin_and_can_be_overridden():
    assert P("2*pi") == 2 * sp.pi
    p = sp.Symbol("p")
    assert P("2*pi", {"pi": p}) == 2 * p


def test_names_may_stand_for_expressions():
    assert P("k*q", {"k": 2 * x, "q": sp.sin(y)}) == 2 * x * sp.sin(y)


# -- functions -----------------------------------------------------------------------

def test_whitelist_is_exact_and_read_only():
    assert set(FUNCTIONS) == {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sqrt",
                              "exp", "log", "tanh", "abs", "min", "max", "sign"}
    assert FUNCTIONS["atan2"] == (sp.atan2, 2, 2)
    assert FUNCTIONS["log"] == (sp.log, 1, 1)
    assert FUNCTIONS["abs"][0] is sp.Abs
    assert FUNCTIONS["min"] == (sp.Min, 2, None) and FUNCTIONS["max"] == (sp.Max, 2, None)
    with pytest.raises(TypeError):
        FUNCTIONS["eval"] = (eval, 1, 1)
    assert "eval" not in FUNCTIONS


@pytest.mark.parametrize("text, expected", [
    ("sin(a)", sp.sin(a)), ("cos(a)", sp.cos(a)), ("tan(a)", sp.tan(a)),
    ("asin(a)", sp.asin(a)), ("acos(a)", sp.acos(a)), ("atan(a)", sp.atan(a)),
    ("atan2(a, b)", sp.atan2(a, b)), ("sqrt(a)", sp.sqrt(a)), ("exp(a)", sp.exp(a)),
    ("log(a)", sp.log(a)), ("tanh(a)", sp.tanh(a)), ("abs(a)", sp.Abs(a)),
    ("min(a, b)", sp.Min(a, b)), ("min(a, b, c)", sp.Min(a, b, c)),
    ("max(a, b)", sp.Max(a, b)), ("max(a, b, c, d)", sp.Max(a, b, c, d)),
    ("max(a, b, c, d, x, y, a + 1, b + 1)", sp.Max(a, b, c, d, x, y, a + 1, b + 1)),
    ("sign(a)", sp.sign(a)),
    ("sin(pi/2) + cos(0) + sqrt(4) + abs(-3) + max(1, 2) + min(1, 2) + sign(-5)",
     sp.Integer(1 + 1 + 2 + 3 + 2 + 1 - 1)),
])
def test_every_function(text, expected):
    assert P(text) == expected


def test_every_whitelisted_function_is_tested():
    tested = {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sqrt", "exp", "log",
              "tanh", "abs", "min", "max", "sign"}
    assert tested == set(FUNCTIONS)


# -- errors: message names the bad token, column is 0-based --------------------------

@pytest.mark.parametrize("text, message, column", [
    ("a $ b", "unexpected character '$'", 2),
    ("a b", "unexpected token 'b'", 2),
    ("2x", "unexpected token 'x'", 1),
    ("1.2.3", "unexpected token '.3'", 3),
    ("a * * b", "unexpected token '*'", 4),
    ("a +", "unexpected end of expression", 3),
    ("sin()", "unexpected token ')'", 4),
    ("max(a,)", "unexpected token ')'", 6),
    ("a = b", "unexpected token '='", 2),
    ("(a + b", "unbalanced parenthesis '('", 0),
    ("sin((a + b)", "unbalanced parenthesis '('", 3),
    ("a + b)", "unbalanced parenthesis ')'", 5),
    ("(a))", "unbalanced parenthesis ')'", 3),
    ("a + q", "unknown name 'q'", 4),
    ("a*sin(zz)", "unknown name 'zz'", 6),
    ("sin + 1", "unknown name 'sin'", 0),
    ("foo(a)", "unknown function 'foo'", 0),
    ("a + a(b)", "unknown function 'a'", 4),
    ("atan2(a)", "function 'atan2' takes 2 arguments, got 1", 0),
    ("1 + atan2(a, b, c)", "function 'atan2' takes 2 arguments, got 3", 4),
    ("sin(a, b)", "function 'sin' takes 1 argument, got 2", 0),
    ("log(a, 10)", "function 'log' takes 1 argument, got 2", 0),
    ("max(a)", "function 'max' takes 2 or more arguments, got 1", 0),
    ("min(a)", "function 'min' takes 2 or more arguments, got 1", 0),
    ("   ", "empty expression", 0),
])
def test_error_names_token_and_column(text, message, column):
    raises_at(text, message, column)


def test_empty_string():
    with pytest.raises(ExpressionError, match="empty expression") as info:
        P("")
    assert info.value.column == 0


def test_too_long():
    text = "a+" * 5000 + "a"            # 10001 characters
    err = raises_at(text, "expression too long (10001 characters, limit 10000)", 10000)
    assert len(str(err)) < 200          # the message quotes only the head
    assert P("a+" * 4999 + "10") == 4999 * a + 10           # 10000 characters is fine


@pytest.mark.parametrize("open_, close", [("(", ")"), ("sin(", ")"), ("-", ""), ("a^", "")])
def test_nesting_limit(open_, close):
    ok = open_ * 100 + "b" + close * 100
    assert P(ok) is not None
    bad = open_ * 101 + "b" + close * 101
    raises_at(bad, "expression too deeply nested (limit 100)", len(open_) * 101)


@pytest.mark.parametrize("text, message, column", [
    ("9^99999", "exponent too large (limit 1000)", 1),
    ("10^10^10", "exponent too large (limit 1000)", 2),
    ("2^1001", "exponent too large (limit 1000)", 1),
    ("x^(9^300)", "exponent too large (limit 1000)", 1),
    ("(2*x)^(9^300)", "exponent too large (limit 1000)", 5),
    ("10^309", "power too large (beyond double range)", 2),
    ("0.1^400", "power too large (beyond double range)", 3),
    ("(9^300*x)^2", "power too large (beyond double range)", 9),
    ("exp(9^300*log(2))", "exponent too large (limit 1000)", 0),
    ("exp(x + 500*log(10))", "power too large (beyond double range)", 0),
    ("exp(9^300*(log(2) + log(3)))", "exponent too large (limit 1000)", 0),
    ("1e400", "number too large (beyond double range)", 0),
    ("9^300*9^300", "number too large (beyond double range)", 0),
    ("exp(800.0)", "number too large (beyond double range)", 0),
    ("9" * 4301, "number too long (limit 4300 characters)", 0),
    ("max(" + ",".join(f"x*{i}" for i in range(2, 11)) + ")",
     "too many operands for 'max' (9, limit 8)", 0),
    ("min(min(a, b, c), min(a + 1, b + 1, c + 1), a + 2, b + 2, c + 2)",
     "too many operands for 'min' (9, limit 8)", 0),
])
def test_enormous_work_is_rejected_not_computed(text, message, column):
    start = time.perf_counter()
    raises_at(text, message, column)
    assert time.perf_counter() - start < 5


@pytest.mark.parametrize("text, expected", [
    ("2^1000", sp.Integer(2) ** 1000),
    ("(1/2)^1000", sp.Rational(1, 2 ** 1000)),
    ("x^1000", x ** 1000),
    ("exp(2*log(2000*x))", 4_000_000 * x ** 2),
    ("1e-400", sp.Float("1e-400", 17)),
    ("9^300", sp.Integer(9) ** 300),
])
def test_large_but_reasonable_numbers_are_fine(text, expected):
    assert P(text) == expected


def test_error_carries_source_and_element():
    err = raises_at("R0*q", "unknown name 'q'", 3,
                    parse=lambda t: P(t, {"R0": a}, source=Source("m.yaml", 4), element="R1"))
    assert isinstance(err, ModelError) and isinstance(err, ValueError)
    assert err.source == Source("m.yaml", 4) and err.element == "R1"
    assert err.text == "R0*q"
    assert nocol(str(err)) == "m.yaml:4: element 'R1': unknown name 'q' in 'R0*q' at column 4"


def test_text_must_be_a_string():
    with pytest.raises(TypeError):
        P(3.0)


# -- hostile input -------------------------------------------------------------------

@pytest.mark.parametrize("text, message", [
    ("__import__('os').system('ls')", "unexpected character \"'\""),
    ("().__class__", "unexpected character '.'"),
    ("x.real", "unexpected character '.'"),
    ("pi.evalf()", "unexpected character '.'"),
    ("lambda: 1", "unexpected character ':'"),
    ("a[0]", "unexpected character '['"),
    ("'s'", "unexpected character \"'\""),
    ('"s"', "unexpected character '\"'"),
    ("{a}", "unexpected character '{'"),
    ("a; b", "unexpected character ';'"),
    ("a # comment", "unexpected character '#'"),
    ("a @ b", "unexpected character '@'"),
    ("a < b", "unexpected character '<'"),
    ("a == b", "unexpected token '='"),
    ("a if b else c", "unexpected token 'if'"),
    ("lambda x: x", "unexpected character ':'"),
    ("__import__(a)", "unknown function '__import__'"),
    ("eval(a)", "unknown function 'eval'"),
    ("exec(a)", "unknown function 'exec'"),
    ("sympify(a)", "unknown function 'sympify'"),
    ("Symbol(a)", "unknown function 'Symbol'"),
    ("getattr(a, b)", "unknown function 'getattr'"),
    ("sin(a)(b)", "unexpected token '('"),
    ("__class__", "unknown name '__class__'"),
    ("__builtins__", "unknown name '__builtins__'"),
    ("x\x00", "unexpected character '\\x00'"),
    ("\u03c0", "unexpected character '\u03c0'"),               # Greek pi
    ("\uff11 + a", "unexpected character '\uff11'"),           # fullwidth digit
    ("a\u00a0+ b", "unexpected character '\\xa0'"),            # no-break space
])
def test_hostile_input_is_rejected(text, message):
    with pytest.raises(ExpressionError, match=re.escape(message)):
        P(text)
    with pytest.raises(ExpressionError, match=re.escape(message)):
        parse_assignment("e = " + text, NAMES, targets={"e"})
    if "unknown name" not in message:       # names_in declares nothing, so knows every name
        with pytest.raises(ExpressionError, match=re.escape(message)):
            names_in(text)


KNEE = "sqrt(L1^2 + L2^2 - 2*L1*L2*cos(alpha_o - theta_k)) / (L1*L2*sin(alpha_o - theta_k))"
LONG = ("R0*tanh(f/f0) + 3.2e-4*f^2 - sign(f)*abs(F_c) + max(0, k*(x - x0))"
        " - min(e, 1E3) + atan2(y, x)*exp(-t/tau) + log(1 + sqrt(x^2 + y^2))"
        " + asin(0.5*sin(theta)) + acos(.25*cos(theta)) + atan(tan(theta)/2) - 2**-3")


def test_no_eval_exec_sympify_or_parse_expr(monkeypatch):
    syms = {n: sp.Symbol(n) for n in names_in(LONG) | names_in(KNEE)}
    expected = (P(LONG, syms), P(KNEE, syms),
                parse_assignment("e = " + LONG, syms, targets={"e"}), names_in(LONG))

    def forbidden(*args, **kwargs):
        raise AssertionError("forbidden call")

    for target, name in [(builtins, "eval"), (builtins, "exec"), (builtins, "compile"),
                         (sp, "sympify"), (sp, "parse_expr"), (sp, "lambdify"),
                         (sympy.parsing.sympy_parser, "parse_expr")]:
        monkeypatch.setattr(target, name, forbidden)
    with pytest.raises(AssertionError):
        sp.sympify("1")                     # the patch is in force
    sp.core.cache.clear_cache()             # no result may come from sympy's cache
    assert P(LONG, syms) == expected[0]
    assert P(KNEE, syms) == expected[1]
    assert parse_assignment("e = " + LONG, syms, targets={"e"}) == expected[2]
    assert names_in(LONG) == expected[3] == {"R0", "f", "f0", "F_c", "k", "x", "x0", "e",
                                             "y", "t", "tau", "theta"}


def test_module_names_no_dynamic_evaluation():
    tree = ast.parse(Path(expr_module.__file__).read_text())
    banned = {"eval", "exec", "compile", "sympify", "parse_expr", "lambdify", "__import__",
              "getattr", "S"}
    used = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    used |= {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)
             and not (n.attr == "compile" and getattr(n.value, "id", None) == "re")}
    assert not used & banned


# -- names_in and parse_assignment ---------------------------------------------------

@pytest.mark.parametrize("text, expected", [
    ("R0*tanh(f/f0)", {"R0", "f", "f0"}),
    ("sin(sin)", {"sin"}),                   # only the call position is a function
    ("2*pi*omega", {"omega"}),               # pi always resolves
    ("3.5", set()),
    (KNEE, {"L1", "L2", "alpha_o", "theta_k"}),
])
def test_names_in(text, expected):
    assert names_in(text) == expected


@pytest.mark.parametrize("text, message, column", [
    ("a +", "unexpected end of expression", 3),
    ("foo(a)", "unknown function 'foo'", 0),
    ("atan2(a)", "function 'atan2' takes 2 arguments, got 1", 0),
    ("(a", "unbalanced parenthesis '('", 0),
    ("a.b", "unexpected character '.'", 1),
    ("9^99999", "exponent too large (limit 1000)", 1),
])
def test_names_in_checks_syntax(text, message, column):
    raises_at(text, message, column, parse=names_in)


def test_parse_assignment():
    R0, f0, e, f = sp.symbols("R0 f0 e f")
    names = {"R0": R0, "f0": f0, "e": e, "f": f}
    assert parse_assignment("e = R0*tanh(f/f0)", names, targets={"e", "f"}) \
        == ("e", R0 * sp.tanh(f / f0))
    assert parse_assignment("  f=e/R0 ", names, targets={"e", "f"}) == ("f", e / R0)
    assert parse_assignment("e = -f^2", names, targets=("e",)) == ("e", -(f ** 2))


@pytest.mark.parametrize("text, message, column", [
    ("g = a", "cannot assign to 'g' (allowed: e, f)", 0),
    ("a = b", "cannot assign to 'a' (allowed: e, f)", 0),
    ("= a", "expected an assignment target, got '='", 0),
    ("2 = a", "expected an assignment target, got '2'", 0),
    ("(e) = a", "expected an assignment target, got '('", 0),
    ("e", "expected '=' after 'e'", 1),
    ("e a", "expected '=' after 'e', got 'a'", 2),
    ("e + 1 = a", "expected '=' after 'e', got '+'", 2),
    ("e = ", "unexpected end of expression", 4),
    ("e = a = b", "unexpected token '='", 6),
    ("e == a", "unexpected token '='", 3),
    ("e = q", "unknown name 'q'", 4),
    ("e = sin(a", "unbalanced parenthesis '('", 7),
    ("", "empty expression", 0),
])
def test_parse_assignment_errors(text, message, column):
    if not text:
        with pytest.raises(ExpressionError, match=message):
            parse_assignment(text, NAMES, targets={"e", "f"})
        return
    raises_at(text, message, column,
              parse=lambda t: parse_assignment(t, NAMES, targets={"e", "f"}))


# -- a realistic expression ----------------------------------------------------------

def test_knee_jacobian_matches_direct_sympy():
    L1, L2, al, th = sp.symbols("L1 L2 alpha_o theta_k", positive=True)
    names = {"L1": L1, "L2": L2, "alpha_o": al, "theta_k": th}
    got = P(KNEE, names)
    direct = sp.sqrt(L1**2 + L2**2 - 2*L1*L2*sp.cos(al - th)) / (L1*L2*sp.sin(al - th))
    assert sp.simplify(got - direct) == 0
    assert got.free_symbols == {L1, L2, al, th}
    vals = {L1: 0.3, L2: 0.25, al: 1.1, th: 0.4}
    assert float(got.subs(vals)) == pytest.approx(float(direct.subs(vals)), rel=1e-15)
