"""``bg draw``: the bond graph as a picture, with causal strokes and power half-arrows.

Every bond is drawn from its tail to its head (the power direction) with a half-arrow at
the head, and a causal stroke at the end of the element that *receives the effort*
(``effort_to`` of :func:`bondgraph.causality.assign_causality`, the "effort into" column
of ``bg check``). Elements are labelled ``TYPE:name``; a switched junction is marked with
its switch and state in the mode drawn (``1:Q1 [switch Q off]``), a storage in derivative
causality with ``[derivative causality]``. Graphviz's ``dot`` draws the picture when it is
on ``PATH``; otherwise matplotlib does, on a networkx layout. Files are written atomically.

Examples
--------
>>> from bondgraph.model import Model
>>> m = Model("rl"); m.parameters(V=1.0, R=1.0, L=1.0)
>>> _ = m.Se("V", "V"); _ = m.junction1("j"); _ = m.R("R", "R"); _ = m.I("L", "L")
>>> m.bonds("V -> j", "j -> R", "j -> L")
>>> text = to_dot(m.spec())
>>> print("\\n".join(line for line in text.splitlines() if "->" in line))
  "V" -> "j" [id="b1", label="b1", dir="both", arrowtail="none", arrowhead="teelvee"];
  "j" -> "R" [id="b2", label="b2", dir="both", arrowtail="tee", arrowhead="lvee"];
  "j" -> "L" [id="b3", label="b3", dir="both", arrowtail="none", arrowhead="teelvee"];
"""
from __future__ import annotations

import os
import shutil
from collections.abc import Mapping

from .errors import ModelError

__all__ = ["add_parser", "cmd_draw", "draw", "to_dot"]

ENGINES = ("auto", "dot", "matplotlib")
SUFFIXES = (".svg", ".png")
DOT_TIMEOUT = 60.0


def _check_output(path, option="-o", suffixes=SUFFIXES) -> str:
    from .results import check_output
    return check_output(path, option, suffixes)


def _causality(spec, mode):
    from .causality import StorageCausality, assign_causality
    from .graph import build_graph
    names = [w.name for w in spec.switches]
    mode = dict(mode or {})
    unknown = sorted(set(mode) - set(names))
    if unknown:
        raise ModelError(f"mode names unknown switch(es) {', '.join(unknown)} (switches of "
                         f"the model: {', '.join(names) or 'none'})")
    bad = [f"{k}={v!r}" for k, v in mode.items() if v not in (True, False, "on", "off")]
    if bad:
        raise ModelError(f"mode {', '.join(bad)}: a switch is True or False ('on' or 'off')")
    full = {n: mode.get(n, True) in (True, "on") for n in names}
    c = assign_causality(build_graph(spec), full)
    deriv = {n for n, k in c.storage.items() if k is StorageCausality.DERIVATIVE}
    return c, full, deriv


def _labels(spec, full, deriv) -> dict[str, tuple[str, str, str]]:
    """``name -> (label, mark, colour)`` for every element."""
    out = {}
    for e in spec.elements:
        mark, colour = "", "black"
        if e.switch is not None:
            on = full.get(e.switch, True)
            mark, colour = f"[switch {e.switch} {'on' if on else 'off'}]", \
                ("black" if on else "#737373")
        elif e.name in deriv:
            mark, colour = "[derivative causality]", "#b22222"
        out[e.name] = (f"{e.type}:{e.name}", mark, colour)
    return out


def _mode_text(full) -> str:
    return ", ".join(f"{k} {'on' if v else 'off'}" for k, v in full.items())


def _q(text) -> str:
    return '"' + str(text).replace("\\", "\\\\").replace('"', '\\"') + '"'


