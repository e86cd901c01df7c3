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

from forcetrace.contour import TraceStatus
from forcetrace.errors import SafetyViolation, SensorFault, Unreachable
from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor
from forcetrace.motion import line_path
from forcetrace.parking import lift_path
from forcetrace.safety.monitor import ForceMonitor
from forcetrace.tracing.io import EventSink, PointSink, TraceIO
from forcetrace.tracing.recovery import Recovery
from forcetrace.tracing.result import TraceResult, TraceStopped
from forcetrace.tracing.stopping import StoppingCircle
from forcetrace.tracing.strategies import Algorithm


def run_algorithm(algorithm: Algorithm, arm: Arm, sensor: ForceSensor, clock: Clock, *,
                  start_xy_m: np.ndarray, approach_dir_xy: np.ndarray,
                  on_point: PointSink | None = None, on_event: EventSink | None = None,
                  should_abort: Callable[[], bool] | None = None,
                  monitor: ForceMonitor | None = None) -> TraceResult:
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
        initialise(io, algorithm, start)
        f_base = approach(io, direction)
        trace_contour(io, algorithm, f_base)
    except TraceStopped as stop:
        io.result.contour.status, io.result.message = stop.status, str(stop)
    except Unreachable as error:
        io.result.contour.status = TraceStatus.FAILED
        io.result.message = f"left the reachable workspace: {error}"
    except (SensorFault, SafetyViolation) as error:
        io.event("safe_stop", str(error))
        recovery.park()
        io.result.stopped_safely = True
        io.result.contour.status = TraceStatus.ABORTED
        io.result.message = f"stopped safely: {error}"
    except BaseException:  # a sink's, SystemExit, KeyboardInterrupt, a signal: never left pressing
        recovery.park()
        raise
    io.result.sim_time_s = clock.now() - t0
    if io.chatter.chatters and "chattered" not in io.result.message:
        io.result.message += f"; {io.chatter.sentence()}"
    if not io.result.stopped_safely:
        leave_object(io, recovery)
    algorithm.finisher.finish(io.result)
    return io.result


def initialise(io: TraceIO, algorithm: Algorithm, start_xy: np.ndarray) -> None:
    """SAFE position, sensor initialise + bias, then down to the start point (Figure 7).

    The long moves go as the algorithm's setup moves say (the paper's: short joint steps to
    SAFE, 5 mm line steps over to above the start); a probe below SAFE's height first rises
    straight up to it (`lift_first`), so no setup move crosses the table low; the descent beside
    the part always goes in short straight-line steps (`forcetrace.motion`).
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
    start = np.array([start_xy[0], start_xy[1], io.config.z_m])
    above = np.array([start_xy[0], start_xy[1], safe[2]])
    for p in np.vstack([algorithm.setup.over(safe, above), line_path(above, start)]):
        io.move_to(p)
    io.p_xy = np.asarray(start_xy, dtype=float)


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


def approach(io: TraceIO, direction_xy: np.ndarray) -> np.ndarray:
    """Step by approach_step_m until |F_xy| > F_contact_min (eq 70); returns F (3,) [N]."""
    c = io.config
    unit = direction_xy / np.linalg.norm(direction_xy)
    travelled = 0.0
    while travelled <= c.max_approach_m:
        io.check_abort()
        io.move_xy(io.p_xy + c.approach_step_m * unit)
        travelled += c.approach_step_m
        f_base = io.read()
        if np.hypot(f_base[0], f_base[1]) > c.f_contact_min_n:  # eq 70
            io.event("contact", "first contact")
            return f_base
    raise TraceStopped(TraceStatus.FAILED, f"no contact within {c.max_approach_m * 1e3:.0f} mm of the start")


def trace_contour(io: TraceIO, algorithm: Algorithm, f_base: np.ndarray) -> None:
    """The tracing phase (Figure 7) until the stopping rule (Figure 9) closes the contour."""
    c = io.config
    f_base = algorithm.finisher.start(io, f_base)
    f_base = algorithm.hold.start(io, f_base)
    stop = StoppingCircle(c.stop_radius_m)
    while len(io.result.contour) < c.max_points:
        io.check_abort()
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


def leave_object(io: TraceIO, recovery: Recovery) -> None:
    """After the trace: back off the object and lift to SAFE's height (`Recovery.park`), so the
    arm is never left pressing on the part. Not part of the trace's time or move count."""
    moves = io.result.moves
    recovery.park()
    io.result.moves = moves
