"""A progress bar on stderr for long runs (``bg simulate``).

It appears only once a run has taken longer than ``delay`` seconds, only on a
terminal, and redraws at most ten times a second; :meth:`ProgressBar.close` clears it.

Examples
--------
>>> import io
>>> bar = ProgressBar(2.0, stream=io.StringIO(), delay=0.0, force=True)
>>> bar(1.0); bar.close()
>>> "50.0%" in bar.stream.getvalue()
True
"""
from __future__ import annotations

import sys
import time

__all__ = ["ProgressBar"]


class ProgressBar:
    """``bar(t)`` shows the fraction ``t / t_end`` of a run.

    Parameters
    ----------
    t_end : float
    stream : text stream, default ``sys.stderr``
    delay : float
        Seconds of silence before the bar is first drawn.
    force : bool
        Draw even when ``stream`` is not a terminal (tests).
    """

    WIDTH = 30

    def __init__(self, t_end: float, stream=None, delay: float = 1.0, force: bool = False):
        self.t_end, self.stream = float(t_end), stream if stream is not None else sys.stderr
        isatty = getattr(self.stream, "isatty", lambda: False)
        self.enabled = force or bool(isatty())
        self.start, self.delay = time.monotonic(), delay
        self.last, self.drawn = -1.0, False

    def __call__(self, t: float) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self.start < self.delay or now - self.last < 0.1:
            return
        self.last, self.drawn = now, True
        frac = min(max(t / self.t_end, 0.0), 1.0) if self.t_end > 0 else 1.0
        full = int(round(frac * self.WIDTH))
        self.stream.write(f"\r[{'#' * full}{' ' * (self.WIDTH - full)}] {100 * frac:5.1f}%  "
                          f"t = {t:.6g} s  ({now - self.start:.1f} s)")
        self.stream.flush()

    def close(self) -> None:
        """Clear the bar's line (if it was drawn)."""
        if self.drawn:
            self.stream.write("\r" + " " * (self.WIDTH + 48) + "\r")
            self.stream.flush()
            self.drawn = False
