"""TRACE: the paper's contour-tracking algorithm (section 3, Figures 7-10), the `paper` baseline.

It sees only the `Arm`, `ForceSensor` and `Clock` interfaces. Positions are Cartesian set points
of the probe centre in [m] in the base frame at a fixed tracing height; each is turned into joint
set points by the nominal inverse kinematics.

Frame convention of the right-angle move (eqs 72-75). The sensor reports the probe's force on
the object, F (pointing into the object), in the sensor frame; ``R_base_sensor`` turns it into
the base frame. The move is F_xy turned clockwise by 90 degrees (seen from above):

    dP = dr * (F_y, -F_x) / |F_xy|          (F in the base frame)

which keeps the object on the probe's left, so the probe always goes "to the right" (paper).
The paper's eqs 72-73, dP = dr * (F_x, -F_y) / |F|, are this move read with the sensor's own
components when the sensor's x and y are swapped against the base frame, which is exactly the
default mounting (sensor x along base y, sensor y along base x, z down): F_x(sensor) = F_y(base),
F_y(sensor) = F_x(base). `paper_step_sensor_frame` is the printed formula; tests check the two agree.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from forcetrace.contour import Contour, ContourPoint, TraceStatus
from forcetrace.errors import ControllerLocked, SafetyViolation, SensorFault, Unreachable
from forcetrace.hardware.interfaces import Arm, Clock, ForceReading, ForceSensor
from forcetrace.kinematics import DEFAULT_GEOMETRY, ArmGeometry, forward, inverse
from forcetrace.motion import joint_path, line_path
from forcetrace.safety.monitor import ForceMonitor
from forcetrace.trace_recovery import FaultRecovery, TraceStopped
from forcetrace.units import ozf_to_newtons


@dataclass(frozen=True)
class TraceConfig:
    """Every parameter of the paper's algorithm, with the paper's values where it gives them.

    Attributes:
        approach_step_m: Approach increment (paper: 0.6 mm) [m].
        f_contact_min_n: Contact threshold F_contact_min (paper: 5 oz, eq 70) [N].
        f_jam_n: Upper band limit F_jam (paper: 15 oz, eq 71) [N]; the lower limit is
            (F_jam + F_contact_min) / 2 = 10 oz, the paper's desired force.
        step_m: Right-angle step dr (eqs 72-73; the paper gives no number) [m].
        band_step_m: Size of one band-correction move along the force [m], about one
            controller unit at the tip.
        max_band_corrections: Band-correction moves tried before a point is recorded anyway.
        stop_radius_m: Radius of the stopping circle round the first contact (Figure 9) [m].
        max_halvings: Bisections tried after a contact loss before giving up (Figure 10).
        max_approach_m: How far the approach may go before "no object found" [m].
        max_points: Safety limit on the number of recorded points.
        z_m: Tracing height of the probe centre above the table top [m].
        safe_p_base_m: The SAFE position, clear above the force table [m] in the base frame.
        back_off_m: How far a safe stop or the force watchdog backs the probe off along -F [m].
        reapproach_m: How far a re-approach from the last good point may go towards the
            object after a contact jump (slip) or a loss the bisection did not regain [m].
        reapproach_step_m: Step of a re-approach [m]: finer than the first approach's, as the
            object is known to be within a few mm (keeps the first touch under the watchdog).
        max_reapproaches: Re-approaches allowed per trace before it stops safely.
        max_lockup_retries: Times a set point is retried after a controller lock-up that was
            not a jam (reset, back to the last good point, send again) before a safe stop.
    """

    approach_step_m: float = 0.0006
    f_contact_min_n: float = float(ozf_to_newtons(5.0))
    f_jam_n: float = float(ozf_to_newtons(15.0))
    step_m: float = 0.0004
    band_step_m: float = 0.00006
    max_band_corrections: int = 12
    stop_radius_m: float = 0.0015
    max_halvings: int = 6
    max_approach_m: float = 0.05
    max_points: int = 4000
    z_m: float = 0.02
    safe_p_base_m: tuple[float, float, float] = (0.22, 0.0, 0.09)
    back_off_m: float = 0.0015
    reapproach_m: float = 0.004
    reapproach_step_m: float = 0.0002
    max_reapproaches: int = 3
    max_lockup_retries: int = 2

    @property
    def f_band_low_n(self) -> float:
        """Lower band limit (F_jam + F_contact_min) / 2 (eq 71) [N]."""
        return 0.5 * (self.f_jam_n + self.f_contact_min_n)


PAPER_CONFIG = TraceConfig()


@dataclass
class TraceResult:
    """What a trace produced.

    Attributes:
        contour: The recorded points and the final status.
        events: Counts of contact, loss, recovery, unrecovered_loss, band_correction, jam.
        moves: Set points sent to the arm.
        max_force_n: Largest |F_xy| of any reading during the trace [N].
        message: Why the trace ended, one line.
        sim_time_s: Workstation time from start to end [s].
        readings: Force readings taken after first contact.
        readings_in_band: How many of those were inside the band (eq 71): how well the force
            is held move by move, before band corrections (a stiff probe chatters, eqs 76-77).
        stopped_safely: The trace ended early on a fault or a safety limit and the arm was
            parked: unlocked, backed off the object and lifted (`forcetrace.safety`).
    """

    contour: Contour
    events: Counter = field(default_factory=Counter)
    moves: int = 0
    max_force_n: float = 0.0
    message: str = ""
    sim_time_s: float = 0.0
    readings: int = 0
    readings_in_band: int = 0
    stopped_safely: bool = False


EventSink = Callable[[str, float, str], None]
PointSink = Callable[[ContourPoint], None]


def right_angle_step(f_base_n: np.ndarray, step_m: float) -> np.ndarray:
    """The right-angle move (eqs 72-75 in the base frame, see module doc).

    Args:
        f_base_n: Force of the probe on the object, shape (2,) or (3,), in [N] in the base frame.
        step_m: Step length dr [m].

    Returns:
        dP, shape (2,), in [m] in the base frame: F_xy turned clockwise by 90 degrees.
    """
    fx, fy = float(f_base_n[0]), float(f_base_n[1])
    return step_m * np.array([fy, -fx]) / np.hypot(fx, fy)


def paper_step_sensor_frame(f_sensor_n: np.ndarray, step_m: float) -> np.ndarray:
    """Eqs 72-73 exactly as printed, on the sensor's own components: dr * (F_x, -F_y) / |F|."""
    fx, fy = float(f_sensor_n[0]), float(f_sensor_n[1])
    return step_m * np.array([fx, -fy]) / np.hypot(fx, fy)


