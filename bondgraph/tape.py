"""Straight-line programs ("tapes") from generated mode functions, for compiled engines.

A mode's ``rhs``, ``jac``, guards and ``observed`` are generated as plain numpy source
(:mod:`bondgraph.numcode`): assignments of arithmetic on named scalars, then one return of
a number, a list or a (nested) ``array``. :func:`tape_of` turns such a function into a
tape: rows ``(op, dst, a, b)`` over a register file, plus a table of constants. The
solvers run it with a compiled interpreter (:mod:`solvers._nl_kernel`), so a compiled engine
evaluates any model's equations without calling Python and without compiling code per
model.

The source is parsed with :mod:`ast` (it is our own generated code, never model text) and
only a small grammar is accepted: names, numbers, ``+ - * / **``, unary minus and the
functions in :data:`FUNCTIONS`. Anything else raises :class:`TapeError`; the engine that
wanted the tape is then not used for that mode.

Register layout: ``0`` is ``t``, then the state ``x`` (``n``), the inputs ``u`` (``nu``)
and the parameters ``p`` (``np``); temporaries follow (``Tape.n_regs`` in all).

Examples
--------
>>> src = '''
... def f(_a0, _g1, _g2, _g3):
...     [_a1, _a2] = _g1
...     [] = _g2
...     [_a3] = _g3
...     _c0 = _a1**2
...     return array([[_c0 + _a3*sin(_a0)], [-_a2/2]])
... '''
>>> tp = tape_of(src, "f", n=2, nu=0, np_=1)
>>> tp.n_out, tp.code.shape[1]
(2, 4)
>>> tape_eval_py(tp, 0.0, [3.0, 4.0], [], [5.0])
[9.0, -2.0]
"""
from __future__ import annotations

import ast
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Tape", "TapeError", "tape_of", "tape_eval_py", "OPS", "FUNCTIONS"]

# op codes (solvers._nl_kernel interprets them; keep the two in step)
OPS = {"const": 0, "add": 1, "sub": 2, "mul": 3, "div": 4, "pow": 5, "neg": 6,
       "sqrt": 7, "sin": 8, "cos": 9, "tan": 10, "exp": 11, "log": 12, "abs": 13,
       "powi": 14, "out": 15, "asin": 16, "acos": 17, "atan": 18, "sinh": 19,
       "cosh": 20, "tanh": 21, "atan2": 22, "copy": 23}
FUNCTIONS = {"sqrt": "sqrt", "sin": "sin", "cos": "cos", "tan": "tan", "exp": "exp",
             "log": "log", "abs": "abs", "absolute": "abs", "arcsin": "asin",
             "arccos": "acos", "arctan": "atan", "sinh": "sinh", "cosh": "cosh",
             "tanh": "tanh", "arctan2": "atan2", "asin": "asin", "acos": "acos",
             "atan": "atan", "atan2": "atan2"}
_BINARY = {ast.Add: "add", ast.Sub: "sub", ast.Mult: "mul", ast.Div: "div"}
_FOLD = {"add": lambda a, b: a + b, "sub": lambda a, b: a - b, "mul": lambda a, b: a * b,
         "div": lambda a, b: a / b}
MAX_POWI = 8


class TapeError(ValueError):
    """A generated function uses something the tape grammar does not have."""


@dataclass(frozen=True)
class Tape:
    """A straight-line program: ``code`` rows ``(op, dst, a, b)``, ``consts``, the size of
    the register file and the number of outputs."""

    code: np.ndarray
    consts: np.ndarray
    n_regs: int
    n_out: int


class _Builder:
    def __init__(self, n_in):
        self.rows, self.consts, self.next = [], [], n_in
        self.const_reg: dict = {}

    def reg(self):
        r = self.next
        self.next += 1
        return r

    def const(self, v):
        v = float(v)
        key = repr(v)
        if key not in self.const_reg:
            r = self.reg()
            self.consts.append(v)
            self.rows.append((OPS["const"], r, len(self.consts) - 1, 0))
            self.const_reg[key] = r
        return self.const_reg[key]

    def op(self, name, a, b=0):
        r = self.reg()
        self.rows.append((OPS[name], r, a, b))
        return r


def _number(node):
    """The value of a constant subexpression (numbers and arithmetic on them), or None."""
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
            and not isinstance(node.value, bool):
        return float(node.value)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _number(node.operand)
        return None if v is None else (-v if isinstance(node.op, ast.USub) else v)
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        a, b = _number(node.left), _number(node.right)
        if a is None or b is None or (isinstance(node.op, ast.Div) and b == 0.0):
            return None
        return _FOLD[_BINARY[type(node.op)]](a, b)
    return None


