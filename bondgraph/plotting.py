"""Time plots of a run: one panel per signal, switching edges drawn as they are.

A result sampled with ``samples="events"`` has two samples at each event (``res.side``
-1 before, +1 after); the line runs through the samples in order, so an event is a
vertical segment at its time, never a slope smoothed across it. When a run has fewer than
:data:`MAX_EVENT_LINES` events, each one is also marked by a faint vertical line in every
panel. matplotlib is imported only when a plot is made, and without pyplot (no global
backend is set: the figure is rendered by Agg, or the SVG/PDF writers).

Examples
--------
>>> import os, tempfile
>>> from bondgraph.model import Model
>>> from bondgraph.simulation import simulate
>>> m = Model("rl"); m.parameters(V=1.0, R=1.0, L=1.0)
>>> _ = m.Se("V", "V"); _ = m.R("R", "R"); _ = m.I("L", "L"); _ = m.junction1("j")
>>> m.bonds("V -> j", "j -> R", "j -> L")
>>> res = simulate(m.spec(), 1.0, samples=51)
>>> out = os.path.join(tempfile.mkdtemp(), "rl.png")
>>> plot_result(res, out, units={"L.f": "A"})      # default: the storages' L.f
>>> open(out, "rb").read(8) == b"\\x89PNG\\r\\n\\x1a\\n"
True
"""
from __future__ import annotations

import difflib
import os
from collections.abc import Mapping, Sequence

import numpy as np

from .errors import ModelError

__all__ = ["MAX_EVENT_LINES", "default_signals", "plot_result"]

MAX_EVENT_LINES = 200
SUFFIXES = (".png", ".svg", ".pdf")


def default_signals(res) -> list[str]:
    """The co-energy variables of the storages that are in ``res``: ``<I>.f``, ``<C>.e``,
    in model order (from the states ``p_<I>``, ``q_<C>`` when the model is not at hand)."""
    spec = getattr(getattr(res, "run", None), "spec", None)
    if spec is not None:
        names = [f"{e.name}.{'f' if e.type == 'I' else 'e'}" for e in spec.elements
                 if e.type in ("I", "C")]
    else:
        names = [f"{n[2:]}.{'f' if n[0] == 'p' else 'e'}" for n in res.signals
                 if n[:2] in ("p_", "q_")]
    return [n for n in names if n in res.signals]


def _chosen(res, signals) -> list[str]:
    if isinstance(signals, str):
        signals = [s.strip() for s in signals.split(",") if s.strip()]
    storages = default_signals(res)
    names = storages if signals is None else list(signals)
    known = storages + sorted(set(res.signals) - set(storages))
    if not names:
        what = "no storage signal in the result" if signals is None else "no signal given"
        raise ModelError(f"nothing to plot: {what}; known: {_some(known)}")
    for n in names:
        if n not in res.signals:
            close = [k for k in known if k.lower() == str(n).lower()] or \
                difflib.get_close_matches(str(n), known, n=3)
            hint = f" (did you mean {', '.join(map(repr, close))}?)" if close else ""
            raise ModelError(f"no signal '{n}' to plot{hint}; known: {_some(known)}")
    return names


def _some(names, k=12) -> str:
    if not names:
        return "none"
    more = f", ... ({len(names)} in all)" if len(names) > k else ""
    return ", ".join(names[:k]) + more


def _ylabel(name, units) -> str:
    unit = (units or {}).get(name)
    return f"{name} [{unit}]" if unit else name


def _figure(res, names: Sequence[str], units: Mapping[str, str] | None = None):
    """The figure (a bare :class:`matplotlib.figure.Figure`): one panel per signal; each
    signal's line has ``gid`` ``signal-<name>``, the event marks are one collection per
    panel with ``gid`` ``events``."""
    from matplotlib.figure import Figure
    t = np.asarray(res.t, dtype=float)
    if t.size == 0:
        raise ModelError("nothing to plot: the result has no samples")
    fig = Figure(figsize=(8.0, 1.0 + 1.7 * len(names)), layout="constrained")
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    events = np.unique(np.asarray(res.t_events, dtype=float))
    for ax, name in zip(axes, names, strict=True):
        ax.plot(t, np.asarray(res[name], dtype=float), lw=1.0, color="C0",
                gid=f"signal-{name}")
        if 0 < events.size < MAX_EVENT_LINES:
            ax.vlines(events, 0.0, 1.0, transform=ax.get_xaxis_transform(), colors="0.55",
                      alpha=0.35, lw=0.6, zorder=0, gid="events")
        ax.set_ylabel(_ylabel(name, units))
        ax.grid(True, lw=0.3, alpha=0.5)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(t[0], t[-1])
    spec = getattr(getattr(res, "run", None), "spec", None)
    if spec is not None:
        axes[0].set_title(spec.name, fontsize=10)
    return fig


def plot_result(res, path, signals: Sequence[str] | str | None = None,
                units: Mapping[str, str] | None = None) -> None:
    """Plot signals of ``res`` against time, one panel per signal, to ``path``, atomically.

    Parameters
    ----------
    res : SimResult
    path : str or os.PathLike
        ``.png``, ``.svg`` or ``.pdf``; its folder must exist. A failed plot leaves an
        existing file as it was and no temporary file behind.
    signals : sequence of str, or a comma-separated str, optional
        Default: the storages' co-energy variables (``<I>.f``, ``<C>.e``) in the result.
    units : mapping of signal name to unit, optional
        A panel's y label is ``name [unit]``, or ``name`` when no unit is given.

    Raises
    ------
    ModelError
        A bad suffix or a missing folder, or an unknown signal (the message lists some of
        those available).
    """
    from .draw import _check_output
    from .results import write_atomic
    path = os.fspath(path)
    fmt = _check_output(path, option="--plot", suffixes=SUFFIXES)
    names = _chosen(res, signals)
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise ModelError("--plot needs matplotlib (pip install matplotlib)") from None
    fig = _figure(res, names, units)
    write_atomic(path, lambda fh: fig.savefig(fh, format=fmt, dpi=120))
