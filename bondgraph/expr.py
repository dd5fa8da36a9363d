"""Safe parsing of expressions from model files into sympy objects.

Model files are untrusted, so expression text is tokenized by a regular
expression and parsed by a small precedence-climbing parser that builds
sympy objects directly. The text never reaches ``eval``, ``exec``,
``sympy.sympify`` or ``sympy.parse_expr``.

Grammar, loosest binding first::

    sum     := product (('+' | '-') product)*
    product := unary (('*' | '/') unary)*
    unary   := ('+' | '-') unary | power
    power   := atom (('^' | '**') unary)?          # right-associative
    atom    := NUMBER | NAME | NAME '(' sum (',' sum)* ')' | '(' sum ')'

So ``-x^2`` is ``-(x^2)`` and ``2^3^2`` is ``2^9``.

Examples
--------
>>> import sympy
>>> x = sympy.Symbol("x")
>>> parse_expression("-x^2 + 2*sin(pi/2)", {"x": x})
2 - x**2
"""
from __future__ import annotations

import math
import re
from collections.abc import Mapping
from types import MappingProxyType

import sympy

from bondgraph.errors import ExpressionError, Source

__all__ = ["FUNCTIONS", "parse_expression", "parse_assignment", "names_in",
           "MAX_LENGTH", "MAX_DEPTH"]

MAX_LENGTH = 10_000      # characters
MAX_DEPTH = 100          # nested parentheses, calls, unary signs and powers
MAX_EXPONENT = 1000      # |exponent| allowed when base and exponent are numbers
MAX_LOG10 = 308          # |log10| of a numeric power's result (double range)
MAX_DIGITS = 4300        # numeric literal length (Python's int-from-str limit)
MAX_LATTICE_ARGS = 16    # min/max operands after flattening (sympy is superquadratic)

FUNCTIONS: Mapping[str, tuple] = MappingProxyType({
    "sin": (sympy.sin, 1, 1), "cos": (sympy.cos, 1, 1), "tan": (sympy.tan, 1, 1),
    "asin": (sympy.asin, 1, 1), "acos": (sympy.acos, 1, 1),
    "atan": (sympy.atan, 1, 1), "atan2": (sympy.atan2, 2, 2),
    "sqrt": (sympy.sqrt, 1, 1), "exp": (sympy.exp, 1, 1), "log": (sympy.log, 1, 1),
    "tanh": (sympy.tanh, 1, 1), "abs": (sympy.Abs, 1, 1),
    "min": (sympy.Min, 2, None), "max": (sympy.Max, 2, None),
    "sign": (sympy.sign, 1, 1),
})
"""Whitelisted functions: name -> (sympy callable, min_args, max_args or None)."""

_CONSTANTS = {"pi": sympy.pi}

_TOKEN = re.compile(r"""
    (?P<ws>\s+)
  | (?P<num>(?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?)
  | (?P<name>[A-Za-z_][A-Za-z_0-9]*)
  | (?P<op>\*\*|[-+*/^(),=])
""", re.VERBOSE | re.ASCII)


class _Tok:
    __slots__ = ("kind", "text", "col")

    def __init__(self, kind: str, text: str, col: int):
        self.kind, self.text, self.col = kind, text, col