class _Compiler:
    def __init__(self, builder, names):
        self.b, self.names = builder, names

    def expr(self, node) -> int:
        """The register of ``node``'s value."""
        v, r = self._value(node)
        return self.b.const(v) if r is None else r

    def _value(self, node):
        """``(constant, None)`` for a constant subexpression (folded bottom-up, once per
        node), else ``(None, register)``."""
        b = self.b
        if isinstance(node, ast.Constant):
            v = _number(node)
            if v is None:
                raise TapeError(f"unsupported constant {node.value!r}")
            return v, None
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            v, r = self._value(node.operand)
            neg = isinstance(node.op, ast.USub)
            if r is None:
                return (-v if neg else v), None
            return None, (b.op("neg", r) if neg else r)
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            (va, ra), (vb, rb) = self._value(node.left), self._value(node.right)
            name = _BINARY[type(node.op)]
            if ra is None and rb is None and not (name == "div" and vb == 0.0):
                return _FOLD[name](va, vb), None
            return None, b.op(name, b.const(va) if ra is None else ra,
                              b.const(vb) if rb is None else rb)
        return None, self._register(node)

    def _register(self, node) -> int:
        b = self.b
        if isinstance(node, ast.Name):
            if node.id not in self.names:
                raise TapeError(f"unknown name {node.id!r}")
            return self.names[node.id]
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            base = self.expr(node.left)
            k = _number(node.right)
            if k is not None and k == int(k) and abs(k) <= MAX_POWI:
                return b.op("powi", base, int(k))
            if k == 0.5:
                return b.op("sqrt", base)
            if k == -0.5:
                return b.op("div", b.const(1.0), b.op("sqrt", base))
            return b.op("pow", base, self.expr(node.right))
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and not node.keywords:
            fn = FUNCTIONS.get(node.func.id)
            if fn is None:
                raise TapeError(f"function {node.func.id!r} is not in the tape grammar")
            args = [self.expr(a) for a in node.args]
            if fn == "atan2":
                if len(args) != 2:
                    raise TapeError("arctan2 takes two arguments")
                return b.op("atan2", args[0], args[1])
            if len(args) != 1:
                raise TapeError(f"{node.func.id} takes one argument")
            return b.op(fn, args[0])
        raise TapeError(f"unsupported expression {ast.dump(node)[:80]}")

    def outputs(self, node) -> list[int]:
        """The registers of a return value, flattened row by row."""
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
                node.func.id in ("array", "asarray") and len(node.args) == 1:
            return self.outputs(node.args[0])
        if isinstance(node, (ast.List, ast.Tuple)):
            out = []
            for e in node.elts:
                out.extend(self.outputs(e))
            return out
        return [self.expr(node)]


_PARSED: dict = {}


def _function(source, name):
    tree = _PARSED.get(source)
    if tree is None:
        if len(_PARSED) > 64:
            _PARSED.clear()
        tree = _PARSED[source] = ast.parse(source)
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name == name:
            return node
    raise TapeError(f"no function {name!r} in the source")


def tape_of(source: str, name: str, *, n: int, nu: int, np_: int) -> Tape:
    """The tape of the generated function ``name(t, x, u, p)`` (or ``name(x, u, p)``) in
    ``source``.

    Parameters
    ----------
    source : str
        Generated source holding the function (other functions may be there too).
    name : str
    n, nu, np_ : int
        Sizes of ``x``, ``u`` and ``p``.

    Raises
    ------
    TapeError
        When the function uses anything outside the tape grammar.
    """
    fn = _function(source, name)
    args = [a.arg for a in fn.args.args]
    if len(args) == 3:                  # (x, u, p): the stored energy
        args = ["_bg_no_time"] + args
    if len(args) != 4:
        raise TapeError(f"{name} does not take (t, x, u, p)")
    sizes = (1, n, nu, np_)
    starts = (0, 1, 1 + n, 1 + n + nu)
    names = {args[0]: 0}
    b = _Builder(1 + n + nu + np_)
    comp = _Compiler(b, names)
    outs = None
    for st in fn.body:
        if isinstance(st, ast.Assign) and len(st.targets) == 1:
            tgt = st.targets[0]
            if isinstance(tgt, (ast.List, ast.Tuple)):      # unpacking an argument
                if not (isinstance(st.value, ast.Name) and st.value.id in args[1:]):
                    raise TapeError("unpacking of something other than an argument")
                k = args.index(st.value.id)
                if len(tgt.elts) != sizes[k]:
                    raise TapeError(f"{st.value.id} unpacked into {len(tgt.elts)} names, "
                                    f"expected {sizes[k]}")
                for i, e in enumerate(tgt.elts):
                    if not isinstance(e, ast.Name):
                        raise TapeError("unpacking into something other than names")
                    names[e.id] = starts[k] + i
                continue
            if isinstance(tgt, ast.Name):
                names[tgt.id] = comp.expr(st.value)
                continue
        if isinstance(st, ast.Return) and st.value is not None:
            outs = comp.outputs(st.value)
            break
        if isinstance(st, ast.Expr) and isinstance(st.value, ast.Constant):
            continue                                          # a docstring
        raise TapeError(f"unsupported statement at line {getattr(st, 'lineno', '?')}")
    if outs is None:
        raise TapeError(f"{name} returns nothing")
    for k, r in enumerate(outs):
        b.rows.append((OPS["out"], k, r, 0))
    code = np.array(b.rows, dtype=np.int64).reshape(-1, 4)
    return Tape(code, np.array(b.consts, dtype=float), b.next, len(outs))


