"""`TraceIO`: the only way a trace touches the workstation.

Moves go through the algorithm's `Kinematics` to the trace's motion channel
(`forcetrace.channel.MotionChannel`, round the arm the run puts behind the safety envelope);
a move at the tracing height longer than the channel's bound (`MotionChannel.bounded`) is sent in
sub-steps with the force watched after each, whatever length the algorithm asked for; reads
go through the `ForceMonitor` (fault detection) and then the force watchdog;
every event is counted and passed to the sink; every recorded point is measured by the
algorithm's kinematics and passed to the point sink (the part library commits it). Lock-ups and
watchdog trips are handed to the `FaultHandler` (`forcetrace.tracing.recovery.Recovery`).

It implements the `forcetrace.tracing.strategies.Tracer` protocol the strategies see.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NoReturn, Protocol

import numpy as np

from forcetrace.channel import MotionChannel
from forcetrace.contour import Contour, ContourPoint, TraceStatus
from forcetrace.errors import ControllerLocked
from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor
from forcetrace.safety.monitor import DEFAULT_WATCHDOG_N, ForceMonitor
from forcetrace.tracing.chatter import ChatterWatch, chatter_stops
from forcetrace.tracing.config import TraceConfig
from forcetrace.tracing.result import TraceResult, TraceStopped
from forcetrace.tracing.stiffness import StiffnessGauge
from forcetrace.tracing.strategies import JointSensing, Kinematics, ReadJoints

EventSink = Callable[[str, float, str], None]
"""Called with (kind, t_s, detail) for every counted event."""

PointSink = Callable[[ContourPoint], None]
"""Called with each point as it is recorded."""


class FaultHandler(Protocol):
    """What TraceIO hands over when the hardware misbehaves (see `tracing.recovery`)."""

    def recover_from_lockup(self, error: ControllerLocked) -> None:
        """The controller locked up on a move (a jam raises TraceStopped)."""

    def watchdog(self, f_base_n: np.ndarray) -> np.ndarray:
        """|F_xy| over the watchdog limit; returns the force after recovering, (3,) [N]."""

    def not_regained(self, origin_xy: np.ndarray, toward_xy: np.ndarray) -> np.ndarray:
        """See `Tracer.not_regained`."""

    def vanished(self, origin_xy: np.ndarray) -> np.ndarray:
        """See `Tracer.vanished`."""

    def stop_safely(self, reason: str) -> NoReturn:
        """Park and end the trace as aborted."""


class TraceIO:
    """Moves, reads, events and records of one trace (see module doc).

    Args:
        arm, sensor, clock: The workstation's devices (the arm already guarded; the sensing
            strategy may wrap it).
        config: The loop's parameters.
        kinematics: The algorithm's command/measure.
        sensing: The algorithm's joint reading for records (default: read the joints).
        monitor: Fault-tolerant reading (default: one for config's F_jam).
        on_point: Point sink (commits each point), or None.
        on_event: Event sink, or None.
        should_abort: Polled before each set point is sent and before each point is recorded;
            True ends the trace as aborted (then backed off and lifted by the loop).

    Attributes:
        channel: The trace's motion channel (every set point and reading goes through it).
        result: The result being built.
        p_xy: Current set point of the probe centre, (2,) [m] in the base frame.
        p_last_good: The last set point the arm reached, (3,) [m], or None.
        f_last: The last accepted reading, (3,) [N] in the base frame, or None.
        f_contact: The last reading in contact (|F_xy| > F_contact_min), or None.
        xy_moves: `move_xy` calls so far.
        handler: Receives lock-ups and watchdog trips (set by `Recovery.attach`).
        stiffness: Measures the effective stiffness from the readings (moves nothing).
    """

    def __init__(self, arm: Arm, sensor: ForceSensor, clock: Clock, *, config: TraceConfig,
                 kinematics: Kinematics, sensing: JointSensing | None = None,
                 monitor: ForceMonitor | None = None,
                 on_point: PointSink | None = None, on_event: EventSink | None = None,
                 should_abort: Callable[[], bool] | None = None) -> None:
        self.sensing: JointSensing = sensing or ReadJoints()
        self.arm, self.sensor, self.clock = self.sensing.attach(arm), sensor, clock
        self.config, self.kinematics = config, kinematics
        self.channel = MotionChannel(self.arm, sensor, geometry=None, kinematics=kinematics,
                                     watch_limit_n=monitor.f_watchdog_n if monitor else DEFAULT_WATCHDOG_N)
        self.on_point, self.on_event = on_point, on_event
        self.should_abort = should_abort or (lambda: False)
        self.result = TraceResult(Contour())
        self.chatter = ChatterWatch(low_n=config.f_band_low_n, high_n=config.f_jam_n,
                                    motion_resolution_m=config.band_step_m)
        self.p_xy = np.zeros(2)
        self.p_last_good: np.ndarray | None = None
        self.f_last: np.ndarray | None = None
        self.f_contact: np.ndarray | None = None
        self.xy_moves = 0
        self.monitor = monitor or ForceMonitor.for_config(config)
        self.monitor.on_fault = lambda kind, detail: self.event(f"fault:{kind}", detail)
        self.handler: FaultHandler | None = None
        self.stiffness = StiffnessGauge(config)

    def _handler(self) -> FaultHandler:
        if self.handler is None:
            raise TraceStopped(TraceStatus.FAILED, "no fault handler attached to the trace")
        return self.handler

    # -- events -----------------------------------------------------------------------------

    def event(self, kind: str, detail: str = "") -> None:
        """Count an event and pass it to the sink."""
        self.result.events[kind] += 1
        self.sensing.noticed(kind)
        if self.on_event is not None:
            self.on_event(kind, self.clock.now(), detail)

    def check_abort(self) -> None:
        """Raise TraceStopped (aborted) if the user asked to stop (polled before every set
        point `move_joints` sends, so a stop never waits for a point's band corrections,
        recoveries or bisections to finish)."""
        if self.should_abort():
            raise TraceStopped(TraceStatus.ABORTED, "aborted by the user")

    # -- moves ------------------------------------------------------------------------------

    def move_joints(self, q_rad: np.ndarray) -> None:
        """Send joint set points q (5,) [rad], unless the user asked to stop (`check_abort`).

        A lock-up is reset and the arm sent back to the last good set point (the handler). If
        the force rose past contact during the move it was a jam, which ends the trace as
        failed; otherwise the controller merely stopped answering (fault "lockup") and q is sent
        again, up to max_lockup_retries times before a safe stop.
        """
        self.check_abort()
        self.result.moves += 1
        locked = self.channel.send_retrying(
            q_rad, retries=self.config.max_lockup_retries, before_retry=self.check_abort,
            on_lockup=lambda error: self._handler().recover_from_lockup(error))
        if locked is None:
            return
        self._handler().recover_from_lockup(locked)
        self.stop_safely(f"the controller locked up {self.config.max_lockup_retries + 1} times "
                         "on one set point")

    def move_to(self, p_base_m: np.ndarray, *, near_part: bool = False) -> np.ndarray:
        """Send the set point for the probe centre p (3,) [m] through the kinematics; returns
        where the move ended, (3,) [m]: p, or, for a move near the part (`near_part`, or after
        the first contact) longer than the channel's bound, the sub-step at which the force
        watch stopped it (`sub_stepped`)."""
        target = np.asarray(p_base_m, dtype=float)
        near = near_part or self.f_contact is not None
        steps = list(self.channel.bounded(self.p_last_good if near else None, target))
        for i, p in enumerate(steps):
            self.move_joints(self.kinematics.command(p))
            self.p_last_good = np.asarray(p, dtype=float)
            if i < len(steps) - 1 and self.sub_stepped(p):
                return self.p_last_good
        return target

    def sub_stepped(self, p_base_m: np.ndarray) -> bool:
        """After a sub-step of a long move near the part (to p (3,) [m]): True if the force
        (3-D, one raw reading) is over the watch's limit, so the move ends here."""
        self.event("sub_step", f"long move near the part split at {1e3 * p_base_m[0]:.1f}, "
                   f"{1e3 * p_base_m[1]:.1f} mm")
        f = self.channel.force_base_n()
        return f is not None and float(np.linalg.norm(f)) > self.channel.watch_limit_n

    def move_xy(self, p_xy: np.ndarray) -> None:
        """Move the probe centre to p_xy (2,) [m] at the tracing height (near the part: a long
        move is sub-stepped, `move_to`) and remember where it ended (p_xy, or short of it)."""
        self.xy_moves += 1
        reached = self.move_to(np.array([p_xy[0], p_xy[1], self.config.z_m]), near_part=True)
        self.p_xy = reached[:2].copy()

    # -- reads and records ------------------------------------------------------------------

    def read(self) -> np.ndarray:
        """One reading (through the fault monitor): its force in the base frame, (3,) [N].

        The force watchdog acts on it first: above the limit the probe backs off and
        re-approaches, or the trace stops safely (the handler).
        """
        reading = self.channel.read_monitored(self.monitor, position_m=self.p_xy)
        f_base = self.channel.to_base(reading)
        self.stiffness.observe(self.p_xy, f_base)
        if self.monitor.over_limit(f_base):
            return self._handler().watchdog(f_base)
        self.f_last = f_base
        magnitude = float(np.hypot(f_base[0], f_base[1]))
        if magnitude > self.config.f_contact_min_n:
            self.f_contact = f_base
        self.result.max_force_n = max(self.result.max_force_n, float(np.linalg.norm(f_base)))
        if self.result.events["contact"]:
            self.result.readings += 1
            self.result.readings_in_band += self.config.f_band_low_n < magnitude < self.config.f_jam_n
            self._watch_chatter(magnitude)
        return f_base

    def _watch_chatter(self, magnitude_n: float) -> None:
        """Count flips across the band; stop the trace (parked by the loop) once the force has
        chattered by the paper's criterion, often (`forcetrace.tracing.chatter.chatter_stops`)."""
        if self.chatter.see(magnitude_n, self.p_xy):
            self.result.chatter_flips = self.chatter.flips
            if self.chatter.chatters and chatter_stops(self.chatter.flips, len(self.result.contour)):
                raise TraceStopped(TraceStatus.FAILED, f"stopped: {self.chatter.sentence()}")

    def record(self, f_base_n: np.ndarray) -> ContourPoint:
        """Record the joint reading, the kinematics' point for it, the force and the time."""
        q = self.sensing.joints(self, self.arm)
        point = ContourPoint(q_rad=q, p_base_m=self.kinematics.measure(q), f_base_n=f_base_n,
                             t_s=self.clock.now())
        self.result.contour.append(point)
        if self.on_point is not None:
            self.on_point(point)
        return point

    # -- the shared recoveries (Tracer protocol) --------------------------------------------

    def not_regained(self, origin_xy: np.ndarray, toward_xy: np.ndarray) -> np.ndarray:
        """See `forcetrace.tracing.recovery.Recovery.not_regained`."""
        return self._handler().not_regained(origin_xy, toward_xy)

    def vanished(self, origin_xy: np.ndarray) -> np.ndarray:
        """See `forcetrace.tracing.recovery.Recovery.vanished`."""
        return self._handler().vanished(origin_xy)

    def stop_safely(self, reason: str) -> NoReturn:
        """See `forcetrace.tracing.recovery.Recovery.stop_safely`."""
        self._handler().stop_safely(reason)
