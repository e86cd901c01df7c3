"""What the tracer does when something goes wrong: lock-ups, jams, the force watchdog, lost
contact it cannot regain by bisection, and the safe stop that parks the arm.

`FaultRecovery` is a mixin of `forcetrace.trace._Tracer` (and so of the improved tracer). It
uses the tracer's arm, sensor, config, geometry, monitor, result and its primitives
(`move_xy`, `read`, `event`), and the state the tracer keeps: the last good set point
``p_last_good`` (3,) [m], the current set point ``p_xy`` (2,) [m], the last reading
``f_last`` (3,) [N] in the base frame, and the number of ``reapproaches``.
"""

from __future__ import annotations

import numpy as np

from forcetrace.contour import TraceStatus
from forcetrace.errors import ControllerLocked, ForcetraceError
from forcetrace.hardware.interfaces import ForceReading
from forcetrace.kinematics import forward, inverse
from forcetrace.motion import line_path
from forcetrace.units import ozf_to_newtons


class TraceStopped(ForcetraceError):
    """Ends a trace early: carries the final status and the one-line reason."""

    def __init__(self, status: TraceStatus, message: str):
        super().__init__(message)
        self.status = status


class FaultRecovery:
    """Recovery and safe-stop behaviour of a tracer (see the module doc)."""

    def recover_from_lockup(self, error: ControllerLocked) -> None:
        """Reset; a jam (force risen past contact) ends the trace, a plain lock-up is counted."""
        self.arm.reset()
        f_now = self._force_after_reset()
        f_before = 0.0 if self.f_last is None else float(np.hypot(*self.f_last[:2]))
        c = self.config
        if f_now > c.f_contact_min_n and f_now - f_before > 0.5 * (c.f_jam_n - c.f_contact_min_n):
            self.event("jam", str(error))
            self.recover_from_jam()
            raise TraceStopped(TraceStatus.FAILED, f"controller locked up (jam): {error}") from error
        self.event("fault:lockup", f"controller stopped answering ({error}); reset, back to the "
                   "last good set point, sent again")
        self.recover_from_jam()

    def _force_after_reset(self) -> float:
        """|F_xy| now [N], 0 if the sensor cannot say (not yet initialised, or failing)."""
        try:
            f = self.sensor.R_base_sensor @ self.monitor.read(self.sensor).force
        except ForcetraceError:
            return 0.0
        return float(np.hypot(f[0], f[1]))

    def recover_from_jam(self) -> None:
        """Reset the locked controller and go back to the last set point it reached.

        The paper's controller needed a person here; this leaves the arm unlocked and off the
        object. If even that fails, the arm is left reset where it stalled.
        """
        self.arm.reset()
        if self.p_last_good is not None:
            try:
                self.arm.move(inverse(self.p_last_good, self.geometry))
                self.result.moves += 1
            except ControllerLocked:
                self.arm.reset()

    def watchdog(self, f_base: np.ndarray) -> tuple[ForceReading, np.ndarray]:
        """|F_xy| over the watchdog limit: back off along -F, then re-approach or stop safely.

        A sudden rise from at most F_jam (the object was bumped into the probe: slip) is
        re-approached from where the probe backed off to; a force that was already high, or
        more re-approaches than max_reapproaches, stops the trace safely.
        """
        magnitude = float(np.hypot(*f_base[:2]))
        self.event("watchdog", f"|F| = {magnitude / ozf_to_newtons(1.0):.1f} oz")
        self.result.max_force_n = max(self.result.max_force_n, magnitude)
        jumped = self.f_last is not None and float(np.hypot(*self.f_last[:2])) <= self.config.f_jam_n
        toward = f_base[:2] / magnitude
        self.back_off(toward)
        if not jumped or self.reapproaches >= self.config.max_reapproaches:
            self.stop_safely(f"force watchdog: |F| = {magnitude / ozf_to_newtons(1.0):.1f} oz over "
                             f"the {self.monitor.f_watchdog_n / ozf_to_newtons(1.0):.0f} oz limit")
        self.event("fault:slip", f"contact force jumped to {magnitude / ozf_to_newtons(1.0):.1f} oz; "
                   "backed off, re-approaching")
        return self.reapproach(self.p_xy, toward)

    def back_off(self, toward: np.ndarray) -> None:
        """Move back_off_m against the unit force direction `toward` (2,) and forget old readings."""
        self.move_xy(self.p_xy - self.config.back_off_m * toward)
        self.f_last = None
        self.monitor.forget()

    def reapproach(self, origin_xy: np.ndarray, toward: np.ndarray) -> tuple[ForceReading, np.ndarray]:
        """From origin_xy (2,) [m] step towards the object along `toward` until contact.

        Raises:
            TraceStopped: no contact within reapproach_m, or too many re-approaches (safe stop).
        """
        c = self.config
        if self.reapproaches >= c.max_reapproaches:
            self.stop_safely(f"contact lost again after {c.max_reapproaches} re-approaches")
        self.reapproaches += 1
        self.move_xy(origin_xy)
        for _ in range(int(np.ceil(c.reapproach_m / c.reapproach_step_m))):
            self.move_xy(self.p_xy + c.reapproach_step_m * toward)
            reading, f_base = self.read()
            if np.hypot(*f_base[:2]) > c.f_contact_min_n:
                return reading, f_base
        self.stop_safely(f"no contact within {c.reapproach_m * 1e3:.1f} mm of the last good point")

    def stop_safely(self, reason: str) -> None:
        """Park (`park`) and end the trace as aborted with `reason` (always raises TraceStopped)."""
        self.park()
        self.result.stopped_safely = True
        raise TraceStopped(TraceStatus.ABORTED, f"stopped safely: {reason}")

    def park(self) -> None:
        """Unlock, back off along -F if in contact, lift straight up to SAFE's height.

        Uses the arm directly (each set point still passes the safety envelope); if a move
        fails the controller is reset and the arm left where it is.
        """
        try:
            self.arm.reset()
            here = forward(self.arm.joints(), self.geometry)
            p = here.copy()
            if self.f_last is not None and np.hypot(*self.f_last[:2]) > 0.25 * self.config.f_contact_min_n:
                p[:2] -= self.config.back_off_m * self.f_last[:2] / np.hypot(*self.f_last[:2])
            above = np.array([p[0], p[1], max(self.config.safe_p_base_m[2], p[2])])
            for point in np.vstack([line_path(here, p), line_path(p, above)]):
                self.arm.move(inverse(point, self.geometry))
                self.result.moves += 1
        except ForcetraceError:
            try:
                self.arm.reset()
            except ForcetraceError:
                pass
