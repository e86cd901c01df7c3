"""The one tracing loop (paper, Figure 7), for every algorithm.

    initialise -> approach -> [finisher.start, hold.start] ->
        repeat: hold.hold -> record -> stopping circle? -> finisher.after_record -> stepper.step
                (a Loss -> loss.regain)
    -> finisher.finish

The algorithm's strategies (`forcetrace.tracing.strategies`) decide how to hold, step and regain
contact; the loop owns what no algorithm may change: the moves and reads through `TraceIO`
(kinematics, force monitor, watchdog, recording), the recoveries (`Recovery`), the stopping rule
(`StoppingCircle`), the safe stop and leaving the object backed off and lifted.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from forcetrace.arm.parking import lift_path
from forcetrace.arm.paths import line_path
from forcetrace.contour import TraceStatus
from forcetrace.errors import PluginFailed, SafetyViolation, SensorFault, Unreachable
from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor
from forcetrace.safety.monitor import ForceMonitor
from forcetrace.tracing.io import EventSink, PointSink, TraceIO
from forcetrace.tracing.recovery import DescentBlocked, Recovery
from forcetrace.tracing.result import TraceResult, TraceStopped
from forcetrace.tracing.stiffness import chatter_predicted, chatter_sentence
from forcetrace.tracing.stopping import StoppingCircle
from forcetrace.tracing.strategies import Algorithm


def run_algorithm(algorithm: Algorithm, arm: Arm, sensor: ForceSensor, clock: Clock, *,
                  start_xy_m: np.ndarray, approach_dir_xy: np.ndarray,
                  on_point: PointSink | None = None, on_event: EventSink | None = None,
                  should_abort: Callable[[], bool] | None = None,
                  monitor: ForceMonitor | None = None, start_known_clear: bool = False) -> TraceResult:
    """Trace the object on the force table with `algorithm`; the arm should be guarded.

    Args:
        algorithm: The strategies and parameters (a fresh one per trace).
        arm, sensor, clock: The workstation's devices.
        start_xy_m: Start of the approach, (2,) [m] in the base frame, clear of the object.
        approach_dir_xy: Direction of the approach, (2,), in the base frame (any length).
        on_point: Called with each point as it is recorded (e.g. to commit it to the library).
        on_event: Called with (kind, t_s, detail) for every counted event.
        should_abort: Polled before each set point and each point; True stops the trace as aborted.
        monitor: Reads the sensor through fault detection (default: one for config's F_jam).
        start_known_clear: The start is known to be clear of the part by more than one approach
            step (the table search's); otherwise the first approach step is a fine one.

    Returns:
        The contour (status complete, aborted or failed), event counts, moves, max force, time.

    Raises:
        BaseException: what a sink or a strategy raised (e.g. the `StoreError` of a point the
            library could not commit, `SystemExit`, `KeyboardInterrupt`), once the arm is backed
            off and lifted (`Recovery.park`).
    """
    io = TraceIO(arm, sensor, clock, config=algorithm.config, kinematics=algorithm.kinematics,
                 sensing=algorithm.sensing, monitor=monitor, on_point=on_point, on_event=on_event, should_abort=should_abort)
    recovery = Recovery.attach(io)
    start = np.asarray(start_xy_m, dtype=float)[:2]
    direction = np.asarray(approach_dir_xy, dtype=float)[:2]
    t0 = clock.now()
    try:
        moved_back = initialise(io, algorithm, start, direction=direction, recovery=recovery)
        f_base = approach_by(io, algorithm, direction, fine=moved_back, first_fine=not start_known_clear)
        trace_contour(io, algorithm, f_base)
    except TraceStopped as stop:
        io.result.contour.status, io.result.message = stop.status, str(stop)
    except Unreachable as error:
        io.result.contour.status = TraceStatus.FAILED
        io.result.message = f"left the reachable workspace: {error}"
    except (SensorFault, SafetyViolation, PluginFailed) as error:  # a plug-in's fault: parked too
        io.event("safe_stop", str(error))
        io.result.stopped_safely = recovery.park()
        io.result.contour.status = TraceStatus.ABORTED
        io.result.message = f"stopped safely: {error}"
    except BaseException:  # a sink's, SystemExit, KeyboardInterrupt, a signal: never left pressing
        recovery.park()
        raise
    io.result.sim_time_s = clock.now() - t0
    explain_chatter(io)
    if io.chatter.chatters and "chattered" not in io.result.message:
        io.result.message += f"; {io.chatter.sentence()}"
    if not io.result.stopped_safely:  # one meaning everywhere: ended early and left parked
        parked = leave_object(io, recovery)
        io.result.stopped_safely = parked and io.result.contour.status is not TraceStatus.COMPLETE
    algorithm.finisher.finish(io.result)
    return io.result


def initialise(io: TraceIO, algorithm: Algorithm, start_xy: np.ndarray, *,
               direction: np.ndarray | None = None, recovery: Recovery | None = None) -> bool:
    """SAFE position, sensor initialise + bias, then down to the start point (Figure 7).

    The long moves go as the algorithm's setup moves say (the paper's: short joint steps to
    SAFE, 5 mm line steps over to above the start); a probe below SAFE's height first rises
    straight up to it (`lift_first`), so no setup move crosses the table low; the descent beside
    the part always goes in short straight-line steps (`forcetrace.arm.paths`). A start on the part
    (the probe comes down on it: `descend`) is moved back against the approach `direction`, as
    often as it takes within max_approach_m.

    Returns:
        True if the start was moved back (the part is near: approach in fine steps).
    """
    safe = np.asarray(io.config.safe_p_base_m, dtype=float)
    q_now = io.arm.joints()
    if lift_first(io, q_now, float(safe[2])):
        q_now = io.arm.joints()
    for q in algorithm.setup.to_safe(q_now, io.kinematics.command(safe)):
        io.move_joints(q)
    io.p_last_good = safe
    io.sensor.initialise()
    io.sensor.bias()
    above = np.array([start_xy[0], start_xy[1], safe[2]])
    for p in algorithm.setup.over(safe, above):
        io.move_to(p)
    return descend(io, np.asarray(start_xy, dtype=float), direction, recovery)


def lift_first(io: TraceIO, q_now_rad: np.ndarray, safe_z_m: float) -> bool:
    """Straight up to safe_z_m [m] in short line steps if the probe (at joints q_now (5,)
    [rad]) is below it, before the sensor is biased (nothing to read yet, but nothing crosses
    the part either); True if it moved. Nothing at or above that height (the power-on pose,
    SAFE)."""
    here = io.kinematics.measure(q_now_rad)
    if float(here[2]) >= safe_z_m - 1e-4:
        return False
    for p in lift_path(here, lift_z_m=safe_z_m):
        io.move_to(p)
    return True


def descend(io: TraceIO, start_xy: np.ndarray, direction: np.ndarray | None,
            recovery: Recovery | None) -> bool:
    """From above start_xy (2,) [m] straight down to the tracing height; True if the start had
    to be moved back.

    If the probe comes down on the part (a lock-up with a force on it, `DescentBlocked`), it
    goes back up and over by back_off_m + the probe's clearance (2 x back_off_m) against
    `direction`, and down again, until it reaches the tracing height beside the part.

    Raises:
        TraceStopped: (safe stop) no clear start within max_approach_m back from start_xy.
    """
    c = io.config
    safe_z = float(c.safe_p_base_m[2])
    unit = None if direction is None else np.asarray(direction[:2], float) / np.hypot(*direction[:2])
    shift_m = 2.0 * c.back_off_m
    tries = 1 if unit is None or recovery is None else int(c.max_approach_m // shift_m) + 1
    for attempt in range(tries):
        xy = start_xy if unit is None else start_xy - attempt * shift_m * unit
        above, down = np.array([xy[0], xy[1], safe_z]), np.array([xy[0], xy[1], c.z_m])
        path = line_path(above, down)
        if attempt and io.p_last_good is not None:  # over from above the blocked start
            path = np.vstack([line_path(io.p_last_good, above), path])
        if recovery is not None:
            recovery.descending = True
        try:
            for p in path:
                io.move_to(p)
        except DescentBlocked as blocked:
            io.event("start_on_part", f"{blocked}: the start is on the part; moved it "
                     f"{shift_m * 1e3:.1f} mm back against the approach")
            for p in lift_path(io.p_last_good if io.p_last_good is not None else above, lift_z_m=safe_z):
                io.move_to(p)
            continue
        finally:
            if recovery is not None:
                recovery.descending = False
        io.p_xy = np.asarray(xy, dtype=float)
        return attempt > 0
    reason = (f"the probe comes down on the part everywhere within {c.max_approach_m * 1e3:.0f} mm "
              "back from the start")
    if recovery is None:  # not reached: only a recovery raises DescentBlocked
        raise TraceStopped(TraceStatus.FAILED, reason)
    recovery.stop_safely(reason)


def approach(io: TraceIO, direction_xy: np.ndarray, *, fine: bool = False,
             first_fine: bool = False) -> np.ndarray:
    """Step by approach_step_m (fine: reapproach_step_m; first_fine: the first step only)
    until |F_xy| > F_contact_min (eq 70); returns F (3,) [N].

    Contact already on the first step means the start was touching the part (the descent
    brought the probe down against its side): the probe backs off along -F by back_off_m and
    approaches again in fine steps along F, so the first contact stays within the band
    instead of a whole step past it.
    """
    c = io.config
    step_m = c.reapproach_step_m if fine or first_fine else c.approach_step_m
    unit = direction_xy / np.linalg.norm(direction_xy)
    travelled = 0.0
    while travelled <= c.max_approach_m:
        io.check_abort()
        io.move_xy(io.p_xy + step_m * unit)
        travelled += step_m
        f_base = io.read()
        magnitude = float(np.hypot(f_base[0], f_base[1]))
        first = travelled <= step_m + 1e-12
        step_m = c.reapproach_step_m if fine else c.approach_step_m
        if magnitude > c.f_contact_min_n and first and not fine:
            io.event("start_on_part", "contact on the first approach step: backed off, "
                     "approaching again in fine steps")
            toward = f_base[:2] / magnitude
            io.move_xy(io.p_xy - c.back_off_m * toward)
            return approach(io, toward, fine=True)
        if magnitude > c.f_contact_min_n:  # eq 70
            io.event("contact", "first contact")
            return f_base
    raise TraceStopped(TraceStatus.FAILED, f"no contact within {c.max_approach_m * 1e3:.0f} mm of the start")


def approach_by(io: TraceIO, algorithm: Algorithm, direction_xy: np.ndarray, *, fine: bool = False,
                first_fine: bool = False) -> np.ndarray:
    """The algorithm's own approach rule (`strategies.ApproachRule`), else `approach` (with its
    fine and first_fine); returns F (3,) [N]."""
    rule = algorithm.approach
    if rule is None:
        return approach(io, direction_xy, fine=fine, first_fine=first_fine)
    f_base = rule.approach(io, direction_xy / np.linalg.norm(direction_xy))
    if f_base is None:
        raise TraceStopped(TraceStatus.FAILED, "no contact: the approach rule found nothing")
    io.event("contact", "first contact")
    return np.asarray(f_base, dtype=float)


def check_budget(io: TraceIO) -> None:
    """End the trace as failed once it has sent more set points than config.max_moves."""
    budget = io.config.max_moves
    if budget is not None and io.result.moves > budget:
        raise TraceStopped(TraceStatus.FAILED, f"step budget used up: {io.result.moves} moves of {budget}")


def trace_contour(io: TraceIO, algorithm: Algorithm, f_base: np.ndarray) -> None:
    """The tracing phase (Figure 7) until the stopping rule (Figure 9) closes the contour."""
    c = io.config
    f_base = algorithm.finisher.start(io, f_base)
    f_base = algorithm.hold.start(io, f_base)
    stop = algorithm.stopping or StoppingCircle(c.stop_radius_m)
    while len(io.result.contour) < c.max_points:
        io.check_abort()
        check_budget(io)
        f_base = algorithm.hold.hold(io, f_base)
        point = io.record(f_base)
        if stop.closes(point.p_base_m[:2]):
            io.result.contour.status = TraceStatus.COMPLETE
            io.result.message = "closed: back in the stopping circle"
            return
        f_base = algorithm.finisher.after_record(io, point, f_base)
        step = algorithm.stepper.step(io, f_base)
        if isinstance(step, np.ndarray):
            f_base = step
        else:
            io.event("loss")
            f_base = algorithm.loss.regain(io, step)
    raise TraceStopped(TraceStatus.FAILED, f"not closed after {c.max_points} points")


def explain_chatter(io: TraceIO) -> None:
    """Put the measured stiffness into the result; a trace that did not close although the
    paper's chatter test predicts chatter says so in its message (`tracing.stiffness`)."""
    result, gauge = io.result, io.stiffness
    result.stiffness_n_per_m, result.stiffness_is_bound = gauge.stiffness_n_per_m, gauge.is_lower_bound
    k = result.stiffness_n_per_m
    if k is not None and result.contour.status is not TraceStatus.COMPLETE and chatter_predicted(k, io.config):
        result.message += "; " + chatter_sentence(k, io.config, lower_bound=result.stiffness_is_bound)


def leave_object(io: TraceIO, recovery: Recovery) -> bool:
    """After the trace: back off the object and lift to SAFE's height (`Recovery.park`), so the
    arm is never left pressing on the part; whether it went. Not part of the trace's time or
    move count."""
    moves = io.result.moves
    parked = recovery.park()
    io.result.moves = moves
    return parked
