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

from forcetrace.contour import TraceStatus
from forcetrace.errors import ControllerLocked, ForcetraceError
from forcetrace.parking import park_path, touching
from forcetrace.tracing.io import TraceIO
from forcetrace.tracing.result import TraceStopped
from forcetrace.units import ozf_to_newtons

OZ_N = float(ozf_to_newtons(1.0))
"""One ounce of force [N] (messages are in the paper's unit)."""


class Recovery:
    """Lock-up, jam, watchdog, re-approach and park for one trace (see module doc).

    Attributes:
        io: The trace's moves and reads.
        reapproaches: Re-approaches made so far (at most config.max_reapproaches).
    """

    def __init__(self, io: TraceIO) -> None:
        self.io = io
        self.reapproaches = 0

    @classmethod
    def attach(cls, io: TraceIO) -> Recovery:
        """A Recovery that handles io's lock-ups and watchdog trips."""
        recovery = cls(io)
        io.handler = recovery
        return recovery

    # -- lock-ups ---------------------------------------------------------------------------

    def recover_from_lockup(self, error: ControllerLocked) -> None:
        """Reset; a jam (force risen past contact) ends the trace, a plain lock-up is counted."""
        io, c = self.io, self.io.config
        io.arm.reset()
        f_now = self._force_after_reset()
        io.result.max_force_n = max(io.result.max_force_n, f_now)  # a jam reports its force
        f_before = 0.0 if io.f_last is None else float(np.hypot(io.f_last[0], io.f_last[1]))
        if c.is_jam(f_now, f_before):
            io.event("jam", str(error))
            self.recover_from_jam()
            raise TraceStopped(TraceStatus.FAILED, f"controller locked up (jam): {error}") from error
        io.event("fault:lockup", f"controller stopped answering ({error}); reset, back to the "
                 "last good set point, sent again")
        self.recover_from_jam()

    def _force_after_reset(self) -> float:
        """|F_xy| now [N], 0 if the sensor cannot say (not yet initialised, or failing)."""
        io = self.io
        try:
            f = io.sensor.R_base_sensor @ io.monitor.read(io.sensor).force
        except ForcetraceError:
            return 0.0
        return float(np.hypot(f[0], f[1]))

    def recover_from_jam(self) -> None:
        """Reset the locked controller and go back to the last set point it reached, commanded
        by the algorithm's kinematics.

        The paper's controller needed a person here; this leaves the arm unlocked and off the
        object. If even that fails, the arm is left reset where it stalled.
        """
        io = self.io
        io.arm.reset()
        if io.p_last_good is not None:
            try:
                io.arm.move(io.kinematics.command(io.p_last_good))
                io.result.moves += 1
            except ControllerLocked:
                io.arm.reset()

    # -- the force watchdog and re-approaches -----------------------------------------------

    def watchdog(self, f_base_n: np.ndarray) -> np.ndarray:
        """|F_xy| over the watchdog limit: back off along -F, then re-approach or stop safely.

        A sudden rise (the object was bumped into the probe: slip) is re-approached from where
        the probe backed off to: since the last accepted reading the force rose by more than
        the gap from F_jam to the watchdog's limit, so from at most F_jam, or from a reading
        above the band (the band hold about to back off from it) by more than a step explains.
        A force that was already high (it crept up to the limit), no reading since the last
        back-off, or more re-approaches than max_reapproaches, stops the trace safely.
        """
        io, c = self.io, self.io.config
        magnitude = float(np.hypot(f_base_n[0], f_base_n[1]))
        io.event("watchdog", f"|F| = {magnitude / OZ_N:.1f} oz")
        io.result.max_force_n = max(io.result.max_force_n, magnitude)
        rise_n = None if io.f_last is None else magnitude - float(np.hypot(io.f_last[0], io.f_last[1]))
        jumped = rise_n is not None and rise_n > io.monitor.f_watchdog_n - c.f_jam_n
        toward = f_base_n[:2] / magnitude
        self.back_off(toward)
        if not jumped or self.reapproaches >= c.max_reapproaches:
            self.stop_safely(f"force watchdog: |F| = {magnitude / OZ_N:.1f} oz over "
                             f"the {io.monitor.f_watchdog_n / OZ_N:.0f} oz limit")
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
        self.park()
        self.io.result.stopped_safely = True
        raise TraceStopped(TraceStatus.ABORTED, f"stopped safely: {reason}")

    def park(self) -> None:
        """Unlock, back off along -F if in contact, lift straight up to SAFE's height
        (`forcetrace.parking`), every set point through the algorithm's kinematics.

        Uses the arm directly, not the lock-up retries (each set point still passes the safety
        envelope); if a move fails the controller is reset and the arm left where it is.
        """
        io = self.io
        try:
            io.arm.reset()
            here = io.kinematics.measure(io.arm.joints())
            f_xy = io.f_last if touching(io.f_last, io.config.park_contact_n) else None
            for point in park_path(here, f_xy, lift_z_m=io.config.safe_p_base_m[2]):
                io.arm.move(io.kinematics.command(point))
                io.result.moves += 1
        except ForcetraceError:
            try:
                io.arm.reset()
            except ForcetraceError:
                pass
