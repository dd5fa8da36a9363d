"""Dimensions of expressions, read with the grammar of :mod:`bondgraph.expr`.

The same tokens and precedence as :mod:`bondgraph.expr` (a test checks the token pattern
and the function names are the same), but the parser builds dimensions, not sympy
objects, so checking units never imports sympy. A dimension may depend on unknowns
(parameters without a unit, bonds not yet solved): a :class:`_Form`.

Examples
--------
>>> from bondgraph.units.dimension import _A, _V
>>> forms = {"R": _known(_V / _A), "i": _known(_A), "V": _known(_V)}
>>> needs = []      # the sum needs its terms in one unit
>>> node = _Dims("R*i + 2*V", forms.get, lambda a, b, msg: needs.append((a, b))).parse()
>>> node.form.const, [(a.const, b.const) for a, b in needs]
(Dimension('V'), [(Dimension('V'), Dimension('V'))])
>>> (_unknown("param", "k") * _known(_S)).coef
{'param:k': 1}
"""
from __future__ import annotations

import math
import operator
import re
from fractions import Fraction

from .dimension import _S, _W, DIMENSIONLESS, _frac


class _Form:
    """A dimension that may depend on unknowns: ``const * prod(unknown ** coef)``."""

    __slots__ = ("coef", "const")

    def __init__(self, coef=None, const=DIMENSIONLESS):
        self.coef, self.const = coef or {}, const

    def __mul__(self, other):
        coef = dict(self.coef)
        for k, v in other.coef.items():
            coef[k] = coef.get(k, 0) + v
        return _Form({k: v for k, v in coef.items() if v}, self.const * other.const)

    def __pow__(self, n):
        n = _frac(n)
        return _Form({k: v * n for k, v in self.coef.items() if n}, self.const ** n)

    def __truediv__(self, other):
        return self * other ** -1


def _known(dim):
    """A form without unknowns."""
    return _Form(const=dim)


def _unknown(kind, name):
    """A form that is one unknown, e.g. ``_unknown("param", "k")``."""
    return _Form({f"{kind}:{name}": 1})


_ONE, _TIME, _POWER = _known(DIMENSIONLESS), _known(_S), _known(_W)
# the grammar of bondgraph.expr (a test checks the pattern is the same)
_TOKEN = re.compile(r"""
    (?P<ws>\s+)
  | (?P<num>(?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?)
  | (?P<name>[A-Za-z_][A-Za-z_0-9]*)
  | (?P<op>\*\*|[-+*/^(),=])
  | (?P<bad>.)
""", re.VERBOSE | re.ASCII | re.DOTALL)
_DIMENSIONLESS_FNS = {"sin", "cos", "tan", "asin", "acos", "atan", "exp", "log", "tanh"}
_FUNCTIONS = _DIMENSIONLESS_FNS | {"atan2", "sqrt", "abs", "min", "max", "sign"}


class _Syntax(Exception):
    pass


class _Node:
    """A parsed sub-expression: its form, its value when it is a number, its span."""

    __slots__ = ("form", "const", "start", "end")

    def __init__(self, form, const, start, end):
        self.form, self.const, self.start, self.end = form, const, start, end


def _num(fn, *args):
    try:
        v = fn(*args)
        return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None
    except (ArithmeticError, ValueError, TypeError):
        return None


