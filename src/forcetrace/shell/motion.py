"""Safe arm motions the shell composes: joint travel in short steps, straight lines, SAFE,
backing off the object.

The controller has no trajectory generator (paper, MOVE) and drives each joint as a step, so a
long move's tip path is not straight and can sweep into the table or jam. The shell therefore
breaks every long motion into short set points (MAX_JOINT_STEP_RAD, or LINE_STEP_M along a
straight line), checks them all before the first is sent, and polls Ctrl-X between them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from forcetrace.errors import ControllerLocked, ForceLimit, ForcetraceError, SensorNotInitialised, Unreachable
from forcetrace.kinematics import check_limits, forward, inverse
from forcetrace.safety import check_path
from forcetrace.safety.stop import ForceWatch, StopReport, stop_safely
from forcetrace.motion import LINE_STEP_M, MAX_JOINT_STEP_RAD, joint_path, line_path
from forcetrace.parking import backed_off, touching
from forcetrace.shell.context import ShellContext
from forcetrace.units import NEWTONS_PER_OZF

Abort = Callable[[], bool]


def _never() -> bool:
    return False


def tip_position(ctx: ShellContext) -> np.ndarray:
    """Where the tool tip is now (nominal forward kinematics of the joint sensors), (3,) [m]."""
    return forward(ctx.ws.arm.joints(), ctx.geometry)


def travel(ctx: ShellContext, q_target: np.ndarray, *, should_abort: Abort = _never) -> bool:
    """Move to joint angles q (5,) [rad] in joint-space steps of at most MAX_JOINT_STEP_RAD.

    Returns:
        False if Ctrl-X stopped it between two steps (the arm stands at the last one).

    Raises:
        Unreachable: q is outside the joint limits (nothing moved).
    """
    q_target = np.asarray(q_target, dtype=float)
    check_limits(q_target, ctx.geometry)
    return _follow(ctx, joint_path(ctx.ws.arm.joints(), q_target, max_step_rad=MAX_JOINT_STEP_RAD),
                   should_abort)


def line_to(ctx: ShellContext, p_target: np.ndarray, *, should_abort: Abort = _never) -> bool:
    """Move the tip along a straight line to p (3,) [m], set points LINE_STEP_M apart.

    Returns:
        False if stopped by Ctrl-X. Raises Unreachable, before moving, if any point is.
    """
    path = line_path(tip_position(ctx), p_target, max_step_m=LINE_STEP_M)
    return _follow(ctx, inverse(path, ctx.geometry), should_abort)


class MotionStopped(ForcetraceError):
    """A shell motion ended early on a jam or the force watch; the arm was stopped safely."""


def _follow(ctx: ShellContext, q_path: np.ndarray, should_abort: Abort, *,
            watched: bool = True) -> bool:
    """Send set points (k, 5) [rad], checked first; each watched for force (`watch`).

    A jam or too much force is never a dead end: the arm is reset, backed off along -F and
    lifted (`forcetrace.safety.stop.stop_safely`) and MotionStopped says what happened.
    """
    check_path(ctx.ws.arm, q_path)  # the safety envelope, before anything moves
    watch = arm_watch(ctx) if watched else None
    for i, q in enumerate(q_path):
        if i and should_abort():
            return False
        try:
            ctx.ws.arm.move(q)
            if watch is not None:
                watch()
        except (ControllerLocked, ForceLimit) as error:
            if not watched:
                raise
            report = stop(ctx, f_hint_n=getattr(error, "f_base_n", None))
            raise MotionStopped(_stopped_text(error, report, forward(q, ctx.geometry))) from None
    return True


def arm_watch(ctx: ShellContext) -> ForceWatch | None:
    """The force watch for a motion; initialises and biases the sensor first if it is not yet
    and the probe is at the safe height (nothing on the table is that tall). None if the
    sensor cannot watch (not initialised and the probe is low: a jam is still recovered)."""
    watch = ForceWatch(ctx.ws.sensor)
    if watch.armed:
        return watch
    if tip_position(ctx)[2] < ctx.config.safe_p_base_m[2] - 1e-3:
        return None
    ctx.ws.sensor.initialise()
    ctx.ws.sensor.bias()
    print("force watch on: force controller initialised and biased at the safe height")
    return watch


def stop(ctx: ShellContext, *, f_hint_n: np.ndarray | None = None) -> StopReport:
    """Reset the controller, back off along -F, lift to the safe height (never raises)."""
    return stop_safely(ctx.ws.arm, ctx.ws.sensor, ctx.geometry,
                       lift_z_m=ctx.config.safe_p_base_m[2], f_hint_n=f_hint_n)


def _stopped_text(error: BaseException, report: StopReport, target_m: np.ndarray) -> str:
    if isinstance(error, ForceLimit):
        force_oz = float(np.linalg.norm(np.asarray(error.f_base_n))) / NEWTONS_PER_OZF
        what = f"the probe pressed on something with {force_oz:.1f} oz (the watch stops at {error.limit})"
    else:
        what = "the arm jammed (its drives saturated against something)"
    where = "x " + ", y ".join(f"{1e3 * v:.1f}" for v in target_m[:2]) + f", z {1e3 * target_m[2]:.1f} mm"
    advice = ("HERE shows where it is; choose a target clear of the object" if report.parked
              else "check the arm before the next command (RESET tries again)")
    return f"motion stopped on the way to {where}: {what}; {report.text}. {advice}"


def go_safe(ctx: ShellContext, *, should_abort: Abort = _never) -> bool:
    """SAFE: straight up to the safe height if below it, then over to the safe position.

    Returns:
        False if stopped by Ctrl-X on the way.
    """
    q_safe = inverse(np.asarray(ctx.config.safe_p_base_m, dtype=float), ctx.geometry)
    here = tip_position(ctx)
    if here[2] < ctx.config.safe_p_base_m[2] - 1e-4:
        if not lift(ctx, here, should_abort=should_abort) or should_abort():
            return False
    return travel(ctx, q_safe, should_abort=should_abort)


def lift(ctx: ShellContext, p_base_m: np.ndarray, *, should_abort: Abort = _never) -> bool:
    """Straight up from p to the safe height; where that is out of reach, as high as it can."""
    low, high = float(p_base_m[2]), float(ctx.config.safe_p_base_m[2])
    target = np.array([p_base_m[0], p_base_m[1], high])
    for _ in range(12):
        try:
            inverse(target, ctx.geometry)
            return line_to(ctx, target, should_abort=should_abort)
        except Unreachable:
            target[2] = high = 0.5 * (low + high)
    return True


def retreat(ctx: ShellContext, *, f_xy_hint: np.ndarray | None = None) -> None:
    """Park safely after an abort: reset a locked controller, back off the object, lift.

    Backs off `forcetrace.parking.BACK_OFF_M` against the sensed contact force (or `f_xy_hint`,
    (2,) [N] in the base frame, when the sensor cannot tell), then goes straight up to the safe
    height (`lift`: as high as it can where that is out of reach).
    """
    if _locked(ctx):
        ctx.ws.arm.reset()
    here = tip_position(ctx)
    f_xy = _contact_force_xy(ctx)
    f_xy = f_xy if f_xy is not None else f_xy_hint
    try:
        if f_xy is not None and np.hypot(*f_xy) > 0:
            away = backed_off(here, f_xy)
            line_to(ctx, away)
            here = away
        lift(ctx, here)
    except MotionStopped as stopped:  # already reset, backed off and lifted: say so
        print(f"warning: {stopped}")


def _locked(ctx: ShellContext) -> bool:
    try:
        ctx.ws.arm.joints()
    except ControllerLocked:
        return True
    return False


def _contact_force_xy(ctx: ShellContext) -> np.ndarray | None:
    """The contact force in the base xy plane (2,) [N] if the probe touches, else None."""
    try:
        reading = ctx.ws.sensor.read()
    except SensorNotInitialised:
        return None
    f_xy = (ctx.ws.sensor.R_base_sensor @ reading.force)[:2]
    return f_xy if touching(f_xy, ctx.config.f_contact_min_n) else None
