"""Live TRACE progress on the terminal (rich): points, perimeter so far, current force."""

from __future__ import annotations

from typing import Any

import time

import numpy as np
from rich.console import Console
from rich.live import Live
from rich.text import Text

from forcetrace.contour import ContourPoint
from forcetrace.units import newtons_to_ozf

REFRESH_S = 0.1
"""Shortest time between two redraws [s]."""


class TraceProgress:
    """A one-line live display fed with each recorded point; a context manager.

    Attributes:
        points: Points recorded so far.
        perimeter_m: Length of the recorded polyline so far, in the xy plane [m].
        force_oz: |F_xy| of the last point [oz].
    """

    def __init__(self, console: Console | None = None) -> None:
        self.console = console if console is not None else Console()
        self.points, self.perimeter_m, self.force_oz = 0, 0.0, 0.0
        self._last_xy: np.ndarray | None = None
        self._drawn_s = 0.0
        self._live = Live(self._text(), console=self.console, auto_refresh=False, transient=False)

    def __enter__(self) -> TraceProgress:
        self._live.__enter__()
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self._live.update(self._text(), refresh=True)
        self._live.__exit__(*exc_info)
        if not self.console.is_terminal:
            self.console.print()  # a file or pipe gets the final line only, unterminated

    def on_point(self, point: ContourPoint) -> None:
        """Count a recorded point and redraw (at most every REFRESH_S)."""
        xy = np.asarray(point.p_base_m, dtype=float)[:2]
        if self._last_xy is not None:
            self.perimeter_m += float(np.linalg.norm(xy - self._last_xy))
        self._last_xy = xy
        self.points += 1
        self.force_oz = float(newtons_to_ozf(np.hypot(*np.asarray(point.f_base_n)[:2])))
        now = time.monotonic()
        if now - self._drawn_s >= REFRESH_S:
            self._drawn_s = now
            self._live.update(self._text(), refresh=True)

    def _text(self) -> Text:
        return Text(f"TRACE  points {self.points:5d}  perimeter {self.perimeter_m * 1e3:7.1f} mm  "
                    f"force {self.force_oz:5.1f} oz  (Ctrl-X aborts)")