class _Dims:
    """Recursive descent over expr.py's grammar, computing dimensions; ``resolve(name)``
    gives a name's form, ``need(a, b, message)`` records that two forms must agree."""

    def __init__(self, text, resolve, need):
        self.text, self.resolve, self.need, self.depth = text, resolve, need, 0
        self.toks = [(m.lastgroup, m.group(), m.start()) for m in _TOKEN.finditer(text)
                     if m.lastgroup != "ws"]
        if len(text) > 10_000 or any(k == "bad" for k, _, _ in self.toks) or not self.toks:
            raise _Syntax(text)
        self.toks.append(("end", "", len(text)))
        self.i = 0

    def peek(self, *ops):
        k, t, _ = self.toks[self.i]
        return k == "op" and t in ops

    def take(self):
        self.i += 1
        return self.toks[self.i - 1]

    def span(self, node):
        return self.text[node.start:node.end].strip()

    def parse(self):
        node = self.sum()
        if self.toks[self.i][0] != "end":
            raise _Syntax(self.text)
        return node

    def sum(self):
        terms, signs = [self.product()], [1]
        while self.peek("+", "-"):
            signs.append(1 if self.take()[1] == "+" else -1)
            terms.append(self.product())
        if len(terms) == 1:
            return terms[0]
        ref = next((t for t in terms if t.const != 0.0), terms[0])
        for t in terms:
            if t is not ref and t.const != 0.0:
                self.need(t.form, ref.form, lambda a, b, t=t: (
                    f"'{self.span(t)}' in {a} and '{self.span(ref)}' in {b} are added in "
                    f"'{self.text[terms[0].start:terms[-1].end].strip()}'; a sum needs one "
                    "unit"))
        consts = [t.const for t in terms]
        const = None if None in consts else sum(s * c for s, c in zip(signs, consts))
        return _Node(ref.form, const, terms[0].start, terms[-1].end)

    def product(self):
        node = self.unary()
        while self.peek("*", "/"):
            op = operator.truediv if self.take()[1] == "/" else operator.mul
            rhs = self.unary()
            const = None if node.const is None or rhs.const is None else \
                _num(op, node.const, rhs.const)
            node = _Node(op(node.form, rhs.form), const, node.start, rhs.end)
        return node

    def unary(self):
        self.depth += 1
        if self.depth > 200:
            raise _Syntax(self.text)
        if self.peek("+", "-"):
            start, neg = self.toks[self.i][2], self.take()[1] == "-"
            inner = self.unary()
            node = _Node(inner.form, None if inner.const is None else
                         (-inner.const if neg else inner.const), start, inner.end)
        else:
            node = self.power()
        self.depth -= 1
        return node

    def power(self):
        base = self.atom()
        if not self.peek("^", "**"):
            return base
        self.take()
        exp = self.unary()
        end = exp.end
        if exp.const is not None and abs(exp.const) <= 1000:
            n = Fraction(exp.const).limit_denominator(1000)
            if abs(float(n) - exp.const) < 1e-9:
                const = None if base.const is None else _num(pow, base.const, exp.const)
                return _Node(base.form ** n, const, base.start, end)
        for part, what in ((base, "base"), (exp, "exponent")):
            self.need(part.form, _ONE, lambda a, b, part=part, what=what: (
                f"the {what} '{self.span(part)}' of '{self.text[base.start:end].strip()}' "
                f"is in {a}; a power with a variable exponent needs a dimensionless {what}"))
        return _Node(_ONE, None, base.start, end)

    def atom(self):
        kind, text, col = self.take()
        if kind == "num":
            return _Node(_ONE, float(text), col, col + len(text))
        if kind == "name":
            if self.peek("("):
                return self.call(text, col)
            form = self.resolve(text)
            if form is None:            # pi, unless a parameter is called so
                return _Node(_ONE, math.pi, col, col + len(text))
            return _Node(form, None, col, col + len(text))
        if kind == "op" and text == "(":
            node = self.sum()
            if not self.peek(")"):
                raise _Syntax(self.text)
            self.take()
            return _Node(node.form, node.const, col, self.toks[self.i - 1][2] + 1)
        raise _Syntax(self.text)

    def call(self, fn, col):
        self.take()
        args = [self.sum()]
        while self.peek(","):
            self.take()
            args.append(self.sum())
        if not self.peek(")") or fn not in _FUNCTIONS:
            raise _Syntax(self.text)
        end = self.take()[2] + 1
        a = args[0]
        if fn in _DIMENSIONLESS_FNS:
            self.need(a.form, _ONE, lambda d, _: (
                f"{fn}() needs a dimensionless argument, but '{self.span(a)}' is in {d}"))
            const = None if a.const is None else _num(getattr(math, fn), a.const)
            return _Node(_ONE, const, col, end)
        if fn == "sqrt":
            return _Node(a.form ** Fraction(1, 2), None if a.const is None else
                         _num(math.sqrt, a.const), col, end)
        if fn == "sign":
            return _Node(_ONE, None, col, end)
        for b in args[1:]:
            self.need(b.form, a.form, lambda d1, d2, b=b: (
                f"the arguments '{self.span(b)}' in {d1} and '{self.span(a)}' in {d2} of "
                f"{fn}() need one unit"))
        return _Node(_ONE if fn == "atan2" else a.form, None, col, end)
