"""Safe parsing of expressions from model files into sympy objects.

Model files are untrusted: expression text is split by a regular expression
and parsed by a small recursive-descent parser that builds sympy objects
directly. Text never reaches ``eval``, ``exec``, ``sympify`` or ``parse_expr``.
Grammar, loosest binding first::

    sum     := product (('+' | '-') product)*
    product := unary (('*' | '/') unary)*
    unary   := ('+' | '-') unary | power
    power   := atom (('^' | '**') unary)?          # right-associative
    atom    := NUMBER | NAME | NAME '(' sum (',' sum)* ')' | '(' sum ')'

So ``-x^2`` is ``-(x^2)`` and ``2^3^2`` is ``2^9``. The ``MAX_*`` constants
bound the work an expression can cause; each breach is an `ExpressionError`.
"""
from __future__ import annotations

import math
import re
from collections import namedtuple
from collections.abc import Collection, Mapping
from types import MappingProxyType

import sympy

from bondgraph.errors import ExpressionError, Source

__all__ = ["FUNCTIONS", "parse_expression", "parse_assignment", "names_in"]

MAX_LENGTH = 10_000     # characters
MAX_DEPTH = 100         # nested parentheses, calls, signs and exponents
MAX_DIGITS = 4300       # characters in one number (Python's int-from-str limit)
MAX_EXPONENT = 1000     # |numeric exponent|, whatever the base
MAX_LOG10 = 308         # |log10| of numbers and numeric powers: double range
MAX_LATTICE_ARGS = 8    # min/max operands after flattening (sympy is superquadratic)

FUNCTIONS: Mapping[str, tuple] = MappingProxyType({
    "sin": (sympy.sin, 1, 1), "cos": (sympy.cos, 1, 1), "tan": (sympy.tan, 1, 1),
    "asin": (sympy.asin, 1, 1), "acos": (sympy.acos, 1, 1),
    "atan": (sympy.atan, 1, 1), "atan2": (sympy.atan2, 2, 2),
    "sqrt": (sympy.sqrt, 1, 1), "exp": (sympy.exp, 1, 1), "log": (sympy.log, 1, 1),
    "tanh": (sympy.tanh, 1, 1), "abs": (sympy.Abs, 1, 1),
    "min": (sympy.Min, 2, None), "max": (sympy.Max, 2, None), "sign": (sympy.sign, 1, 1),
})
"""Whitelisted functions: name -> (sympy callable, min_args, max_args or None)."""

_CONSTANTS = {"pi": sympy.pi}

_TOKEN = re.compile(r"""
    (?P<ws>\s+)
  | (?P<num>(?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?)
  | (?P<name>[A-Za-z_][A-Za-z_0-9]*)
  | (?P<op>\*\*|[-+*/^(),=])
  | (?P<bad>.)
""", re.VERBOSE | re.ASCII | re.DOTALL)

_Tok = namedtuple("_Tok", "kind text col")


def _abs(x) -> float:
    # |x| of a numeric sympy expression; inf if that cannot be had.
    try:
        return abs(complex(x.evalf(20)))
    except (TypeError, ValueError, OverflowError):
        return math.inf


def _digits(base) -> float:
    # Decimal orders of magnitude in the numeric factors of base.
    total = 0.0
    for f in sympy.Mul.make_args(base):
        if f.is_Rational:
            total += max(math.log10(abs(f.p) or 1), math.log10(f.q))
        elif f.is_number:
            v = _abs(f)
            total += abs(math.log10(v)) if 0 < v < math.inf else (v == math.inf) * math.inf
    return total


