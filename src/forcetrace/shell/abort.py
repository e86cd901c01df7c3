"""Ctrl-X aborts the running command (paper, "Robot Motion Program").

While a command runs the terminal is in cbreak mode (no line buffering, no echo), so a single
Ctrl-X byte (0x18) can be seen at once; `AbortKey.pressed` polls stdin with ``select`` and a zero
timeout, so the tracer can call it between moves without any thread. The terminal's settings
are restored when the command ends, however it ends.

SIGINT, SIGTERM and SIGHUP during a command count as Ctrl-X (`forcetrace.terminal.interrupts`): the
command stops at the next set point, backs off and lifts; ``signal`` then tells the command loop
which one arrived (SIGTERM and SIGHUP end the session afterwards, SIGINT returns to the prompt).
"""

from __future__ import annotations

import os
import select
import sys
import termios
import tty
from typing import TextIO

from forcetrace.terminal.interrupts import Interrupts

ABORT_BYTE = b"\x18"
"""Ctrl-X."""


class AbortKey:
    """Watches a terminal for Ctrl-X while a command runs; a context manager per command.

    Args:
        stream: The terminal input (stdin). If it is not a terminal (a pipe, a file) nothing is
            watched and `pressed` is always False, so scripted input is never swallowed.
    """

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stdin
        self._saved: list | None = None
        self._pressed = False
        self._depth = 0
        self._interrupts: Interrupts | None = None
        self.signal: int | None = None
        """The signal that stopped the last command (SIGINT, SIGTERM, SIGHUP), or None."""

    @property
    def watching(self) -> bool:
        """Whether the input is a terminal that can be watched."""
        try:
            return os.isatty(self.stream.fileno())
        except (AttributeError, ValueError, OSError):
            return False

    def __enter__(self) -> AbortKey:
        """Start watching (cbreak mode); nested entries share the outermost one's watch."""
        self._depth += 1
        if self._depth > 1:
            return self
        self._pressed = False
        self.signal = None
        self._interrupts = Interrupts().__enter__()
        if self.watching:
            fd = self.stream.fileno()
            self._saved = termios.tcgetattr(fd)
            tty.setcbreak(fd, termios.TCSANOW)
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._depth = max(self._depth - 1, 0)
        if self._depth == 0:
            self.restore()

    def restore(self) -> None:
        """Put the terminal back as it was (idempotent); ends every watch."""
        self._depth = 0
        if self._interrupts is not None:
            self.signal = self._interrupts.received
            self._interrupts.__exit__(None, None, None)
            self._interrupts = None
        if self._saved is not None:
            termios.tcsetattr(self.stream.fileno(), termios.TCSADRAIN, self._saved)
            self._saved = None

    @property
    def key(self) -> str:
        """What stopped the last (or the running) command, as the user would name it: "Ctrl-X",
        "Ctrl-C" (SIGINT), "SIGTERM" or "SIGHUP"."""
        import signal

        number = self._interrupts.received if self._interrupts is not None else self.signal
        names = {int(signal.SIGINT): "Ctrl-C", int(signal.SIGTERM): "SIGTERM", int(signal.SIGHUP): "SIGHUP"}
        return "Ctrl-X" if number is None else names.get(number, f"signal {number}")

    def pressed(self) -> bool:
        """True once Ctrl-X has been typed (or SIGINT/SIGTERM/SIGHUP arrived) since the command
        started; other keys are dropped."""
        if self._interrupts is not None and self._interrupts.should_abort():
            self._pressed = True
        if self._pressed or self._saved is None:
            return self._pressed
        fd = self.stream.fileno()
        while select.select([fd], [], [], 0.0)[0]:
            data = os.read(fd, 1024)
            if not data:
                break
            if ABORT_BYTE in data:
                self._pressed = True
                break
        return self._pressed