class _Parser:
    def __init__(self, text, resolve, source, element):
        if not isinstance(text, str):
            raise TypeError(f"expression must be a str, not {type(text).__name__}")
        self.text, self.resolve = text, resolve
        self.source, self.element = source, element
        if len(text) > MAX_LENGTH:
            # Show only the head of the text: the message would be enormous.
            raise ExpressionError(
                f"expression too long ({len(text)} characters, limit {MAX_LENGTH})",
                text=text[:40] + "...", column=MAX_LENGTH, source=source, element=element)
        self.toks = self._tokenize()
        self.i = 0
        self.depth = 0

    def error(self, message, col):
        return ExpressionError(message, text=self.text, column=col,
                               source=self.source, element=self.element)

    def _tokenize(self):
        toks, pos, text = [], 0, self.text
        while pos < len(text):
            m = _TOKEN.match(text, pos)
            if m is None:
                raise self.error(f"unexpected character {text[pos]!r}", pos)
            if m.lastgroup != "ws":
                toks.append(_Tok(m.lastgroup, m.group(), pos))
            pos = m.end()
        if not toks:
            raise self.error("empty expression", 0)
        toks.append(_Tok("end", "", len(text)))
        return toks

    # -- token helpers
    @property
    def tok(self) -> _Tok:
        return self.toks[self.i]

    def accept(self, *ops):
        t = self.tok
        if t.kind == "op" and t.text in ops:
            self.i += 1
            return t
        return None

    def unexpected(self, t=None):
        t = t or self.tok
        if t.kind == "end":
            return self.error("unexpected end of expression", t.col)
        if t.text == ")":
            return self.error("unbalanced parenthesis ')'", t.col)
        return self.error(f"unexpected token {t.text!r}", t.col)

    def enter(self, t):
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise self.error(f"expression too deeply nested (limit {MAX_DEPTH})", t.col)

    # -- grammar
    def parse_all(self):
        e = self.sum()
        if self.tok.kind != "end":
            raise self.unexpected()
        return e

    def sum(self):
        terms = [self.product()]
        while (t := self.accept("+", "-")):
            p = self.product()
            terms.append(p if t.text == "+" else -p)
        return terms[0] if len(terms) == 1 else sympy.Add(*terms)

    def product(self):
        factors = [self.unary()]
        while (t := self.accept("*", "/")):
            u = self.unary()
            factors.append(u if t.text == "*" else sympy.Pow(u, -1))
        return factors[0] if len(factors) == 1 else sympy.Mul(*factors)

    def unary(self):
        if (t := self.accept("+", "-")):
            self.enter(t)
            u = self.unary()
            self.depth -= 1
            return u if t.text == "+" else -u
        return self.power()

    def power(self):
        base = self.atom()
        if (t := self.accept("^", "**")):
            self.enter(t)
            exponent = self.unary()
            self.depth -= 1
            self.check_power(base, exponent, t.col)
            return sympy.Pow(base, exponent)
        return base

    def check_power(self, base, exponent, col):
        if not (base.is_number and exponent.is_number):
            return
        try:
            e = abs(complex(exponent.evalf(20)))
            b = abs(complex(base.evalf(20)))
        except (TypeError, ValueError, OverflowError):
            raise self.error("numeric power cannot be evaluated safely", col) from None
        if e > MAX_EXPONENT or (b != 0 and e * abs(math.log10(b)) > MAX_LOG10):
            raise self.error("numeric power too large", col)

    def atom(self):
        t = self.tok
        if t.kind == "num":
            self.i += 1
            if len(t.text) > MAX_DIGITS:
                raise self.error(f"number too long (limit {MAX_DIGITS} characters)", t.col)
            if t.text.isdigit():
                return sympy.Integer(t.text)
            return sympy.Float(t.text, 17)
        if t.kind == "name":
            self.i += 1
            if (open_ := self.accept("(")):
                return self.call(t, open_)
            return self.resolve(t, self)
        if (open_ := self.accept("(")):
            self.enter(open_)
            e = self.sum()
            self.close(open_)
            return e
        raise self.unexpected()

    def close(self, open_):
        if not self.accept(")"):
            if self.tok.kind == "end":
                raise self.error("unbalanced parenthesis '('", open_.col)
            raise self.unexpected()
        self.depth -= 1

    def call(self, name, open_):
        if name.text not in FUNCTIONS:
            raise self.error(f"unknown function {name.text!r}", name.col)
        fn, lo, hi = FUNCTIONS[name.text]
        self.enter(name)
        args = [self.sum()]
        while self.accept(","):
            args.append(self.sum())
        self.close(open_)
        n = len(args)
        if n < lo or (hi is not None and n > hi):
            want = str(lo) if lo == hi else f"{lo} or more" if hi is None else f"{lo}-{hi}"
            raise self.error(f"function {name.text!r} takes {want} argument"
                             f"{'s' if want != '1' else ''}, got {n}", name.col)
        if fn in (sympy.Min, sympy.Max):
            flat = sum(len(a.args) if isinstance(a, fn) else 1 for a in args)
            if flat > MAX_LATTICE_ARGS:
                raise self.error(f"too many operands for {name.text!r} ({flat}, "
                                 f"limit {MAX_LATTICE_ARGS})", name.col)
        return fn(*args)


