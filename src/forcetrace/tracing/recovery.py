"""What a trace does when something goes wrong: lock-ups, jams, the force watchdog, contact the
loss recovery could not regain, and the safe stop that parks the arm.

`Recovery` is a component given the trace's `TraceIO`; every motion it makes goes through the
io's (and so the algorithm's) kinematics, so a recovery to the "last good point" lands where a
calibrated algorithm commanded it, and the park backs off from where the algorithm measures
the probe to be.
"""

from __future__ import annotations

from typing import NoReturn

import numpy as np

from forcetrace.arm.parking import park_path, touching
from forcetrace.contour import TraceStatus
from forcetrace.errors import ControllerLocked, ForcetraceError
from forcetrace.tracing.io import TraceIO
from forcetrace.tracing.result import TraceStopped
from forcetrace.units import ozf_to_newtons

OZ_N = float(ozf_to_newtons(1.0))
"""One ounce of force [N] (messages are in the paper's unit)."""


class DescentBlocked(ForcetraceError):
    """The probe met something on its way down to the start (the start is on the part)."""


class Recovery:
    """Lock-up, jam, watchdog, re-approach and park for one trace (see module doc).

    Attributes:
        io: The trace's moves and reads.
        reapproaches: Re-approaches made so far (at most config.max_reapproaches).
        descending: True while the probe goes down to the start: a lock-up with a force on the
            probe then means it came down on the part (`DescentBlocked`), not a fault.
    """

    def __init__(self, io: TraceIO) -> None:
        self.io = io
        self.reapproaches = 0
        self.descending = False

    @classmethod
    def attach(cls, io: TraceIO) -> Recovery:
        """A Recovery that handles io's lock-ups and watchdog trips."""
        recovery = cls(io)
        io.handler = recovery
        return recovery

    # -- lock-ups ---------------------------------------------------------------------------

    def recover_from_lockup(self, error: ControllerLocked) -> None:
        """Reset; a jam (the full force risen past contact: `MotionChannel.unlock`) ends the
        trace, a plain lock-up is counted; during the descent to the start a force on the probe
        means it came down on the part (`DescentBlocked`)."""
        io = self.io
        jam, f = io.channel.unlock(io.f_last, config=io.config, monitor=io.monitor)
        f_now = 0.0 if f is None else float(np.linalg.norm(f))
        if self.descending and f_now > io.config.f_contact_min_n:  # the drives stalled on it: a jam
            io.result.max_force_n = max(io.result.max_force_n, f_now)
            io.event("jam", f"{error} (|F| = {f_now / OZ_N:.1f} oz on the way down to the start)")
            self.recover_from_jam()  # back up to the last set point it reached
            raise DescentBlocked(f"the probe came down on something ({error})")
        io.result.max_force_n = max(io.result.max_force_n, f_now)  # a jam reports its force
        if jam:
            io.event("jam", f"{error} (|F| = {f_now / OZ_N:.1f} oz after the reset)")
            self.recover_from_jam()
            raise TraceStopped(TraceStatus.FAILED, f"controller locked up (jam): {error}") from error
        io.event("fault:lockup", f"controller stopped answering ({error}); reset, back to the "
                 "last good set point, sent again")
        self.recover_from_jam()

    def recover_from_jam(self) -> None:
        """Reset the locked controller and go back to the last set point it reached, commanded
        by the algorithm's kinematics.

        The paper's controller needed a person here; this leaves the arm unlocked and off the
        object. If even that fails, the arm is left reset where it stalled.
        """
        io = self.io
        io.channel.reset()
        if io.p_last_good is not None:
            try:
                io.channel.send(io.kinematics.command(io.p_last_good))
                io.result.moves += 1
            except ControllerLocked:
                io.channel.reset()

    # -- the force watchdog and re-approaches -----------------------------------------------

    def watchdog(self, f_base_n: np.ndarray) -> np.ndarray:
        """|F_xy| over the watchdog limit: back off along -F, then re-approach or stop safely.

        A sudden rise (the object was bumped into the probe: slip) is re-approached from where
        the probe backed off to: since the last accepted reading the force rose by more than
        the gap from F_jam to the watchdog's limit, so from at most F_jam, or from a reading
        above the band (the band hold about to back off from it) by more than a step explains.
        It is counted as a slip once in contact (before the first contact it is the approach
        step overshooting). A force that crept up to the limit in contact (a wedge, or a part
        that moved), still under the hard limit, is re-approached as well. No reading since the
        last back-off, a force over the hard limit that did not jump, or more re-approaches
        than max_reapproaches, stops the trace safely.
        Before first contact the trip is the approach's step into the part (the first step
        after the descent has no reading before it): backed off and re-approached in fine steps.
        """
        io, c = self.io, self.io.config
        magnitude = float(np.hypot(f_base_n[0], f_base_n[1]))
        io.event("watchdog", f"|F| = {magnitude / OZ_N:.1f} oz")
        io.result.max_force_n = max(io.result.max_force_n, magnitude)
        rise_n = None if io.f_last is None else magnitude - float(np.hypot(io.f_last[0], io.f_last[1]))
        jumped = rise_n is not None and rise_n > io.monitor.f_watchdog_n - c.f_jam_n
        jumped = jumped or not io.result.events["contact"]  # the approach's step into the part
        toward = f_base_n[:2] / magnitude
        io.f_last = f_base_n  # the force before the back-off: a lock-up on it is no jam by itself
        self.back_off(toward)
        crept = not jumped and magnitude <= io.monitor.f_hard_n and io.result.events["contact"] > 0
        if not (jumped or crept) or self.reapproaches >= c.max_reapproaches:
            self.stop_safely(f"force watchdog: |F| = {magnitude / OZ_N:.1f} oz over "
                             f"the {io.monitor.f_watchdog_n / OZ_N:.0f} oz limit")
        if jumped and io.result.events["contact"]:  # before first contact: the approach's overshoot
            io.event("fault:slip", f"contact force jumped to {magnitude / OZ_N:.1f} oz; "
                     "backed off, re-approaching")
        return self.reapproach(io.p_xy, toward)

    def back_off(self, toward_xy: np.ndarray) -> None:
        """Move back_off_m against the unit force direction (2,) and forget old readings."""
        io = self.io
        io.move_xy(io.p_xy - io.config.back_off_m * toward_xy)
        io.f_last = None
        io.monitor.forget()

    def reapproach(self, origin_xy: np.ndarray, toward_xy: np.ndarray) -> np.ndarray:
        """From origin_xy (2,) [m] step towards the object along toward_xy until contact;
        returns the force then, (3,) [N].

        Raises:
            TraceStopped: no contact within reapproach_m, or too many re-approaches (safe stop).
        """
        io, c = self.io, self.io.config
        if self.reapproaches >= c.max_reapproaches:
            self.stop_safely(f"contact lost again after {c.max_reapproaches} re-approaches")
        self.reapproaches += 1
        io.move_xy(origin_xy)
        for _ in range(int(np.ceil(c.reapproach_m / c.reapproach_step_m))):
            io.move_xy(io.p_xy + c.reapproach_step_m * toward_xy)
            f_base = io.read()
            if np.hypot(f_base[0], f_base[1]) > c.reapproach_contact_n:
                return f_base
        self.stop_safely(f"no contact within {c.reapproach_m * 1e3:.1f} mm of the last good point")

    def not_regained(self, origin_xy: np.ndarray, toward_xy: np.ndarray) -> np.ndarray:
        """The loss recovery gave up: re-approach from origin_xy (2,) [m] along toward_xy
        (slip), or, with no re-approaches left, count an unrecovered loss and stop safely."""
        io, c = self.io, self.io.config
        if self.reapproaches < c.max_reapproaches:
            io.event("fault:slip", f"contact not regained by {c.max_halvings} bisections; "
                     "re-approaching from the last good point")
            return self.reapproach(origin_xy, toward_xy)
        io.event("unrecovered_loss")
        self.stop_safely(f"contact lost and not regained after {c.max_halvings} bisections")

    def vanished(self, origin_xy: np.ndarray) -> np.ndarray:
        """No force at all after holding (the object moved away): re-approach along the last
        contact force, or stop safely if there was none."""
        io = self.io
        if io.f_contact is None or self.reapproaches >= io.config.max_reapproaches:
            self.stop_safely("the contact force vanished and cannot be re-approached")
        io.event("fault:slip", "contact vanished while holding the band; re-approaching")
        toward = io.f_contact[:2] / np.hypot(io.f_contact[0], io.f_contact[1])
        return self.reapproach(origin_xy, toward)

    # -- stopping ---------------------------------------------------------------------------

    def stop_safely(self, reason: str) -> NoReturn:
        """Park (`park`) and end the trace as aborted with `reason` (always raises TraceStopped)."""
        self.io.result.stopped_safely = self.park()
        raise TraceStopped(TraceStatus.ABORTED, f"stopped safely: {reason}")

    def park(self) -> bool:
        """Unlock, back off along -F if in contact, lift straight up to SAFE's height
        (`forcetrace.arm.parking`), every set point through the algorithm's kinematics; whether
        every park move went.

        Sends through the channel directly, not the lock-up retries (each set point still passes
        the safety envelope); if a move fails the controller is reset and the arm left where it
        is (False).
        """
        io = self.io
        try:
            io.channel.reset()
            here = io.kinematics.measure(io.channel.joints())
            f_xy = io.f_last if touching(io.f_last, io.config.park_contact_n) else None
            for point in park_path(here, f_xy, lift_z_m=io.config.safe_p_base_m[2]):
                io.channel.send(io.kinematics.command(point))
                io.result.moves += 1
        except ForcetraceError:
            try:
                io.channel.reset()
            except ForcetraceError:
                pass
            return False
        return True
