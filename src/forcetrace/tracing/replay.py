"""RETRACE: replay a stored contour's joint angles without force control (paper, section 2).

The stored joint sensor angles "truly represent the position of the contact with the object,
at that specified force", so replaying them retraces the outline whatever the parametric errors.

Without force control, but not without a force watch: every set point goes through the motion
channel (`forcetrace.channel.MotionChannel`), and with ``watched`` the channel reads the force
after every set point (on the way down, along the contour, on the way up): |F| (3-D) over the
watch's limit (a contour recorded on another part, or 4 mm inside this one) ends the replay at
once, as does a jam; the caller then backs off and lifts (`MotionChannel.stop_safely`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from forcetrace.channel import MotionChannel
from forcetrace.contour import Contour
from forcetrace.errors import ControllerLocked, ForceLimit, ForcetraceError
from forcetrace.hardware.interfaces import Clock


@dataclass(frozen=True)
class RetraceResult:
    """What a retrace did.

    Attributes:
        moves: Set points sent along the contour (one per stored point; approach and lift-off
            moves are not counted).
        sim_time_s: Workstation time from the first to the last move [s].
        completed: False when it was stopped before the end (abort, force watch, jam).
        message: Why it stopped ("" if it completed).
        f_stop_n: The force that stopped it, (3,) [N] in the base frame, or None.
    """

    moves: int
    sim_time_s: float
    completed: bool
    message: str = ""
    f_stop_n: np.ndarray | None = None


def retrace(channel: MotionChannel, clock: Clock, contour: Contour, *,
            approach_q_rad: np.ndarray | None = None, lift_q_rad: np.ndarray | None = None,
            should_abort: Callable[[], bool] | None = None, watched: bool = False,
            watch_every: int = 1, on_move: Callable[[], None] | None = None) -> RetraceResult:
    """Move the arm through the stored joint angles, in order, then optionally lift off.

    Args:
        channel: The job's motion channel (its arm behind the envelope).
        clock: Workstation time.
        contour: The recorded contour; its q_rad, shape (n, 5), in [rad] are replayed.
        approach_q_rad: Set points to go through first, untimed (e.g. short steps to above the
            first point and down, so the arm does not sweep through the object), shape (5,) or
            (k, 5), in [rad].
        lift_q_rad: Set points to go through afterwards (e.g. up and to SAFE), shape (5,) or
            (m, 5), in [rad].
        should_abort: Polled before each move; True stops the replay.
        watched: Read the force after each move (`MotionChannel.watch`, the watchdog's limit);
            over it (ForceLimit) the replay stops.
        watch_every: Along the contour, watch after every n-th point only (and the last one);
            every move of the way down and up is watched. 2 keeps the replay near half the
            trace's time (a reading costs as much as a short move) while a contour pressing
            into the part is still caught within 0.8 mm.
        on_move: Called after each set point (e.g. a progress step), or None.

    Returns:
        The result; a stopped replay leaves the arm where it stopped (unlocked if it jammed is
        NOT guaranteed: the caller stops safely).
    """
    if len(contour) == 0:
        raise ForcetraceError("the trace has no recorded points to retrace")
    abort = should_abort or (lambda: False)

    def check() -> None:
        if watched:
            channel.watch()

    def send(q: np.ndarray) -> None:
        channel.send(q)
        if on_move is not None:
            on_move()

    t0, moves, where = clock.now(), 0, "on the way down beside the first point"
    try:
        for q in _path(approach_q_rad):
            if abort():
                return RetraceResult(0, 0.0, completed=False, message="aborted on the way down")
            send(q)
            check()
        t0 = clock.now()
        for q in contour.q_rad:
            where = f"at point {moves + 1} of {len(contour)}"
            if abort():
                return RetraceResult(moves, clock.now() - t0, completed=False,
                                     message=f"aborted after {moves} of {len(contour)} points")
            send(q)
            moves += 1
            if moves % watch_every == 0 or moves == len(contour):
                check()
        t_end, where = clock.now(), "on the way up after the last point"
        for q in _path(lift_q_rad):
            send(q)
            check()
    except ForceLimit as error:
        return RetraceResult(moves, clock.now() - t0, completed=False,
                             message=f"stopped {where}: {error}",
                             f_stop_n=np.asarray(error.f_base_n, dtype=float))
    except ControllerLocked as error:
        return RetraceResult(moves, clock.now() - t0, completed=False,
                             message=f"the arm jammed {where}: its drives saturated against "
                             "something (the stored contour does not fit the part on the table?)")
    return RetraceResult(moves, t_end - t0, completed=True)


def _path(q_rad: np.ndarray | None) -> np.ndarray:
    """Set points as rows, shape (k, 5) (none for None)."""
    return np.zeros((0, 5)) if q_rad is None else np.atleast_2d(np.asarray(q_rad, dtype=float))
