"""Live progress of long work, on a terminal only: one line on stderr, redrawn in place.

Every long command (trace, retrace, calibrate, video writing, the benchmark scripts) feeds one
of these from the hooks it already has (``on_point`` of the tracer, a move counter of a replay,
a frame counter of a video) and shows, for a trace: points recorded, perimeter so far [mm], the
newest contact force [oz] and the elapsed workstation time [s]. Nothing at all is written when
stderr is not a terminal (a pipe, a file, a test), or with ``quiet=True`` (``--quiet``), so the
scripted outputs stay exactly what they were.

Example::

    with TraceProgress("trace star", quiet=args.quiet) as progress:
        run_trace(..., on_point=progress.on_point)
"""

from __future__ import annotations

import argparse
import os
import queue
import sys
import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import Any, Self

import numpy as np

from forcetrace.contour import ContourPoint
from forcetrace.units import newtons_to_ozf

MIN_REDRAW_S = 0.1
"""Shortest wall time between two redraws of the line [s] (the last state is always drawn)."""


def add_quiet_option(parser: argparse.ArgumentParser) -> None:
    """Add --quiet: no progress line on the terminal."""
    parser.add_argument("--quiet", action="store_true",
                        help="no live progress on the terminal (stderr); it is never shown when "
                        "stderr is not a terminal")


_FORCE_TERMINAL_VARIABLES = ("FORCE_COLOR", "TTY_COMPATIBLE", "TTY_INTERACTIVE")
"""Environment variables with which rich treats a stream that is not a tty as a terminal."""


def _stderr_may_be_a_terminal() -> bool:
    """False when rich would not draw on stderr: not a tty (or closed, None, no ``isatty``, as
    rich also takes them), and none of the variables set."""
    if any(os.environ.get(name) for name in _FORCE_TERMINAL_VARIABLES):
        return True
    isatty = getattr(sys.stderr, "isatty", None)
    try:
        return bool(isatty is not None and isatty())
    except ValueError:  # a closed file
        return False


class Progress:
    """One line of progress on stderr (a context manager; shows nothing unless stderr is a tty).

    Args:
        label: What is running, e.g. "trace star"; the line starts with it.
        quiet: Show nothing even on a terminal.
        console: The rich Console to draw on (default: stderr); for tests.
        min_redraw_s: Shortest wall time between redraws [s].
    """

    def __init__(self, label: str, *, quiet: bool = False, console=None,
                 min_redraw_s: float = MIN_REDRAW_S):
        self.label = label
        self.console = console
        if console is None and not quiet and _stderr_may_be_a_terminal():
            from rich.console import Console  # only then: rich takes 50 ms to import

            self.console = Console(stderr=True)
        self.enabled = not quiet and self.console is not None and self.console.is_terminal
        self.min_redraw_s = float(min_redraw_s)
        self.redraws = 0
        self._live: Any = None
        self._last_draw = -np.inf
        self._text = ""

    def __enter__(self) -> Self:
        if self.enabled:
            from rich.live import Live

            self._live = Live(console=self.console, auto_refresh=False, transient=False,
                              redirect_stdout=False, redirect_stderr=False)
            self._live.__enter__()
            self.show("starting", now=True)
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def show(self, text: str, *, now: bool = False) -> None:
        """Set the line to ``label: text``; redrawn if MIN_REDRAW_S has passed (or `now`)."""
        self._text = text
        if self._live is None:
            return
        wall = time.monotonic()
        if now or wall - self._last_draw >= self.min_redraw_s:
            self._draw()
            self._last_draw = wall

    def close(self) -> None:
        """Draw the last state and leave the line on the terminal (safe to call twice)."""
        if self._live is not None:
            live, self._live = self._live, None
            self._draw(live)
            live.__exit__(None, None, None)

    def _draw(self, live: Any = None) -> None:
        from rich.text import Text

        (live or self._live).update(Text(f"{self.label}: {self._text}", overflow="ellipsis",
                                         no_wrap=True), refresh=True)
        self.redraws += 1