_PY = {OPS["sqrt"]: math.sqrt, OPS["sin"]: math.sin, OPS["cos"]: math.cos,
       OPS["tan"]: math.tan, OPS["exp"]: math.exp, OPS["log"]: math.log, OPS["abs"]: abs,
       OPS["asin"]: math.asin, OPS["acos"]: math.acos, OPS["atan"]: math.atan,
       OPS["sinh"]: math.sinh, OPS["cosh"]: math.cosh, OPS["tanh"]: math.tanh}


def tape_eval_py(tape: Tape, t, x, u, p) -> list[float]:
    """Run a tape in plain Python (a reference for the compiled interpreter, and tests)."""
    R = [0.0] * tape.n_regs
    vals = [float(t), *map(float, x), *map(float, u), *map(float, p)]
    R[:len(vals)] = vals
    out = [0.0] * tape.n_out
    for op, d, a, b in tape.code.tolist():
        if op == OPS["const"]:
            R[d] = float(tape.consts[a])
        elif op == OPS["add"]:
            R[d] = R[a] + R[b]
        elif op == OPS["sub"]:
            R[d] = R[a] - R[b]
        elif op == OPS["mul"]:
            R[d] = R[a] * R[b]
        elif op == OPS["div"]:
            R[d] = R[a] / R[b]
        elif op == OPS["pow"]:
            R[d] = R[a] ** R[b]
        elif op == OPS["powi"]:
            R[d] = R[a] ** b
        elif op == OPS["neg"]:
            R[d] = -R[a]
        elif op == OPS["atan2"]:
            R[d] = math.atan2(R[a], R[b])
        elif op == OPS["out"]:
            out[d] = R[a]
        else:
            R[d] = _PY[op](R[a])
    return out


def compiled_mode(source: str, *, n: int, u, p, guard_affine, signals, balance=()):
    """A mode's tapes for the compiled segments (:class:`solvers.nonlinear.CompiledMode`).

    Parameters
    ----------
    source : str
        The mode's generated source (``rhs``, ``jac``, ``guard<k>``, ``observed``).
    n : int
        Dynamic states.
    u, p : array_like
        The run's inputs (constant) and parameters.
    guard_affine : sequence of bool
        Per guard of the mode: affine (evaluated from ``c, d``) or not (taped).
    signals : sequence of (str, int)
        The statistics' signals: ``("x", i)`` a full-state entry, ``("obs", j)`` an
        observed output.
    balance : sequence of float
        Per energy integral, +1 (energy supplied) or -1 (dissipated): with the stored
        energy's tape, each step's own ledger is checked.

    Raises
    ------
    TapeError
        When a function needed is outside the tape grammar.
    """
    from solvers.nonlinear import CompiledMode

    nu, np_ = len(u), len(p)
    names = ["rhs", "jac", "energy"] + [f"guard{k}" for k, aff in enumerate(guard_affine)
                                          if not aff]
    want_obs = any(kind == "obs" for kind, _ in signals)
    if want_obs:
        names.append("observed")
    tapes = [tape_of(source, name, n=n, nu=nu, np_=np_) for name in names]
    codes, consts, starts = [], [], [0]
    for tp in tapes:
        c = tp.code.copy()
        c[c[:, 0] == OPS["const"], 2] += sum(x.size for x in consts)
        codes.append(c)
        consts.append(tp.consts)
        starts.append(starts[-1] + c.shape[0])
    R = np.zeros(max(tp.n_regs for tp in tapes))
    R[1 + n:1 + n + nu] = np.asarray(u, float)
    R[1 + n + nu:1 + n + nu + np_] = np.asarray(p, float)
    gt, k = [], 3
    for aff in guard_affine:
        gt.append(-1 if aff else k)
        k += 0 if aff else 1
    return CompiledMode(
        np.ascontiguousarray(np.vstack(codes), dtype=np.int64), np.concatenate(consts),
        np.array(starts, dtype=np.int64), R, np.array(gt, dtype=np.int64),
        obs_tape=len(tapes) - 1 if want_obs else -1,
        obs_size=tapes[-1].n_out if want_obs else 0,
        sig_src=np.array([0 if kind == "x" else 1 for kind, _ in signals], dtype=np.int64),
        sig_idx=np.array([i for _, i in signals], dtype=np.int64),
        n=n, N=tapes[0].n_out, energy_tape=2,
        balance=np.asarray(balance, dtype=float).reshape(-1))