def _lookup(names):
    def resolve(t, parser):
        if t.text in names:
            value = names[t.text]
        elif t.text in _CONSTANTS:
            value = _CONSTANTS[t.text]
        else:
            raise parser.error(f"unknown name {t.text!r}", t.col)
        if not isinstance(value, sympy.Basic):
            raise TypeError(f"names[{t.text!r}] must be a sympy object, "
                            f"not {type(value).__name__}")
        return value
    return resolve


def parse_expression(text: str, names: Mapping[str, sympy.Basic], *,
                     source: Source | None = None,
                     element: str | None = None) -> sympy.Expr:
    """Parse ``text`` into a sympy expression.

    Parameters
    ----------
    text : str
        The expression, e.g. ``"R0*tanh(f/f0)"``.
    names : Mapping[str, sympy.Basic]
        Every identifier the text may use, mapped to the sympy object it
        stands for. ``pi`` is always available unless ``names`` overrides it.
    source, element : optional
        Where the text came from; copied into any error.

    Returns
    -------
    sympy.Expr

    Raises
    ------
    ExpressionError
        On bad syntax, an unknown name or function, a wrong argument count,
        or when a safety limit (length, nesting, numeric power) is exceeded.

    Examples
    --------
    >>> import sympy
    >>> f, f0 = sympy.symbols("f f0")
    >>> parse_expression("2^3^2 - f/f0", {"f": f, "f0": f0})
    512 - f/f0
    >>> parse_expression("1 + y", {"f": f})
    Traceback (most recent call last):
    ...
    bondgraph.errors.ExpressionError: unknown name 'y' in '1 + y' at column 5
    """
    return _Parser(text, _lookup(names), source, element).parse_all()


def parse_assignment(text: str, names: Mapping[str, sympy.Basic], *,
                     targets, source: Source | None = None,
                     element: str | None = None) -> tuple[str, sympy.Expr]:
    """Parse ``"lhs = expr"`` where ``lhs`` is one identifier from ``targets``.

    Parameters
    ----------
    text : str
        E.g. ``"e = R0*tanh(f/f0)"``.
    names : Mapping[str, sympy.Basic]
        Identifiers allowed on the right-hand side (see `parse_expression`).
    targets : collection of str
        Allowed left-hand sides, e.g. ``{"e", "f"}``.
    source, element : optional
        Copied into any error.

    Returns
    -------
    tuple of (str, sympy.Expr)
        The target name and the parsed right-hand side.

    Examples
    --------
    >>> import sympy
    >>> f, R0, f0 = sympy.symbols("f R0 f0")
    >>> parse_assignment("e = R0*tanh(f/f0)", {"f": f, "R0": R0, "f0": f0},
    ...                  targets={"e", "f"})
    ('e', R0*tanh(f/f0))
    """
    p = _Parser(text, _lookup(names), source, element)
    lhs = p.tok
    if lhs.kind != "name":
        raise p.error(f"expected an assignment target, got {lhs.text!r}"
                      if lhs.kind != "end" else "expected an assignment target", lhs.col)
    if lhs.text not in targets:
        allowed = ", ".join(sorted(targets))
        raise p.error(f"cannot assign to {lhs.text!r} (allowed: {allowed})", lhs.col)
    p.i += 1
    if not p.accept("="):
        t = p.tok
        raise p.error("expected '=' after target" + (f", got {t.text!r}" if t.text else ""),
                      t.col)
    return lhs.text, p.parse_all()


def names_in(text: str) -> set[str]:
    """Return the identifiers ``text`` uses, after a full syntax check.

    Function names in call position and the built-in constant ``pi`` are
    excluded (``pi`` always resolves), so ``names_in(t) - declared`` lists
    exactly the missing names. Nothing needs to be declared beforehand.

    Raises
    ------
    ExpressionError
        On bad syntax, an unknown function or a wrong argument count.

    Examples
    --------
    >>> sorted(names_in("R0*tanh(f/f0) + pi"))
    ['R0', 'f', 'f0']
    """
    found: set[str] = set()

    def resolve(t, parser):
        if t.text not in _CONSTANTS:
            found.add(t.text)
        return sympy.Symbol(t.text)

    _Parser(text, resolve, None, None).parse_all()
    return found