def to_dot(spec, mode: Mapping[str, bool] | None = None) -> str:
    """The DOT text of the bond graph of ``spec`` in switch ``mode`` (default all on).

    Each bond is one edge ``"tail" -> "head"`` with ``id`` and ``label`` its name and
    ``dir="both"``: the half-arrow is ``lvee`` in ``arrowhead``; the causal stroke is a
    ``tee`` in ``arrowhead`` (the head receives the effort) or ``arrowtail`` (the tail does).

    Parameters
    ----------
    spec : ModelSpec
    mode : mapping of switch name to bool, optional
        Missing switches are on, as in ``bg check``.

    Returns
    -------
    str

    Raises
    ------
    ModelError
        For an invalid model, a causality conflict, or a mode naming an unknown switch.
    """
    c, full, deriv = _causality(spec, mode)
    title = spec.name + (f" (mode {_mode_text(full)})" if full else "")
    lines = [f"digraph {_q(spec.name)} {{",
             (f'  graph [rankdir="LR", label={_q(title)}, labelloc="t", '
              'fontname="Helvetica", nodesep="0.35", ranksep="0.7"];'),
             ('  node [shape="plaintext", fontname="Helvetica", fontsize="12", '
              'margin="0.03,0.02", height="0.2"];'),
             ('  edge [fontname="Helvetica", fontsize="8", fontcolor="gray35", '
              'arrowsize="1.1", penwidth="1.1"];')]
    for name, (label, mark, colour) in _labels(spec, full, deriv).items():
        text = f"{label} {mark}" if mark else label
        lines.append(f"  {_q(name)} [label={_q(text)}, fontcolor={_q(colour)}];")
    for b in spec.bonds:
        stroke_at_head = c.effort_to[b.name] == b.head
        head = "teelvee" if stroke_at_head else "lvee"
        tail = "none" if stroke_at_head else "tee"
        lines.append(f"  {_q(b.tail)} -> {_q(b.head)} [id={_q(b.name)}, label={_q(b.name)}, "
                     f'dir="both", arrowtail={_q(tail)}, arrowhead={_q(head)}];')
    lines.append("}")
    return "\n".join(lines) + "\n"


def _run_dot(exe, text, fmt) -> bytes:
    import subprocess
    try:
        done = subprocess.run([exe, f"-T{fmt}"], input=text.encode(), capture_output=True,
                              timeout=DOT_TIMEOUT, check=False)
    except (OSError, subprocess.SubprocessError) as exc:
        raise RuntimeError(f"{exe}: {exc}") from None
    if done.returncode != 0 or not done.stdout:
        msg = done.stderr.decode(errors="replace").strip().splitlines()
        raise RuntimeError(f"{exe} exited with status {done.returncode}"
                           + (f": {msg[-1]}" if msg else ""))
    return done.stdout


