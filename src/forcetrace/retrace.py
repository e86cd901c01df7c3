"""RETRACE: replay a stored contour's joint angles without force control (paper, section 2).

The stored joint sensor angles "truly represent the position of the contact with the object,
at that specified force", so replaying them retraces the outline whatever the parametric errors.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from forcetrace.contour import Contour
from forcetrace.errors import ForcetraceError
from forcetrace.hardware.interfaces import Arm, Clock


@dataclass(frozen=True)
class RetraceResult:
    """What a retrace did.

    Attributes:
        moves: Set points sent along the contour (one per stored point; approach and lift-off
            moves are not counted).
        sim_time_s: Workstation time from the first to the last move [s].
        completed: False when it was aborted before the last point.
    """

    moves: int
    sim_time_s: float
    completed: bool


def retrace(arm: Arm, clock: Clock, contour: Contour, *, approach_q_rad: np.ndarray | None = None,
            lift_q_rad: np.ndarray | None = None, should_abort: Callable[[], bool] | None = None) -> RetraceResult:
    """Move the arm through the stored joint angles, in order, then optionally lift off.

    Args:
        arm: The arm.
        clock: Workstation time.
        contour: The recorded contour; its q_rad, shape (n, 5), in [rad] are replayed.
        approach_q_rad: Set points to go through first, untimed (e.g. short steps to above the
            first point and down, so the arm does not sweep through the object), shape (5,) or
            (k, 5), in [rad].
        lift_q_rad: Set points to go through afterwards (e.g. up and to SAFE), shape (5,) or
            (m, 5), in [rad].
        should_abort: Polled before each move; True stops the replay.
    """
    if len(contour) == 0:
        raise ForcetraceError("the trace has no recorded points to retrace")
    abort = should_abort or (lambda: False)
    for q in _path(approach_q_rad):
        arm.move(q)
    t0, moves = clock.now(), 0
    for q in contour.q_rad:
        if abort():
            return RetraceResult(moves, clock.now() - t0, completed=False)
        arm.move(q)
        moves += 1
    t_end = clock.now()
    for q in _path(lift_q_rad):
        arm.move(q)
    return RetraceResult(moves, t_end - t0, completed=True)


def _path(q_rad: np.ndarray | None) -> np.ndarray:
    """Set points as rows, shape (k, 5) (none for None)."""
    return np.zeros((0, 5)) if q_rad is None else np.atleast_2d(np.asarray(q_rad, dtype=float))
