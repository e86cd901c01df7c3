"""`MotionChannel`: the one way a job moves the arm and reads the force table.

Every command that moves the arm during a job (the tracing loop's `TraceIO`, the table search,
retrace, calibration, the shell's MOVE/SAFE/ZERO/CORRECT/TRACE/RETRACE, the park) sends its set
points and takes its readings here; nothing else in the package calls `Arm.move`, `Arm.reset`
or `ForceSensor.read` (a test scans the source for it). The channel is a wrapper, composed
round the workstation's devices (the arm already behind the safety envelope, `GuardedArm`):

    * `send`, `reset`, `joints`, `read`: the device calls, one set point or one sample each;
      `send` says, within `WAITING_AFTER_S`, that it is still waiting for a controller that
      does not answer (``on_waiting``), and `read` keeps the peak of |F| in three dimensions.
    * `read_monitored`: a reading through the trace's fault monitor (`ForceMonitor`).
    * `unlock`: the jam rule after a lock-up (`TraceConfig.is_jam`, on the full force, 3-D: a probe
      pressed down on a part's top is a jam, not a plain lock-up).
    * `follow`, `line_to`, `travel`, `go_over`: watched motion. Every set point is checked
      against the envelope before the first is sent; each one is short (at most `WATCH_STEP_M`
      of tip travel below the safe height, `LINE_STEP_M` above it) and the force is read after
      it, so |F| (3-D) over the watch's limit stops the motion within one short step
      (`ForceLimit`). `go_over` is the safe point-to-point move: up to the safe height, across,
      and straight down, never through the part.
    * `bounded`: the sub-steps of a tracing move in or near contact (at most
      `CONTACT_STEP_M`), whatever length an algorithm asks for.
    * `stop_safely`, `is_parked`: reset, back off along -F, lift; and the honest check of it.

Points are probe-centre points, (3,) [m] in the base frame; forces are the probe's force on the
object, (3,) [N] in the base frame.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry, NominalKinematics, check_limits, forward, inverse
from forcetrace.arm.parking import park_path
from forcetrace.arm.paths import LINE_STEP_M, MAX_JOINT_STEP_RAD, joint_path, line_path
from forcetrace.errors import ControllerLocked, ForceLimit, ForcetraceError, SensorNotInitialised, Unreachable
from forcetrace.hardware.interfaces import Arm, ForceReading, ForceSensor
from forcetrace.hardware.workstation import Workstation
from forcetrace.safety.guard import check_path
from forcetrace.safety.monitor import DEFAULT_WATCHDOG_N, ForceMonitor
from forcetrace.tracing.config import TraceConfig
from forcetrace.units import newtons_to_ozf, ozf_to_newtons

Abort = Callable[[], bool]

WAITING_AFTER_S = 2.0
"""A set point the controller has not answered after this long is said to be waited for [s]."""

WATCH_STEP_M = 0.00025
"""Longest tip travel between two force readings of a watched motion below the safe height [m]:
short enough that a probe that meets the part (20 N/mm at the stiffest simulated probe) is
stopped by the free-motion watch (`FREE_LIMIT_N`) before the drives saturate (40 oz)."""

FREE_LIMIT_N = float(ozf_to_newtons(5.0))
"""Largest |F| (3-D) a motion through free space (MOVE, SAFE, the ways down to and up from a
contour) may meet [N]: F_contact_min (eq 70); any more means it touched something."""

CONTACT_STEP_M = 0.002
"""Longest tracing move in or near contact the channel sends as one set point [m]; a longer one
is sent in sub-steps of CONTACT_SUB_STEP_M with the force read after each (the paper's moves
are at most 1.5 mm, so its traces are never sub-stepped)."""

CONTACT_SUB_STEP_M = 0.0005
"""Sub-step of a long move in contact [m]: half a millimetre into the part adds about 12 oz on
the simulated compliant probe, so a watch at 27 oz stops it before the drives saturate (40 oz)."""

UNLOADED_N = float(ozf_to_newtons(2.5))
"""|F| below which the probe counts as not pressing on anything [N] (2.5 oz: half of
F_contact_min, above the paper profile's noise)."""

LIFT_TOLERANCE_M = 0.001
"""How far below the lift height a parked probe may be [m]."""


class Kinematics(Protocol):
    """Command and measure (an algorithm's, `forcetrace.tracing.strategies.Kinematics`)."""

    def command(self, p_base_m: np.ndarray) -> np.ndarray:
        """Joint set points (5,) [rad] for the probe centre p (3,) [m]."""

    def measure(self, q_rad: np.ndarray) -> np.ndarray:
        """Probe centre (3,) [m] for the joint reading q (5,) [rad]."""


def _oz(f_n: float) -> str:
    return f"{float(newtons_to_ozf(f_n)):.1f} oz"


def _mm(p: np.ndarray | None) -> str:
    if p is None:
        return "an unknown position"
    return "x " + ", y ".join(f"{1e3 * v:.1f}" for v in p[:2]) + f", z {1e3 * p[2]:.1f} mm"


@dataclass(frozen=True)
class StopReport:
    """What `MotionChannel.stop_safely` did.

    Attributes:
        parked: The arm ended unlocked, backed off and lifted (`MotionChannel.is_parked`).
        force_n: |F| found before backing off [N] (0 if the sensor could not say).
        tip_m: Where the probe ended, (3,) [m] in the base frame (None if unreadable).
        text: One sentence a person can act on.
    """

    parked: bool
    force_n: float
    tip_m: np.ndarray | None
    text: str


class MotionChannel:
    """The arm and the force sensor of one job, and every way the job may use them.

    Args:
        arm: The arm (behind the safety envelope: `forcetrace.safety.guarded`).
        sensor: The force table's sensor.
        geometry: Nominal geometry (the watched motions' kinematics), or None for a channel
            that only sends the caller's set points (the tracing loop's).
        kinematics: The algorithm's command/measure for the park (default: nominal; required
            without a geometry).
        watch_limit_n: Largest |F| (3-D) a watched motion may meet [N] (the watchdog's 27 oz).
        on_waiting: Called with one sentence when a set point has waited WAITING_AFTER_S for
            the controller (e.g. print), or None.

    Attributes:
        peak_n: Largest |F| (3-D) read through the channel [N].
        sends: Set points sent.
    """

    def __init__(self, arm: Arm, sensor: ForceSensor, *, geometry: ArmGeometry | None,
                 kinematics: Kinematics | None = None, watch_limit_n: float = DEFAULT_WATCHDOG_N,
                 on_waiting: Callable[[str], None] | None = None) -> None:
        self.arm, self.sensor, self._nominal = arm, sensor, geometry
        if kinematics is None and geometry is None:
            raise ForcetraceError("a motion channel needs a geometry or the algorithm's kinematics")
        self.kinematics: Kinematics = kinematics or NominalKinematics(self.geometry)
        self.watch_limit_n = float(watch_limit_n)
        self.on_waiting = on_waiting
        self.peak_n = 0.0
        self.sends = 0

    @property
    def geometry(self) -> ArmGeometry:
        """The nominal geometry of the watched motions.

        Raises:
            ForcetraceError: this channel was made without one (the tracing loop's).
        """
        if self._nominal is None:
            raise ForcetraceError("this motion channel sends only the algorithm's set points "
                                  "(it has no nominal geometry for watched motions)")
        return self._nominal

    @classmethod
    def of(cls, ws: Workstation, **options: Any) -> MotionChannel:
        """The channel of a workstation's arm and sensor, with its nominal geometry."""
        return cls(ws.arm, ws.sensor, geometry=ws.nominal_geometry, **options)

    # -- the device calls (the only ones in the package) ------------------------------------

    def send(self, q_rad: np.ndarray) -> None:
        """Send one set point q (5,) [rad] and wait for the motion to end.

        Raises:
            SafetyViolation: the envelope refused it (nothing sent).
            ControllerLocked: the controller locked up.
        """
        self.sends += 1
        if self.on_waiting is None:
            self.arm.move(q_rad)
            return
        notice = threading.Timer(WAITING_AFTER_S, self.on_waiting, args=(
            f"waiting for the arm controller to answer (no reply for {WAITING_AFTER_S:.0f} s)",))
        notice.daemon = True
        notice.start()
        try:
            self.arm.move(q_rad)
        finally:
            notice.cancel()

    def reset(self) -> None:
        """Clear a lock-up (the arm stays where it stalled)."""
        self.arm.reset()

    def joints(self) -> np.ndarray:
        """The joint sensors, (5,) [rad]."""
        return self.arm.joints()

    def read(self) -> ForceReading:
        """One sample of the force sensor (raises what the sensor raises)."""
        reading = self.sensor.read()
        self._note_peak(reading)
        return reading

    def read_monitored(self, monitor: ForceMonitor, *,
                       position_m: np.ndarray | None = None) -> ForceReading:
        """One reading through a trace's fault monitor (`ForceMonitor.read`)."""
        reading = monitor.read(self.sensor, position_m=position_m)
        self._note_peak(reading)
        return reading

    def _note_peak(self, reading: ForceReading) -> None:
        self.peak_n = max(self.peak_n, float(np.linalg.norm(reading.force)))

    def to_base(self, reading: ForceReading) -> np.ndarray:
        """A reading's force in the base frame, (3,) [N]."""
        return np.asarray(self.sensor.R_base_sensor @ reading.force, dtype=float)

    def force_base_n(self) -> np.ndarray | None:
        """The force now, (3,) [N] in the base frame, or None if the sensor cannot say (not
        initialised, or failing)."""
        try:
            return self.to_base(self.read())
        except ForcetraceError:
            return None

    @property
    def watch_armed(self) -> bool:
        """True if the sensor can be read (initialised)."""
        try:
            self.read()
        except SensorNotInitialised:
            return False
        return True

    def tip_m(self) -> np.ndarray | None:
        """Where the kinematics measures the probe, (3,) [m], or None if the arm cannot say."""
        try:
            return np.asarray(self.kinematics.measure(self.joints()), dtype=float)
        except ForcetraceError:
            return None

    # -- lock-ups and the jam rule ----------------------------------------------------------

    def send_retrying(self, q_rad: np.ndarray, *, retries: int,
                      on_lockup: Callable[[ControllerLocked], None],
                      before_retry: Callable[[], None] | None = None) -> ControllerLocked | None:
        """The lock-up retries: send q (5,) [rad]; after a lock-up hand it to on_lockup (which
        resets and judges it, `unlock`, and raises to end the job on a jam), then send q again,
        up to `retries` times (`before_retry` is called before each, e.g. the abort poll).

        Returns:
            None once q was sent; the last lock-up if the controller locked up retries + 1
            times (on_lockup was called for all but that one).
        """
        attempt = 0
        while True:
            try:
                self.send(q_rad)
                return None
            except ControllerLocked as error:
                if attempt == retries:
                    return error
                on_lockup(error)
            attempt += 1
            if before_retry is not None:
                before_retry()

    def unlock(self, f_before_n: np.ndarray | None, *, config: TraceConfig,
               monitor: ForceMonitor | None = None) -> tuple[bool, np.ndarray | None]:
        """Reset after a lock-up and judge it: (jam?, the force now (3,) [N] in the base frame,
        or None if the sensor cannot say).

        A jam (`TraceConfig.is_jam`) is the probe pressed into something: the full force after
        the reset past contact and risen since the last reading before the lock-up (f_before_n,
        (3,) [N] or None), on all three axes, so pressing down on a part's top counts.
        """
        self.reset()
        try:
            reading = self.read_monitored(monitor) if monitor is not None else self.read()
            f_now: np.ndarray | None = self.to_base(reading)
        except ForcetraceError:  # not yet initialised (on the way to SAFE), or failing
            f_now = None
        now = 0.0 if f_now is None else float(np.linalg.norm(f_now))
        before = 0.0 if f_before_n is None else float(np.linalg.norm(f_before_n))
        return config.is_jam(now, before), f_now

    # -- watched motion ---------------------------------------------------------------------

    def watch(self, limit_n: float | None = None) -> None:
        """Read once; raise ForceLimit if |F| (3-D) is over limit_n [N] (default: the watch's
        limit); nothing if the sensor cannot be read."""
        limit = self.watch_limit_n if limit_n is None else float(limit_n)
        f = self.force_base_n()
        if f is None:
            return
        magnitude = float(np.linalg.norm(f))
        if magnitude > limit:
            raise ForceLimit(f"the probe met {_oz(magnitude)} (it pressed on something)",
                             f_base_n=f, limit=f"<= {_oz(limit)}")

    def follow(self, q_path: np.ndarray, *, should_abort: Abort | None = None,
               watched: bool = True, limit_n: float = FREE_LIMIT_N) -> bool:
        """Send set points (k, 5) [rad], all checked against the envelope first, the force
        watched after each (`watch` at limit_n [N], default the free-motion limit, raised by
        the force already on the probe when the motion starts, so a motion may leave a
        contact it starts in); False if `should_abort` stopped it between two.

        Raises:
            SafetyViolation: a set point leaves the envelope (nothing moved).
            ForceLimit, ControllerLocked: the motion met too much force or jammed (the arm
                stands where it stopped: `stop_safely` next).
        """
        q_path = np.atleast_2d(np.asarray(q_path, dtype=float))
        check_path(self.arm, q_path)
        if watched:
            f_start = self.force_base_n()
            limit_n += 0.0 if f_start is None else float(np.linalg.norm(f_start))
        for i, q in enumerate(q_path):
            if i and should_abort is not None and should_abort():
                return False
            self.send(q)
            if watched:
                self.watch(limit_n)
        return True

    def watched_line(self, p_from_m: np.ndarray, p_to_m: np.ndarray, *,
                     safe_z_m: float) -> np.ndarray:
        """Set points (k, 3) [m] of the straight line p_from -> p_to, ending at p_to:
        LINE_STEP_M apart at or above safe_z_m, WATCH_STEP_M apart below it (near the part)."""
        a, b = np.asarray(p_from_m, dtype=float), np.asarray(p_to_m, dtype=float)
        za, zb, z = float(a[2]), float(b[2]), float(safe_z_m) - 1e-4
        if min(za, zb) >= z:
            return line_path(a, b, max_step_m=LINE_STEP_M)
        if max(za, zb) <= z:
            return line_path(a, b, max_step_m=WATCH_STEP_M)
        cross = a + (b - a) * (float(safe_z_m) - za) / (zb - za)  # where the line passes safe_z
        if za > zb:  # coming down: coarse to the safe height, fine below it
            return np.vstack([line_path(a, cross, max_step_m=LINE_STEP_M),
                              line_path(cross, b, max_step_m=WATCH_STEP_M)])
        return np.vstack([line_path(a, cross, max_step_m=WATCH_STEP_M),
                          line_path(cross, b, max_step_m=LINE_STEP_M)])

    def line_to(self, p_to_m: np.ndarray, *, safe_z_m: float,
                should_abort: Abort | None = None) -> bool:
        """Move the tip along a straight line to p (3,) [m], watched (`watched_line`).

        Raises:
            Unreachable: a point of the line is (before anything moves).
        """
        here = forward(self.joints(), self.geometry)
        path = self.watched_line(here, np.asarray(p_to_m, dtype=float), safe_z_m=safe_z_m)
        return self.follow(inverse(path, self.geometry), should_abort=should_abort)

    def travel(self, q_target: np.ndarray, *, safe_z_m: float,
               should_abort: Abort | None = None) -> bool:
        """Joint-space steps to q (5,) [rad], watched (`go_over` is the way across the table):
        at most MAX_JOINT_STEP_RAD each, and short enough that the tip moves at most
        LINE_STEP_M between two readings at or above safe_z_m [m], WATCH_STEP_M below it.

        Raises:
            Unreachable: q is outside the joint limits (nothing moved).
        """
        q_target = np.asarray(q_target, dtype=float)
        check_limits(q_target, self.geometry)
        q_path = joint_path(self.joints(), q_target, max_step_rad=MAX_JOINT_STEP_RAD)
        return self.follow(self._watched_joint_path(q_path, safe_z_m), should_abort=should_abort)

    def _watched_joint_path(self, q_path: np.ndarray, safe_z_m: float) -> np.ndarray:
        """q_path (k, 5) [rad] from where the arm is, each step split into equal joint steps
        until the tip moves at most LINE_STEP_M per step where the step starts and ends at or
        above safe_z_m, WATCH_STEP_M otherwise (the tip's path between set points is not
        straight, so the split is checked, and doubled until it holds)."""
        q_prev = self.joints()
        out: list[np.ndarray] = []
        for q in np.atleast_2d(q_path):
            ends = forward(np.vstack([q_prev, q]), self.geometry)
            high = float(np.min(ends[:, 2])) >= safe_z_m - 1e-4
            limit = LINE_STEP_M if high else WATCH_STEP_M
            n = max(1, int(np.ceil(float(np.linalg.norm(ends[1] - ends[0])) / limit)))
            while True:
                pieces = q_prev + np.outer(np.arange(1, n + 1) / n, q - q_prev)
                tips = forward(np.vstack([q_prev, pieces]), self.geometry)
                if float(np.max(np.linalg.norm(np.diff(tips, axis=0), axis=1))) <= limit or n > 4096:
                    break
                n *= 2
            out.extend(pieces)
            q_prev = q
        return np.array(out)

    def go_over(self, p_to_m: np.ndarray, *, safe_z_m: float,
                should_abort: Abort | None = None) -> bool:
        """The safe point-to-point move to p (3,) [m]: straight up to safe_z_m (if below it),
        straight across at that height to above p, straight down to p, every set point checked
        before the first is sent and watched (`watched_line`). A target at or above the safe
        height is reached by the straight line (up or across, then down never needed).

        Raises:
            Unreachable: a point of the path is (before anything moves).
        """
        target = np.asarray(p_to_m, dtype=float)
        here = forward(self.joints(), self.geometry)
        high = max(float(safe_z_m), float(here[2]))
        corners = [here, np.array([here[0], here[1], high]), np.array([target[0], target[1], high]), target]
        legs = [self.watched_line(a, b, safe_z_m=safe_z_m) for a, b in zip(corners, corners[1:])
                if np.linalg.norm(b - a) > 1e-9]
        if not legs:
            return True
        return self.follow(inverse(np.vstack(legs), self.geometry), should_abort=should_abort)

    # -- tracing moves in or near contact ---------------------------------------------------

    def bounded(self, p_from_m: np.ndarray | None, p_to_m: np.ndarray) -> Iterator[np.ndarray]:
        """The set points (3,) [m] a tracing move from p_from to p_to is sent as: p_to alone
        if it is at most CONTACT_STEP_M long (or p_from is unknown), else equal sub-steps of at
        most CONTACT_SUB_STEP_M ending at p_to (the caller reads the force between them)."""
        p_to_m = np.asarray(p_to_m, dtype=float)
        if p_from_m is None or float(np.linalg.norm(p_to_m - p_from_m)) <= CONTACT_STEP_M:
            yield p_to_m
            return
        yield from line_path(np.asarray(p_from_m, dtype=float), p_to_m, max_step_m=CONTACT_SUB_STEP_M)

    # -- stopping ---------------------------------------------------------------------------

    def stop_safely(self, *, lift_z_m: float, f_hint_n: np.ndarray | None = None) -> StopReport:
        """Reset the controller, back off along -F, lift to lift_z_m [m]; never raises for a
        motion.

        Args:
            lift_z_m: Height to lift the probe centre to [m].
            f_hint_n: The force that stopped the motion, (3,) [N] base frame, if known (used
                when the sensor cannot say).
        """
        try:
            self.reset()
            q = self.joints()
        except ForcetraceError as error:
            return StopReport(False, 0.0, None, f"the arm does not answer after a reset ({error}); "
                              "check its power and cable, then run SAFE")
        f = self.force_base_n()
        f = f if f is not None else f_hint_n
        force = 0.0 if f is None else float(np.linalg.norm(f))
        touching = f is not None and float(np.hypot(f[0], f[1])) > UNLOADED_N
        here = np.asarray(self.kinematics.measure(q), dtype=float)
        path = park_path(here, f if touching else None, lift_z_m=lift_z_m)
        path = path[np.linalg.norm(path - here, axis=1) > 1e-6]  # under load it cannot settle in place
        try:
            for p in path:
                self.send(self.kinematics.command(p))
        except ForcetraceError as error:
            try:
                self.reset()
            except ForcetraceError:
                pass
            tip = self.tip_m()
            return StopReport(False, force, tip, f"could not back off and lift ({error}); the arm "
                              f"is reset and stands at {_mm(tip)}: move it clear by hand or with MOVE")
        parked = self.is_parked(lift_z_m=lift_z_m)
        tip = self.tip_m()
        text = (f"the controller was reset, the probe {'backed off 3 mm and ' if touching else ''}"
                f"lifted to {_mm(tip)}")
        return StopReport(parked, force, tip, text)

    def is_parked(self, *, lift_z_m: float) -> bool:
        """True if the controller answers, the probe is at lift_z_m (within LIFT_TOLERANCE_M)
        and, if the sensor can be read, less than UNLOADED_N (3-D) presses on it."""
        tip = self.tip_m()
        if tip is None or tip[2] < lift_z_m - LIFT_TOLERANCE_M:
            return False
        f = self.force_base_n()
        return f is None or float(np.linalg.norm(f)) < UNLOADED_N

    def lift_reachable(self, p_base_m: np.ndarray, *, safe_z_m: float) -> np.ndarray:
        """The point straight above p (3,) [m] at safe_z_m, or as high as is reachable."""
        low, high = float(p_base_m[2]), float(safe_z_m)
        target = np.array([p_base_m[0], p_base_m[1], high])
        for _ in range(12):
            try:
                inverse(target, self.geometry)
                return target
            except Unreachable:
                target[2] = high = 0.5 * (low + high)
        return np.asarray(p_base_m, dtype=float)


def stopped_text(error: BaseException, report: StopReport, target_m: np.ndarray) -> str:
    """One sentence: why a watched motion towards target (3,) [m] stopped and what was done."""
    if isinstance(error, ForceLimit):
        force = float(np.linalg.norm(np.asarray(error.f_base_n)))
        what = f"the probe pressed on something with {_oz(force)} (the watch stops at {error.limit})"
    elif isinstance(error, ControllerLocked):
        what = "the arm jammed (its drives saturated against something)"
    else:
        what = str(error)
    advice = ("HERE shows where it is; choose a target clear of the object" if report.parked
              else "check the arm before the next command (RESET tries again)")
    return f"motion stopped on the way to {_mm(target_m)}: {what}; {report.text}. {advice}"