def _geometry(spec, mode=None) -> dict:
    """The matplotlib picture's geometry: node positions and, per bond, its drawn ends, its
    half-arrow barb and its causal stroke (two points each), in data units."""
    import networkx as nx
    import numpy as np
    c, full, deriv = _causality(spec, mode)
    labels = _labels(spec, full, deriv)
    g = nx.Graph()
    g.add_nodes_from(e.name for e in spec.elements)
    g.add_edges_from((b.tail, b.head) for b in spec.bonds)
    pos, x_next = {}, 0.0
    for part in sorted(nx.connected_components(g), key=lambda c: min(map(list(g).index, c))):
        sub = g.subgraph(part)
        try:
            lay = nx.kamada_kawai_layout(sub) if len(sub) > 1 else {n: np.zeros(2) for n in sub}
        except Exception:  # noqa: BLE001 - any layout failure: the seeded spring layout
            lay = nx.spring_layout(sub, seed=7)
        lengths = [np.hypot(*(lay[a] - lay[b])) for a, b in sub.edges]
        scale = 1.6 / max(float(np.median(lengths)) if lengths else 1.0, 1e-9)
        xy = np.array(list(lay.values()), dtype=float)
        for n, p in lay.items():       # components side by side, 1.6 units apart
            pos[n] = (np.asarray(p) - xy.min(axis=0)) * scale + np.array([x_next, 0.0])
        x_next += float(np.ptp(xy[:, 0])) * scale + 1.6
    char, line = 0.075, 0.14           # label glyph width and line height, data units
    box = {}
    for name, (label, mark, _) in labels.items():
        box[name] = (0.5 * char * max(len(label), len(mark)) + 0.06,
                  0.5 * line * (2 if mark else 1) + 0.06)
    pairs: dict[tuple, list] = {}
    for b in spec.bonds:
        pairs.setdefault(tuple(sorted((b.tail, b.head))), []).append(b.name)
    bonds = {}
    for b in spec.bonds:
        pair = tuple(sorted((b.tail, b.head)))
        p, q = np.asarray(pos[b.tail]), np.asarray(pos[b.head])
        d = q - p
        length = float(np.hypot(*d)) or 1.0
        u = d / length
        n = np.array([-u[1], u[0]])
        side = n if b.tail == pair[0] else -n      # the same side for both directions
        k, m = pairs[pair].index(b.name), len(pairs[pair])
        off = 0.2 * (k - (m - 1) / 2) * side       # parallel bonds spread symmetrically
        a, z = (min(box[e][0] / max(abs(u[0]), 1e-9), box[e][1] / max(abs(u[1]), 1e-9))
                for e in (b.tail, b.head))        # to the edge of each label's box
        if a + z > 0.8 * length:
            a, z = a * 0.8 * length / (a + z), z * 0.8 * length / (a + z)
        start, end = p + a * u + off, q - z * u + off
        barb = (end, end - 0.16 * u + 0.08 * n)
        at = end if c.effort_to[b.name] == b.head else start
        bonds[b.name] = {"start": start, "end": end, "barb": barb,
                         "stroke": (at - 0.09 * n, at + 0.09 * n),
                         "label_at": (start + end) / 2 + (0.1 if m == 1 else 0.0) * side,
                         "receiver": c.effort_to[b.name]}
    return {"pos": pos, "bonds": bonds, "labels": labels, "mode": full}


def _draw_matplotlib(spec, mode, fmt, fh) -> None:
    from matplotlib.figure import Figure
    geo = _geometry(spec, mode)
    xs, ys = zip(*geo["pos"].values(), strict=True)
    x0, x1, y0, y1 = min(xs) - 1.0, max(xs) + 1.0, min(ys) - 0.6, max(ys) + 0.6
    k = 1.0                                    # inches per data unit (label sizes above)
    fig = Figure(figsize=(min(max((x1 - x0) * k, 4), 40), min(max((y1 - y0) * k, 3), 40)))
    ax = fig.add_axes((0, 0, 1, 1))
    for name, g in geo["bonds"].items():
        (sx, sy), (ex, ey) = g["start"], g["end"]
        ax.plot([sx, ex], [sy, ey], color="black", lw=1.1, gid=f"bond-{name}")
        ax.plot(*zip(*g["barb"], strict=True), color="black", lw=1.1, gid=f"halfarrow-{name}")
        ax.plot(*zip(*g["stroke"], strict=True), color="black", lw=1.8, gid=f"stroke-{name}")
        ax.text(*g["label_at"], name, fontsize=6, color="gray", ha="center", va="center",
                bbox={"boxstyle": "square,pad=0.05", "fc": "white", "ec": "none"})
    for name, (label, mark, colour) in geo["labels"].items():
        x, y = geo["pos"][name]
        ax.text(x, y, f"{label}\n{mark}" if mark else label, fontsize=8, color=colour,
                ha="center", va="center", gid=f"element-{name}")
    title = spec.name + (f" (mode {_mode_text(geo['mode'])})" if geo["mode"] else "")
    ax.text(0.5, 0.99, title, transform=ax.transAxes, ha="center", va="top", fontsize=9)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_axis_off()
    fig.savefig(fh, format=fmt, dpi=120)