def bisect_towards(direction: np.ndarray, toward: np.ndarray) -> np.ndarray:
    """Unit vector halving the angle between two xy directions (Figure 10)."""
    mid = direction / np.linalg.norm(direction) + toward / np.linalg.norm(toward)
    return mid / np.linalg.norm(mid)


class _Tracer(FaultRecovery):
    """One run of the algorithm; holds the set point, the counters and the sinks."""

    def __init__(self, arm: Arm, sensor: ForceSensor, clock: Clock, config: TraceConfig,
                 geometry: ArmGeometry, on_point: PointSink | None, on_event: EventSink | None,
                 should_abort: Callable[[], bool] | None, monitor: ForceMonitor | None = None):
        self.arm, self.sensor, self.clock = arm, sensor, clock
        self.config, self.geometry = config, geometry
        self.on_point, self.on_event = on_point, on_event
        self.should_abort = should_abort or (lambda: False)
        self.result = TraceResult(Contour())
        self.p_xy = np.zeros(2)
        self.p_last_good: np.ndarray | None = None
        self.monitor = monitor or ForceMonitor.for_config(config)
        self.monitor.on_fault = lambda kind, detail: self.event(f"fault:{kind}", detail)
        self.f_last: np.ndarray | None = None
        self.f_contact: np.ndarray | None = None
        self.reapproaches = 0

    # -- primitives -------------------------------------------------------------------------

    def event(self, kind: str, detail: str = "") -> None:
        """Count an event and pass it to the sink."""
        self.result.events[kind] += 1
        if self.on_event is not None:
            self.on_event(kind, self.clock.now(), detail)

    def move_to(self, p_base_m: np.ndarray) -> None:
        """Send the set point p (3,) [m]; a lock-up ends the trace as failed."""
        self.move_joints(inverse(p_base_m, self.geometry))
        self.p_last_good = np.asarray(p_base_m, dtype=float)

    def move_joints(self, q: np.ndarray) -> None:
        """Send joint set points q (5,) [rad].

        A lock-up is reset and the arm sent back to the last good set point. If the force rose
        past contact during the move it was a jam, which ends the trace as failed; otherwise the
        controller merely stopped answering (fault "lockup") and q is sent again, up to
        max_lockup_retries times before a safe stop.
        """
        self.result.moves += 1
        for attempt in range(self.config.max_lockup_retries + 1):
            try:
                self.arm.move(q)
                return
            except ControllerLocked as error:
                self.recover_from_lockup(error)
        self.stop_safely(f"the controller locked up {self.config.max_lockup_retries + 1} times "
                         "on one set point")

    def move_xy(self, p_xy: np.ndarray) -> None:
        """Move the probe centre to p_xy (2,) [m] at the tracing height and remember it."""
        self.move_to(np.array([p_xy[0], p_xy[1], self.config.z_m]))
        self.p_xy = np.asarray(p_xy, dtype=float)

    def read(self) -> tuple[ForceReading, np.ndarray]:
        """One reading (through the fault monitor) and its force in the base frame, shape (3,) [N].

        The force watchdog acts on it first (`watchdog`): above the limit the probe backs off
        and re-approaches, or the trace stops safely.
        """
        reading = self.monitor.read(self.sensor, position_m=self.p_xy)
        f_base = self.sensor.R_base_sensor @ reading.force
        if self.monitor.over_limit(f_base):
            return self.watchdog(f_base)
        self.f_last = f_base
        if np.hypot(*f_base[:2]) > self.config.f_contact_min_n:
            self.f_contact = f_base
        magnitude = float(np.hypot(*f_base[:2]))
        self.result.max_force_n = max(self.result.max_force_n, magnitude)
        if self.result.events["contact"]:
            self.result.readings += 1
            self.result.readings_in_band += self.config.f_band_low_n < magnitude < self.config.f_jam_n
        return reading, f_base

    def check_abort(self) -> None:
        if self.should_abort():
            raise TraceStopped(TraceStatus.ABORTED, "aborted by the user")

    # -- phases -----------------------------------------------------------------------------

    def initialise(self, start_xy: np.ndarray) -> None:
        """SAFE position, sensor initialise + bias, then down to the start point (Figure 7).

        The long moves go as short steps (`forcetrace.motion`): joint space to SAFE, straight
        lines over to above the start and down to it.
        """
        safe = np.asarray(self.config.safe_p_base_m, dtype=float)
        for q in joint_path(self.arm.joints(), inverse(safe, self.geometry)):
            self.move_joints(q)
        self.p_last_good = safe
        self.sensor.initialise()
        self.sensor.bias()
        start = np.array([start_xy[0], start_xy[1], self.config.z_m])
        above = np.array([start_xy[0], start_xy[1], safe[2]])
        for p in np.vstack([line_path(safe, above), line_path(above, start)]):
            self.move_to(p)
        self.p_xy = np.asarray(start_xy, dtype=float)

    def approach(self, direction_xy: np.ndarray) -> np.ndarray:
        """Step by approach_step_m until |F_xy| > F_contact_min (eq 70); returns F (3,) [N]."""
        unit = direction_xy / np.linalg.norm(direction_xy)
        travelled = 0.0
        while travelled <= self.config.max_approach_m:
            self.check_abort()
            self.move_xy(self.p_xy + self.config.approach_step_m * unit)
            travelled += self.config.approach_step_m
            _, f_base = self.read()
            if np.hypot(*f_base[:2]) > self.config.f_contact_min_n:  # eq 70
                self.event("contact", "first contact")
                return f_base
        raise TraceStopped(TraceStatus.FAILED,
                           f"no contact within {self.config.max_approach_m * 1e3:.0f} mm of the start")

    def hold_band(self, f_base: np.ndarray) -> np.ndarray:
        """Move along the force until F_low < |F_xy| < F_jam (eq 71); returns the last F."""
        c = self.config
        for _ in range(c.max_band_corrections):
            magnitude = float(np.hypot(*f_base[:2]))
            if c.f_band_low_n < magnitude < c.f_jam_n or magnitude <= 1e-9:
                break
            sign = 1.0 if magnitude <= c.f_band_low_n else -1.0  # press in / back off
            self.event("band_correction")
            self.move_xy(self.p_xy + sign * c.band_step_m * f_base[:2] / magnitude)
            _, f_base = self.read()
        return f_base

    def record(self, f_base: np.ndarray) -> ContourPoint:
        """Record the joint sensors, the nominal Cartesian point, the force and the time."""
        q = self.arm.joints()
        point = ContourPoint(q_rad=q, p_base_m=forward(q, self.geometry), f_base_n=f_base,
                             t_s=self.clock.now())
        self.result.contour.append(point)
        if self.on_point is not None:
            self.on_point(point)
        return point

    def step(self, f_base: np.ndarray) -> np.ndarray:
        """Right-angle move (eqs 72-75); on a contact loss bisect towards the force (Figure 10)."""
        c = self.config
        origin = self.p_xy.copy()
        if np.hypot(*f_base[:2]) <= 1e-9:  # the contact vanished during the band hold
            return self.lost_during_hold(origin)
        direction = right_angle_step(f_base, c.step_m) / c.step_m
        toward = f_base[:2] / np.hypot(*f_base[:2])
        for attempt in range(c.max_halvings + 1):
            self.move_xy(origin + c.step_m * direction)
            _, f_new = self.read()
            if np.hypot(*f_new[:2]) > c.f_contact_min_n:
                if attempt:
                    self.event("recovery", f"after {attempt} bisection(s)")
                return f_new
            if attempt == 0:
                self.event("loss")
            direction = bisect_towards(direction, toward)
        if self.reapproaches < c.max_reapproaches:
            self.event("fault:slip", f"contact not regained by {c.max_halvings} bisections; "
                       "re-approaching from the last good point")
            return self.reapproach(origin, toward)[1]
        self.event("unrecovered_loss")
        self.stop_safely(f"contact lost and not regained after {c.max_halvings} bisections")

    def lost_during_hold(self, origin: np.ndarray) -> np.ndarray:
        """No force at all after the band hold (the object moved away): re-approach along the
        last contact force, or stop safely if there was none."""
        if self.f_contact is None or self.reapproaches >= self.config.max_reapproaches:
            self.stop_safely("the contact force vanished and cannot be re-approached")
        self.event("fault:slip", "contact vanished while holding the band; re-approaching")
        toward = self.f_contact[:2] / np.hypot(*self.f_contact[:2])
        return self.reapproach(origin, toward)[1]

    def run(self, start_xy: np.ndarray, direction_xy: np.ndarray) -> TraceResult:
        """Initialise, approach, then hold/record/step until back in the stopping circle."""
        t0 = self.clock.now()
        try:
            self.initialise(start_xy)
            f_base = self.approach(direction_xy)
            self.trace_loop(f_base)
        except TraceStopped as stop:
            self.result.contour.status, self.result.message = stop.status, str(stop)
        except Unreachable as error:
            self.result.contour.status = TraceStatus.FAILED
            self.result.message = f"left the reachable workspace: {error}"
        except (SensorFault, SafetyViolation) as error:
            self.event("safe_stop", str(error))
            self.park()
            self.result.stopped_safely = True
            self.result.contour.status = TraceStatus.ABORTED
            self.result.message = f"stopped safely: {error}"
        self.result.sim_time_s = self.clock.now() - t0
        if not self.result.stopped_safely:
            self.leave_object()
        return self.result

    def leave_object(self) -> None:
        """After the trace: back off the object and lift to SAFE's height (`park`), so the arm is
        never left pressing on the part. Not part of the trace's time or move count."""
        moves = self.result.moves
        self.park()
        self.result.moves = moves

    def trace_loop(self, f_base: np.ndarray) -> None:
        """The tracing phase (Figure 7) and the stopping rule (Figure 9)."""
        c = self.config
        first_xy, left_circle = None, False
        while len(self.result.contour) < c.max_points:
            self.check_abort()
            f_base = self.hold_band(f_base)
            point = self.record(f_base)
            if first_xy is None:
                first_xy = point.p_base_m[:2]
            distance = float(np.linalg.norm(point.p_base_m[:2] - first_xy))
            left_circle = left_circle or distance > c.stop_radius_m
            if left_circle and distance <= c.stop_radius_m:
                self.result.contour.status = TraceStatus.COMPLETE
                self.result.message = "closed: back in the stopping circle"
                return
            f_base = self.step(f_base)
        raise TraceStopped(TraceStatus.FAILED, f"not closed after {c.max_points} points")


