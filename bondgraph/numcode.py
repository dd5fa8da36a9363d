"""Python source of numpy functions from sympy expressions (our ``lambdify``).

``sympy.lambdify`` spends most of its time substituting dummies for the
arguments and re-walking the expression; a switched model derives about
twenty functions per mode. Here every argument symbol is renamed once to a
plain identifier, common subexpressions are optionally shared (``sympy.cse``)
and sympy's ``NumPyPrinter`` prints each scalar. The result is plain source
text: it is compiled in a namespace holding numpy's names, and it is also
what the mode cache stores (so a warm run needs no sympy at all). A node that
prints as a call of one of our :data:`HELPERS` (a law inverted by Newton's
method, :class:`bondgraph.equations.InverseLaw`) brings the helper's source
with it, in front of the function.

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

# Helpers that generated code may call, by name: a sympy node whose printed form calls one
# lists it in its class attribute ``_numcode_helpers`` (see
# :class:`bondgraph.equations.InverseLaw`), and :func:`function_source` puts its source in
# front of the function. Plain numpy code: names come from the namespace that
# :func:`compile_source` provides (numpy's), nothing from a model file.
HELPERS = {"inverse_law": '''
_bg_inverse_failed = []


def _bg_inverse_law(g, dg, y, k):
    """x with g(x) = y, g monotone (a law with no real closed-form inverse), at every
    element of y: a bracket grown geometrically (x4) from 0 on both sides, started from the
    Newton step at 0, then Newton steps on the analytic slope dg kept inside the bracket
    (bisection when a step leaves it or does not halve the last one), to 1e-13 relative, at
    most 100 steps. NaN, and (k, y) appended to _bg_inverse_failed, where y is finite but no
    bracket is found, the bracket has a root on both sides of 0, the slope at the root has
    the wrong sign, or the steps do not converge: the law is not invertible there."""
    with errstate(all="ignore"):
        if getattr(y, "ndim", 0) == 0:
            y = float64(y)
            f0 = g(float64(0.0)) - y
            if getattr(f0, "ndim", 0) == 0:       # one value: plain scalar arithmetic
                x = _bg_inverse_scalar(g, dg, y, float64(f0))
                if x != x and y - y == 0.0 and len(_bg_inverse_failed) < 64:
                    _bg_inverse_failed.append((k, float(y)))
                return x
        yy = asarray(y, dtype=float)
        g0 = g(float64(0.0))
        if yy.size <= 32 and getattr(g0, "ndim", 0) == 0:  # few values: one at a time
            x = array([_bg_inverse_scalar(g, dg, v, g0 - v) for v in yy.flat],
                      dtype=float).reshape(yy.shape)
        else:
            f0 = asarray(g(zeros(yy.shape)) - yy, dtype=float)
            yy = broadcast_to(yy, f0.shape)
            x = _bg_inverse_vector(g, dg, yy, f0)
        failed = isnan(x) & isfinite(yy)
        if failed.any() and len(_bg_inverse_failed) < 64:
            _bg_inverse_failed.append((k, float(yy[failed].flat[0])))
        return x


def _bg_abs(v):
    return v if v >= 0.0 else -v


def _bg_inverse_scalar(g, dg, y, f0):
    if f0 == 0.0:
        return float64(0.0)
    if not (f0 - f0 == 0.0 and y - y == 0.0):     # not finite
        return float64(nan)
    d0 = dg(float64(0.0))
    h = _bg_abs(1.5 * f0 / d0) if (d0 != 0.0 and d0 - d0 == 0.0) else float64(1.0)
    if not (h > 0.0 and h - h == 0.0):
        h = float64(1.0)
    pos = f0 > 0.0
    while True:
        fp, fm = g(h) - y, g(-h) - y
        right = (fp <= 0.0) if pos else (fp >= 0.0)
        left = (fm <= 0.0) if pos else (fm >= 0.0)
        if right and left:
            return float64(nan)                   # a root on both sides: not monotone
        if right:
            lo, hi, flo, fhi = float64(0.0), h, f0, fp
            break
        if left:
            lo, hi, flo, fhi = -h, float64(0.0), fm, f0
            break
        h = h * 4.0
        if not h - h == 0.0:
            return float64(nan)                   # no real solution found
    if fhi == 0.0 or flo == 0.0:
        return hi if fhi == 0.0 else lo
    orient = 1.0 if fhi > flo else -1.0           # sign of the slope over the bracket
    xl, xh = (lo, hi) if flo < 0.0 else (hi, lo)  # g(xl) - y < 0 < g(xh) - y
    fl, fh = (flo, fhi) if flo < 0.0 else (fhi, flo)
    x, fx = (lo, flo) if _bg_abs(flo) < _bg_abs(fhi) else (hi, fhi)
    dx = dxold = _bg_abs(hi - lo)
    d = dg(x)
    for _ in range(100):
        step = fx / d
        xn = x - step
        if _bg_abs(step) <= 1e-13 * _bg_abs(x):      # converged (also: xn == x)
            return xn if d * orient >= 0.0 else float64(nan)
        if (xn - xl) * (xn - xh) < 0.0 and _bg_abs(2.0 * fx) <= _bg_abs(dxold * d):
            dxold, dx = dx, _bg_abs(step)
        else:                                     # bisection
            dxold = dx
            xn = _bg_split(xl, xh, fl, fh)
            dx = _bg_abs(xn - xl)
            if _bg_abs(xh - xn) > dx:
                dx = _bg_abs(xh - xn)
        if dx <= 1e-13 * _bg_abs(xn) or xn == x:
            return xn if d * orient >= 0.0 else float64(nan)
        x = xn
        fx = g(x) - y
        if fx == 0.0:
            return x
        if fx < 0.0:
            xl, fl = x, fx
        elif fx > 0.0:
            xh, fh = x, fx
        else:
            return float64(nan)                   # g is not defined here
        d = dg(x)
    return float64(nan)


def _bg_split(a, b, fa, fb):
    """The bisection point of the bracket (a, b) (g - y = fa, fb there): the midpoint, or,
    when the bracket spans more than three decades on one side of 0, the geometric mean;
    an end at 0 counts as 1e-3 of the other when g - y is more than 1e3 times larger at the
    other (a root near 0 on the scale of the bracket, as for a power law at a small
    argument, or an exponential law whose bracket grew to 1e16): a few steps, not fifty."""
    a_, b_ = _bg_abs(a), _bg_abs(b)
    lo, hi, far, near = (b_, a_, fa, fb) if a_ > b_ else (a_, b_, fb, fa)
    if a * b >= 0.0 and hi > 1e3 * lo and (lo > 0.0 or
                                           not _bg_abs(far) <= 1e3 * _bg_abs(near)):
        s = 1.0 if a + b > 0.0 else -1.0
        return s * (sqrt(lo * hi) if lo > 0.0 else 1e-3 * hi)
    return 0.5 * (a + b)


def _bg_split_v(a, b, fa, fb):
    lo, hi = minimum(abs(a), abs(b)), maximum(abs(a), abs(b))
    first = abs(a) > abs(b)
    far, near = where(first, fa, fb), where(first, fb, fa)
    wide = (a * b >= 0.0) & (hi > 1e3 * lo) & ((lo > 0.0) | ~(abs(far) <= 1e3 * abs(near)))
    s = where(a + b > 0.0, 1.0, -1.0)
    return where(wide, s * where(lo > 0.0, sqrt(lo * hi), 1e-3 * hi), 0.5 * (a + b))


def _bg_inverse_vector(g, dg, y, f0):
    shape = f0.shape
    full_ = lambda v: array(broadcast_to(v, shape), dtype=float)   # noqa: E731
    f0 = full_(f0)
    zero = zeros(shape)
    bad = ~(isfinite(f0) & isfinite(y))
    out = where(f0 == 0.0, 0.0, nan)
    todo = (f0 != 0.0) & ~bad
    d0 = full_(dg(zero))
    h = where((d0 != 0.0) & isfinite(d0), abs(1.5 * f0 / where(d0 == 0.0, 1.0, d0)), 1.0)
    h = where((h > 0.0) & isfinite(h), h, 1.0)
    lo, hi, flo, fhi = zero.copy(), zero.copy(), f0.copy(), f0.copy()
    pos = f0 > 0.0
    while todo.any():
        fp, fm = full_(g(h) - y), full_(g(-h) - y)
        right = where(pos, fp <= 0.0, fp >= 0.0) & todo
        left = where(pos, fm <= 0.0, fm >= 0.0) & todo
        bad |= right & left
        r, l_ = right & ~left, left & ~right
        hi = where(r, h, hi)
        fhi = where(r, fp, fhi)
        lo = where(l_, -h, lo)
        flo = where(l_, fm, flo)
        todo &= ~(right | left)
        h = where(todo, h * 4.0, h)
        lost = todo & ~isfinite(h)
        bad |= lost
        todo &= ~lost
    act = ~bad & (f0 != 0.0)
    out = where(act & (fhi == 0.0), hi, where(act & (flo == 0.0), lo, out))
    act &= (fhi != 0.0) & (flo != 0.0)
    orient = where(fhi > flo, 1.0, -1.0)
    neg = flo < 0.0
    xl, xh = where(neg, lo, hi), where(neg, hi, lo)
    fl, fh = where(neg, flo, fhi), where(neg, fhi, flo)
    first = abs(flo) < abs(fhi)
    x, fx = where(first, lo, hi), where(first, flo, fhi)
    dx = abs(hi - lo)
    dxold = dx.copy()
    d = full_(dg(x))
    for _ in range(100):
        if not act.any():
            break
        step = fx / where(d == 0.0, nan, d)
        xn = x - step
        tiny = abs(step) <= 1e-13 * abs(x)           # converged (also: xn == x)
        newton = tiny | (((xn - xl) * (xn - xh) < 0.0) & (abs(2.0 * fx) <= abs(dxold * d)))
        dxold = dx
        split = _bg_split_v(xl, xh, fl, fh)
        dx = where(newton, abs(step), maximum(abs(split - xl), abs(xh - split)))
        xn = where(newton, xn, split)
        conv = act & (tiny | (dx <= 1e-13 * abs(xn)) | (xn == x))
        out = where(conv, where(d * orient >= 0.0, xn, nan), out)
        act &= ~conv
        x = where(act, xn, x)
        fx = full_(g(x) - y)
        hit = act & (fx == 0.0)
        out = where(hit, x, out)
        act &= ~hit
        act &= ~isnan(fx)                         # g not defined here: NaN
        below, above = act & (fx < 0.0), act & (fx > 0.0)
        xl, fl = where(below, x, xl), where(below, fx, fl)
        xh, fh = where(above, x, xh), where(above, fx, fh)
        d = full_(dg(x))
    return where(act, nan, out)
'''}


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
    helpers, bound = _helpers(flat)
    if cse and flat:
        # a law's own variable (bound in its inverse, see InverseLaw) never leaves it
        reps, flat = sp.cse(flat, symbols=sp.numbered_symbols("_c"), list=True,
                            ignore=tuple(bound))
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
    head = "".join(HELPERS[h] + "\n\n" for h in helpers)
    return head + f"def {name}({', '.join(params)}):\n" + "\n".join(lines) + "\n"


def _helpers(flat):
    """The helpers the expressions' nodes call (``_numcode_helpers``), and the variables
    those nodes bind (``_numcode_bound``)."""
    import sympy as sp
    helpers, bound = {}, set()
    for e in flat:
        for f in e.atoms(sp.Function):
            for h in getattr(type(f), "_numcode_helpers", ()):
                helpers[h] = None
            bound |= set(getattr(f, "_numcode_bound", ()))
    return list(helpers), bound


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
