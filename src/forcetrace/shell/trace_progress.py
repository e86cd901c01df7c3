"""Live TRACE progress on the terminal (rich): points, perimeter so far, current force."""

from __future__ import annotations

from typing import Any

import time

from rich.console import Console
from rich.live import Live
from rich.text import Text

from forcetrace.contour import ContourPoint
from forcetrace.terminal.progress import PointTally

REFRESH_S = 0.1
"""Shortest time between two redraws [s]."""


class TraceProgress:
    """A one-line live display fed with each recorded point; a context manager.

    Attributes:
        tally: Points, perimeter [m] and newest force [oz] so far (`forcetrace.terminal.progress.PointTally`).
    """

    def __init__(self, console: Console | None = None) -> None:
        self.console = console if console is not None else Console()
        self.tally = PointTally()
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
        self.tally.add(point)
        now = time.monotonic()
        if now - self._drawn_s >= REFRESH_S:
            self._drawn_s = now
            self._live.update(self._text(), refresh=True)

    def _text(self) -> Text:
        tally = self.tally
        return Text(f"TRACE  points {tally.points:5d}  perimeter {tally.perimeter_m * 1e3:7.1f} mm  "
                    f"force {tally.force_oz:5.1f} oz  (Ctrl-X aborts)")