def trace(arm: Arm, sensor: ForceSensor, clock: Clock, *, start_xy_m, approach_dir_xy,
          config: TraceConfig = PAPER_CONFIG, geometry: ArmGeometry = DEFAULT_GEOMETRY,
          on_point: PointSink | None = None, on_event: EventSink | None = None,
          should_abort: Callable[[], bool] | None = None,
          monitor: ForceMonitor | None = None) -> TraceResult:
    """Run TRACE: learn the outline of the object on the force table by touch.

    Args:
        arm: The position-controlled arm.
        sensor: The force table's sensor.
        clock: Workstation time.
        start_xy_m: Start of the approach, shape (2,), in [m] in the base frame, clear of the object.
        approach_dir_xy: Direction of the approach, shape (2,), in the base frame (any length).
        config: Algorithm parameters (the paper's by default).
        geometry: Nominal geometry for inverse and forward kinematics.
        on_point: Called with each point as it is recorded (e.g. to commit it to the library).
        on_event: Called with (kind, t_s, detail) for every counted event.
        should_abort: Polled before each point; True stops the trace as aborted.
        monitor: Reads the sensor through fault detection (default: one for config's F_jam).

    Returns:
        The contour (status complete, aborted or failed), event counts, moves, max force, time.
    """
    tracer = _Tracer(arm, sensor, clock, config, geometry, on_point, on_event, should_abort, monitor)
    return tracer.run(np.asarray(start_xy_m, dtype=float)[:2], np.asarray(approach_dir_xy, dtype=float)[:2])
