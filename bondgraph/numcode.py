"""Python source of numpy functions from sympy expressions (our ``lambdify``).

``sympy.lambdify`` spends most of its time substituting dummies for the
arguments and re-walking the expression; a switched model derives about
twenty functions per mode. Here every argument symbol is renamed once to a
plain identifier, common subexpressions are optionally shared (``sympy.cse``)
and sympy's ``NumPyPrinter`` prints each scalar. The result is plain source
text: it is compiled in a namespace holding numpy's names, and it is also
what the mode cache stores (so a warm run needs no sympy at all).

Examples
--------
>>> import sympy as sp
>>> x, y = sp.symbols("x.a y")
>>> src = function_source("f", (x, [y]), [x + 2 * y, sp.cos(x)])
>>> f = compile_source(src)["f"]
>>> [float(v) for v in f(0.0, [2.0])]
[4.0, 1.0]
"""
from __future__ import annotations

from .cache import compile_source

__all__ = ["function_source", "compile_source", "lambdify"]

_PRINTER_SETTINGS = {"fully_qualified_modules": False, "inline": True,
                     "allow_unknown_functions": True, "user_functions": {}}


def _leaves(args):
    for a in args:
        if isinstance(a, (list, tuple)):
            yield from _leaves(a)
        else:
            yield a


def _flatten(e, out):
    """Scalar leaves of a nested list/Matrix structure, and its shape descriptor."""
    import sympy as sp
    if isinstance(e, (list, tuple)):
        return ("list", [_flatten(v, out) for v in e])
    if isinstance(e, sp.MatrixBase):
        rows = [[_flatten(e[i, j], out) for j in range(e.cols)] for i in range(e.rows)]
        return ("matrix", rows)
    if isinstance(e, bool) or not isinstance(e, (sp.Basic, int, float)):
        raise TypeError(f"internal error: {type(e).__name__} where an expression was expected")
    out.append(e if isinstance(e, sp.Basic) else (sp.Integer(e) if isinstance(e, int)
                                                   else sp.Float(e)))
    return ("leaf", len(out) - 1)


def _render(shape, text):
    kind, body = shape
    if kind == "leaf":
        return text[body]
    if kind == "list":
        return "[" + ", ".join(_render(s, text) for s in body) + "]"
    return "array([" + ", ".join("[" + ", ".join(_render(s, text) for s in row) + "]"
                                 for row in body) + "])"


def _target(a, safe):
    if isinstance(a, (list, tuple)):
        return "[" + ", ".join(_target(b, safe) for b in a) + "]"
    return safe[a]


def function_source(name: str, args, expr, cse: bool = False) -> str:
    """Source of ``def name(*args): return expr`` in numpy.

    Parameters
    ----------
    args : sequence of symbols or (nested) lists of symbols; a list argument
        is unpacked in the function, so it takes any sequence of that length.
    expr : a sympy expression, a Matrix (returned as a numpy array) or nested
        lists of them (returned as lists).
    cse : share common subexpressions across the whole output.
    """
    import sympy as sp          # here: compiling generated code needs no sympy
    from sympy.printing.numpy import NumPyPrinter
    leaves = list(_leaves(args))
    safe = {a: f"_a{i}" for i, a in enumerate(leaves)}
    rename = {a: sp.Symbol(s) for a, s in safe.items()}
    flat: list = []
    shape = _flatten(expr, flat)
    flat = [e.xreplace(rename) for e in flat]
    # every name in the code is an argument: nothing from a model file reaches it
    stray = set().union(*(e.free_symbols for e in flat)) - set(rename.values()) if flat else set()
    if stray:
        raise ValueError(f"{name}: expression depends on {sorted(map(str, stray))}, which are "
                         "not arguments")
    lines = []
    if cse and flat:
        reps, flat = sp.cse(flat, symbols=sp.numbered_symbols("_c"), list=True)
    else:
        reps = []
    printer = NumPyPrinter(_PRINTER_SETTINGS)
    params = []
    for k, a in enumerate(args):
        if isinstance(a, (list, tuple)):
            params.append(f"_g{k}")
            lines.append(f"    {_target(a, safe)} = _g{k}")
        else:
            params.append(safe[a])
    for s, e in reps:
        lines.append(f"    {s} = {printer.doprint(e)}")
    text = [printer.doprint(e) for e in flat]
    lines.append(f"    return {_render(shape, text)}")
    return f"def {name}({', '.join(params)}):\n" + "\n".join(lines) + "\n"


def lambdify(args, expr, cse: bool = False):
    """A numpy function of ``args`` returning ``expr`` (see :func:`function_source`).

    Examples
    --------
    >>> import sympy as sp
    >>> x = sp.Symbol("x")
    >>> lambdify((x,), sp.Matrix([[x, 1]]))(2.0).tolist()
    [[2.0, 1.0]]
    """
    return compile_source(function_source("_generated", args, expr, cse))["_generated"]
