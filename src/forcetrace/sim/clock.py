"""Workstation time: what a stopwatch next to the 1987 workstation would show."""

from __future__ import annotations

from forcetrace.hardware.interfaces import Clock


class SimClock(Clock):
    """Workstation seconds: serial latency, motion time and sensor read time add up here.

    The physics only runs while the arm moves, so this clock, not MuJoCo's ``data.time``, is the
    workstation's time.
    """

    def __init__(self) -> None:
        self._t_s = 0.0

    def now(self) -> float:
        """Workstation seconds elapsed since the workstation was opened [s]."""
        return self._t_s

    def advance(self, dt_s: float) -> None:
        """Let `dt_s` [s] (>= 0) of workstation time pass."""
        if dt_s < 0.0:
            raise ValueError(f"time only runs forward; got dt = {dt_s} s")
        self._t_s += dt_s

    def serial(self, n_bytes: int, bytes_per_s: float) -> None:
        """Let the transfer time of `n_bytes` on a serial line of `bytes_per_s` [bytes/s] pass."""
        self.advance(n_bytes / bytes_per_s)
