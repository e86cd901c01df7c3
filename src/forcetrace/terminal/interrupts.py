"""SIGINT, SIGTERM and SIGHUP during a motion command: stop at the next set point, never mid-air
and never pressed into the part.

    with Interrupts() as interrupts:
        outcome = trace_and_store(..., should_abort=interrupts.should_abort)
    if interrupts.received:
        ...  # the trace ended aborted, backed off and lifted; print the JSON line, exit 1

Inside the block the three signals only set a flag that the motion polls (the tracer's
``should_abort``, the retrace's, the shell's); the command then backs off, lifts, records the
trace as aborted, prints what it prints, and exits non-zero. A third signal of the same run
gives up waiting and raises KeyboardInterrupt (the arm may then be left where it is).
Outside the main thread (where Python cannot take signals) the block does nothing.
"""

from __future__ import annotations

import signal
import sys
import threading
from types import FrameType
from typing import Any

SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP")
                if hasattr(signal, name))
"""The signals turned into a request to stop."""

GIVE_UP_AFTER = 3
"""Signals after which the stop is forced (KeyboardInterrupt)."""


class Interrupts:
    """Context manager turning SIGINT/SIGTERM/SIGHUP into a polled stop request.

    Attributes:
        received: The first signal's number, or None.
        count: Signals received so far.
    """

    def __init__(self) -> None:
        self.received: int | None = None
        self.count = 0
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> Interrupts:
        if threading.current_thread() is threading.main_thread():
            self._previous = {number: signal.signal(number, self._handle) for number in SIGNALS}
        return self

    def __exit__(self, *exc_info: object) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        self._previous = {}

    def should_abort(self) -> bool:
        """True once a signal has arrived (poll it between set points)."""
        return self.received is not None

    @property
    def name(self) -> str:
        """The first signal's name (SIGINT, ...), or "" if none."""
        return signal.Signals(self.received).name if self.received is not None else ""

    def _handle(self, number: int, frame: FrameType | None) -> None:
        self.count += 1
        if self.received is None:
            self.received = number
            print(f"forcetrace: {signal.Signals(number).name} received: stopping at the next set "
                  "point, backing off and lifting", file=sys.stderr, flush=True)
        elif self.count >= GIVE_UP_AFTER:
            raise KeyboardInterrupt
