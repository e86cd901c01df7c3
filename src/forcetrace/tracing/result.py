"""What a trace produced (`TraceResult`) and the exception that ends one early (`TraceStopped`)."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from forcetrace.contour import Contour, TraceStatus
from forcetrace.errors import ForcetraceError


@dataclass
class TraceResult:
    """What a trace produced.

    Attributes:
        contour: The contour whose figures are reported: the points as recorded, or the
            algorithm's finished points (the improved algorithm's compensated probe centres,
            with the recorded joint angles), and the final status.
        events: Counts of contact, loss, recovery, unrecovered_loss, band_correction, jam.
        moves: Set points sent to the arm.
        max_force_n: Largest |F_xy| of any reading during the trace [N].
        message: Why the trace ended, one line.
        sim_time_s: Workstation time from start to end [s].
        readings: Force readings taken after first contact.
        readings_in_band: How many of those were inside the band (eq 71): how well the force
            is held move by move, before band corrections (a stiff probe chatters, eqs 76-77).
        chatter_flips: Flips of the force across the band (`forcetrace.tracing.chatter`).
        stopped_safely: The trace ended early (not closed: a fault, a safety limit, a jam, an
            abort, a failure) and the arm was parked: unlocked, backed off the object and lifted
            (`forcetrace.arm.parking`). False for a closed trace, and for one whose park failed.
        recorded: The points exactly as recorded, when the algorithm's finisher replaced their
            Cartesian positions in ``contour`` (None: ``contour`` is as recorded).
        extras: The algorithm's own figures for the JSON summary (strict JSON values).
        stiffness_n_per_m: The effective stiffness of arm and probe along the contact normal
            the trace measured [N/m] (`forcetrace.tracing.stiffness`), or None.
        stiffness_is_bound: True if that is only the first contact's lower bound.
    """

    contour: Contour
    events: Counter[str] = field(default_factory=Counter)
    moves: int = 0
    max_force_n: float = 0.0
    message: str = ""
    sim_time_s: float = 0.0
    readings: int = 0
    readings_in_band: int = 0
    chatter_flips: int = 0
    stopped_safely: bool = False
    recorded: Contour | None = None
    extras: dict[str, Any] = field(default_factory=dict)
    stiffness_n_per_m: float | None = None
    stiffness_is_bound: bool = False

    @property
    def as_recorded(self) -> Contour:
        """The points as recorded (``recorded`` if the finisher revised them, else ``contour``)."""
        return self.recorded if self.recorded is not None else self.contour


class TraceStopped(ForcetraceError):
    """Ends a trace early: carries the final status and the one-line reason."""

    def __init__(self, status: TraceStatus, message: str) -> None:
        super().__init__(message)
        self.status = status