class PointTally:
    """What a growing contour has come to: points, recorded polyline length, newest force.

    Attributes:
        points: Points recorded so far.
        perimeter_m: Length of the recorded polyline in the xy plane [m].
        force_oz: |F_xy| of the newest point [oz].
    """

    def __init__(self) -> None:
        self.points = 0
        self.perimeter_m = 0.0
        self.force_oz = 0.0
        self._last_xy: np.ndarray | None = None

    def add(self, point: ContourPoint) -> None:
        """Count one recorded point (position [m] and force [N] in the base frame)."""
        xy = np.asarray(point.p_base_m, dtype=float)[:2]
        if self._last_xy is not None:
            self.perimeter_m += float(np.linalg.norm(xy - self._last_xy))
        self._last_xy = xy
        self.points += 1
        self.force_oz = float(newtons_to_ozf(float(np.hypot(*np.asarray(point.f_base_n, dtype=float)[:2]))))


class TraceProgress(Progress):
    """Progress of a trace, fed with each recorded point (`on_point`, the tracer's hook).

    Shows ``N points  P mm  F oz  t s``: points so far, the recorded polyline's length [mm], the
    newest point's |F_xy| [oz] and its workstation time [s].
    """

    def __init__(self, label: str, **options):
        super().__init__(label, **options)
        self.tally = PointTally()

    def on_point(self, point: ContourPoint) -> None:
        """Count a recorded point and show the new state."""
        tally = self.tally
        tally.add(point)
        self.show(f"{tally.points} points  {tally.perimeter_m * 1e3:.1f} mm  {tally.force_oz:.1f} oz  "
                  f"workstation {float(point.t_s):.1f} s")


class CountProgress(Progress):
    """Progress of work with a known count (moves of a replay, frames of a video).

    Args:
        label: What is running.
        total: How many steps there are.
        unit: What a step is called ("moves", "frames").
    """

    def __init__(self, label: str, *, total: int, unit: str, **options):
        super().__init__(label, **options)
        self.total, self.unit, self.done = int(total), unit, 0

    def step(self, *, t_s: float | None = None) -> None:
        """One more step done; `t_s` is the workstation time [s] if there is one."""
        self.done += 1
        clock = "" if t_s is None else f"  workstation {t_s:.1f} s"
        self.show(f"{self.done}/{self.total} {self.unit}{clock}", now=self.done == self.total)


def mapped(pool, function, jobs: list, *, label: str, quiet: bool = False) -> list:
    """``list(pool.map(function, jobs))`` with a CountProgress of the runs finished (in order).

    Args:
        pool: An executor (e.g. `concurrent.futures.ProcessPoolExecutor`).
        function: Run on each job (in the pool's workers).
        jobs: The jobs.
        label: What the progress line calls the work, e.g. "trace suite".
        quiet: No progress line.
    """
    rows = []
    with CountProgress(label, total=len(jobs), unit="runs", quiet=quiet) as progress:
        for row in pool.map(function, jobs):
            rows.append(row)
            progress.step()
    return rows


LINE_QUEUE_CAPACITY = 4096
"""Lines a `LineWriter` holds for a slow reader before it drops new ones."""


class LineWriter:
    """Lines written by a thread of their own, so that a reader who stalls (``trace --progress |
    less``) never holds up the caller (the arm): `put` never blocks; while LINE_QUEUE_CAPACITY
    lines wait, new ones are dropped and counted. A context manager: the thread starts on
    entry; on exit the lines still queued are written (the caller's work is done by then) and
    the thread ends, so a line written after the block comes after all of them.

    Args:
        write: Writes one line (e.g. `forcetrace.commands.common.StdoutWatch.write`); called
            on the writer thread only.
        capacity: Lines held before new ones are dropped.

    Attributes:
        dropped: Lines dropped because the reader fell behind.
    """

    _END = object()

    def __init__(self, write: Callable[[str], None], *, capacity: int = LINE_QUEUE_CAPACITY) -> None:
        self._write = write
        self._queue: queue.Queue[object] = queue.Queue(maxsize=int(capacity))
        self._thread: threading.Thread | None = None
        self.dropped = 0

    def __enter__(self) -> Self:
        self._thread = threading.Thread(target=self._run, name="forcetrace-lines", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def put(self, line: str) -> None:
        """Queue one line; never blocks (dropped, and counted, if the queue is full)."""
        try:
            self._queue.put_nowait(line)
        except queue.Full:
            self.dropped += 1

    def close(self) -> None:
        """Write what is queued and end the thread (safe to call twice)."""
        thread, self._thread = self._thread, None
        if thread is not None:
            self._queue.put(self._END)
            thread.join()

    def _run(self) -> None:
        while (line := self._queue.get()) is not self._END:
            self._write(str(line))