class _Parser:
    def __init__(self, text, resolve, source, element):
        if not isinstance(text, str):
            raise TypeError(f"expression must be a str, not {type(text).__name__}")
        self.text, self.resolve, self.source, self.element = text, resolve, source, element
        if len(text) > MAX_LENGTH:      # quote only the head of the text
            raise ExpressionError(f"expression too long ({len(text)} characters, "
                                  f"limit {MAX_LENGTH})", text=text[:40] + "...",
                                  column=MAX_LENGTH, source=source, element=element)
        self.toks = []
        for m in _TOKEN.finditer(text):
            if m.lastgroup == "bad":
                raise self.error(f"unexpected character {m.group()!r}", m.start())
            if m.lastgroup != "ws":
                self.toks.append(_Tok(m.lastgroup, m.group(), m.start()))
        if not self.toks:
            raise self.error("empty expression", 0)
        self.toks.append(_Tok("end", "", len(text)))
        self.i, self.depth, self.parens = 0, 0, 0

    def error(self, message, col):
        return ExpressionError(message, text=self.text, column=col,
                               source=self.source, element=self.element)

    @property
    def tok(self):
        return self.toks[self.i]

    def accept(self, *ops):
        t = self.tok
        if t.kind == "op" and t.text in ops:
            self.i += 1
            return t
        return None

    def unexpected(self):
        t = self.tok
        if t.kind == "end":
            return self.error("unexpected end of expression", t.col)
        if t.text == ")" and not self.parens:
            return self.error("unbalanced parenthesis ')'", t.col)
        return self.error(f"unexpected token {t.text!r}", t.col)

    def checked(self, e, col):
        if e.has(sympy.zoo, sympy.nan, sympy.oo, sympy.I):     # 1/0, log(0), 0/0, sqrt(-1)
            raise self.error("not a finite real number (a division by zero, or a log, "
                             "sqrt or power outside its domain)", col)
        # Exact numbers beyond double range cost in proportion to their size.
        for p in sympy.Add.make_args(e):
            for a in (p, *p.args[:1]):      # a term and its coefficient
                if (a.is_Rational and max(abs(a.p), a.q).bit_length() > 1024) or \
                        (a.is_Float and not math.isfinite(float(a))):
                    raise self.error("number too large (beyond double range)", col)
        return e

    def guard(self, exponent, digits, col):
        if exponent > MAX_EXPONENT:
            raise self.error(f"exponent too large (limit {MAX_EXPONENT})", col)
        if exponent * digits > MAX_LOG10:
            raise self.error("power too large (beyond double range)", col)

    def check_exp(self, arg, col):
        # sympy turns exp(c*log(t)) into t**c: guard it like a power.
        for term in sympy.Add.make_args(arg):
            if term.has(sympy.log):
                c, digits = 1.0, 0.0
                for f in sympy.Mul.make_args(term):
                    if f.has(sympy.log):
                        digits += sum(_digits(g.args[0]) for g in f.atoms(sympy.log))
                    elif f.is_number:
                        c *= _abs(f)
                self.guard(c, digits, col)

    # -- grammar, one method per rule
    def parse_all(self):
        e = self.sum()
        if self.tok.kind != "end":
            raise self.unexpected()
        return e

    def sum(self):
        col, terms = self.tok.col, [self.product()]
        while (t := self.accept("+", "-")):
            p = self.product()
            terms.append(p if t.text == "+" else -p)
        return terms[0] if len(terms) == 1 else self.checked(sympy.Add(*terms), col)

    def product(self):
        col, factors = self.tok.col, [self.unary()]
        while (t := self.accept("*", "/")):
            u = self.unary()
            factors.append(u if t.text == "*" else sympy.Pow(u, -1))
        return factors[0] if len(factors) == 1 else self.checked(sympy.Mul(*factors), col)

    def unary(self):
        # Every nesting (parenthesis, call, sign, exponent) recurses through here.
        self.depth += 1
        if self.depth > MAX_DEPTH + 1:
            raise self.error(f"expression too deeply nested (limit {MAX_DEPTH})",
                             self.tok.col)
        if (t := self.accept("+", "-")):
            e = self.unary() if t.text == "+" else -self.unary()
        else:
            e = self.power()
        self.depth -= 1
        return e

    def power(self):
        base = self.atom()
        if not (t := self.accept("^", "**")):
            return base
        exponent = self.unary()
        if exponent.is_number:
            self.guard(_abs(exponent), _digits(base), t.col)
        elif base == sympy.E:
            self.check_exp(exponent, t.col)
        return self.checked(sympy.Pow(base, exponent), t.col)

    def atom(self):
        t = self.tok
        self.i += 1
        if t.kind == "num":
            if len(t.text) > MAX_DIGITS:
                raise self.error(f"number too long (limit {MAX_DIGITS} characters)", t.col)
            n = sympy.Integer(t.text) if t.text.isdigit() else sympy.Float(t.text, 17)
            return self.checked(n, t.col)
        if t.kind == "name":
            if (open_ := self.accept("(")):
                return self.call(t, open_)
            return self.resolve(t, self)
        if t.text == "(":
            self.parens += 1
            e = self.sum()
            self.close(t)
            return e
        self.i -= 1
        raise self.unexpected()

    def close(self, open_):
        if not self.accept(")"):
            if self.tok.kind == "end":
                raise self.error("unbalanced parenthesis '('", open_.col)
            raise self.unexpected()
        self.parens -= 1

    def call(self, name, open_):
        if name.text not in FUNCTIONS:
            raise self.error(f"unknown function {name.text!r}", name.col)
        fn, lo, hi = FUNCTIONS[name.text]
        self.parens += 1
        args = [self.sum()]
        while self.accept(","):
            args.append(self.sum())
        self.close(open_)
        if len(args) < lo or (hi is not None and len(args) > hi):
            want = f"{lo} or more" if hi is None else str(lo)
            raise self.error(f"function {name.text!r} takes {want} argument"
                             f"{'' if want == '1' else 's'}, got {len(args)}", name.col)
        if fn in (sympy.Min, sympy.Max):
            flat = sum(len(a.args) if isinstance(a, fn) else 1 for a in args)
            if flat > MAX_LATTICE_ARGS:
                raise self.error(f"too many operands for {name.text!r} ({flat}, "
                                 f"limit {MAX_LATTICE_ARGS})", name.col)
        if fn is sympy.exp:
            self.check_exp(args[0], name.col)
        return self.checked(fn(*args), name.col)