def _draw(spec, path, mode=None, engine="auto") -> tuple[str, str | None]:
    """:func:`draw`, and why dot was not used when it fell back (or None)."""
    from .results import write_atomic
    if engine not in ENGINES:
        raise ModelError(f"--engine {engine!r}: expected one of {', '.join(ENGINES)}")
    fmt = _check_output(path)
    exe = shutil.which("dot") if engine != "matplotlib" else None
    note = None
    if engine == "dot" and exe is None:
        raise ModelError("--engine dot: Graphviz's 'dot' is not on PATH")
    text = to_dot(spec, mode)          # validates the model and the mode before anything
    if exe is not None:
        try:
            data = _run_dot(exe, text, fmt)
        except RuntimeError as exc:
            if engine == "dot":
                raise ModelError(f"--engine dot: {exc}") from None
            note = f"dot failed ({exc}); drew with matplotlib"
        else:
            write_atomic(path, lambda fh: fh.write(data))
            return "dot", None
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise ModelError("drawing needs Graphviz's 'dot' on PATH or matplotlib installed"
                         + (f" ({note})" if note else "")) from None
    write_atomic(path, lambda fh: _draw_matplotlib(spec, mode, fmt, fh))
    return "matplotlib", note


def draw(spec, path, *, mode: Mapping[str, bool] | None = None, engine: str = "auto") -> str:
    """Draw the bond graph of ``spec`` to ``path`` (``.svg`` or ``.png``), atomically.

    Parameters
    ----------
    spec : ModelSpec
    path : str or os.PathLike
        The output; its folder must exist. A failed draw leaves an existing file as it was
        and no temporary file behind.
    mode : mapping of switch name to bool, optional
        The mode whose causality is drawn (missing switches are on).
    engine : {"auto", "dot", "matplotlib"}
        ``auto`` uses Graphviz's ``dot`` when it is on ``PATH`` and works, else matplotlib.

    Returns
    -------
    str
        The engine used, ``"dot"`` or ``"matplotlib"``.

    Raises
    ------
    ModelError
        A bad suffix or missing folder (before drawing), an invalid model or mode, or
        ``engine="dot"`` when dot is missing or fails.

    Examples
    --------
    >>> import os, tempfile
    >>> from bondgraph.model import Model
    >>> m = Model("rc"); m.parameters(V=1.0, R=1.0, C=1.0)
    >>> _ = m.Se("V", "V"); _ = m.junction1("j"); _ = m.R("R", "R"); _ = m.C("C", "C")
    >>> m.bonds("V -> j", "j -> R", "j -> C")
    >>> out = os.path.join(tempfile.mkdtemp(), "rc.svg")
    >>> draw(m.spec(), out) in ("dot", "matplotlib"), os.path.getsize(out) > 0
    (True, True)
    """
    return _draw(spec, os.fspath(path), mode, engine)[0]


def add_parser(sub):
    """Add the ``draw`` subcommand to the argparse subparsers ``sub``; returns its parser."""
    import argparse
    d = sub.add_parser(
        "draw", help="draw the bond graph: causal strokes, half-arrows, names, types",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Draw the bond graph with Graphviz's dot (when on PATH) or matplotlib.\n"
                    "Each bond has its half-arrow at the head (power flows tail -> head)\n"
                    "and its causal stroke at the element that receives the effort.",
        epilog="example:\n  bgsim draw models/pwm_braking.yaml -o braking.svg --mode Q=off")
    d.add_argument("model")
    d.add_argument("-o", "--out", required=True, metavar="FILE.svg|FILE.png")
    d.add_argument("--mode", action="append", metavar="SWITCH=on|off",
                   help="switched models: the mode whose causality is drawn (default: all on)")
    d.add_argument("--engine", choices=ENGINES, default="auto",
                   help="auto (default): dot when on PATH, else matplotlib")
    return d


def cmd_draw(args, out) -> int:
    """``bg draw``: one line on ``out``; a fallback from dot is a warning on stderr."""
    import sys

    from .cli import _load, _parse_mode
    _check_output(args.out)
    spec = _load(args.model)
    mode = _parse_mode(args.mode, spec)
    engine, note = _draw(spec, args.out, mode, args.engine)
    if note:
        print(f"bg draw: warning: {note}", file=sys.stderr)
    full = {w.name: mode.get(w.name, True) for w in spec.switches}
    what = f", mode {_mode_text(full)}" if full else ""
    out.write(f"drew '{spec.name}' ({len(spec.elements)} elements, {len(spec.bonds)} bonds"
              f"{what}) to {args.out} with {engine}\n")
    return 0