def _lookup(names):
    def resolve(t, parser):
        if t.text in names:
            return names[t.text]
        if t.text in _CONSTANTS:
            return _CONSTANTS[t.text]
        raise parser.error(f"unknown name {t.text!r}", t.col)
    return resolve


def parse_expression(text: str, names: Mapping[str, sympy.Basic], *,
                     source: Source | None = None, element: str | None = None) -> sympy.Expr:
    """Parse ``text`` into a sympy expression.

    Parameters
    ----------
    text : str
        The expression, e.g. ``"R0*tanh(f/f0)"``.
    names : Mapping[str, sympy.Basic]
        Each identifier the text may use, mapped to the sympy object it stands
        for. ``pi`` is always available unless ``names`` overrides it.
    source, element : optional
        Where the text came from; copied into any error.

    Returns
    -------
    sympy.Expr

    Raises
    ------
    ExpressionError
        On bad syntax, an unknown name or function, a wrong number of
        arguments, or a safety limit exceeded; ``column`` is 0-based.

    Examples
    --------
    >>> import sympy
    >>> f, f0 = sympy.symbols("f f0")
    >>> parse_expression("f/f0 - 2^3^2", {"f": f, "f0": f0})
    f/f0 - 512
    >>> parse_expression("1 + y", {"f": f})
    Traceback (most recent call last):
    ...
    bondgraph.errors.ExpressionError: unknown name 'y' in '1 + y' at column 5
    """
    return _Parser(text, _lookup(names), source, element).parse_all()


def parse_assignment(text: str, names: Mapping[str, sympy.Basic], *,
                     targets: Collection[str], source: Source | None = None,
                     element: str | None = None) -> tuple[str, sympy.Expr]:
    """Parse ``"lhs = expr"`` where ``lhs`` is one identifier from ``targets``.

    Parameters
    ----------
    text : str
        E.g. ``"e = R0*tanh(f/f0)"``.
    names, source, element
        As in `parse_expression`, for the right-hand side.
    targets : collection of str
        The allowed left-hand sides, e.g. ``{"e", "f"}``.

    Returns
    -------
    tuple of (str, sympy.Expr)
        The target and the parsed right-hand side.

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
        got = f", got {lhs.text!r}" if lhs.text else ""
        raise p.error(f"expected an assignment target{got}", lhs.col)
    if lhs.text not in targets:
        allowed = ", ".join(sorted(targets))
        raise p.error(f"cannot assign to {lhs.text!r} (allowed: {allowed})", lhs.col)
    p.i += 1
    if not p.accept("="):
        got = f", got {p.tok.text!r}" if p.tok.text else ""
        raise p.error(f"expected '=' after {lhs.text!r}{got}", p.tok.col)
    return lhs.text, p.parse_all()


def names_in(text: str) -> set[str]:
    """Return the identifiers ``text`` uses, after a full syntax check.

    Function names in call position and the built-in ``pi`` are left out
    (``pi`` always resolves), so ``names_in(t) - declared`` is what is missing.

    Raises
    ------
    ExpressionError
        As `parse_expression`, except that no name is unknown.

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
