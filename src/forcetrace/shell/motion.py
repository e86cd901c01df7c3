"""Safe arm motions the shell composes, all through the session's motion channel
(`forcetrace.channel.MotionChannel`): the safe point-to-point move, joint travel at the safe
height, straight lines, SAFE, backing off the object, the park on leaving.

The controller has no trajectory generator (paper, MOVE) and drives each joint as a step, so a
long move's tip path is not straight and can sweep into the part. MOVE therefore rises to the
safe height first, crosses at that height and comes straight down (`MotionChannel.go_over`);
every set point is checked before the first is sent, the force (3-D) is read after each (short
steps below the safe height), and Ctrl-X is polled between them. A motion that meets force or
jams is stopped safely (reset, back off, lift) and `MotionStopped` says what happened.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from forcetrace.arm.kinematics import forward, inverse
from forcetrace.arm.parking import backed_off, touching
from forcetrace.channel import MotionChannel, StopReport, stopped_text
from forcetrace.errors import ControllerLocked, ForceLimit, ForcetraceError
from forcetrace.shell.context import ShellContext
from forcetrace.tracing.search import DEFAULT_PATTERN

Abort = Callable[[], bool]


def _never() -> bool:
    return False


def _waiting(text: str) -> None:
    print(f"... {text}", flush=True)


def channel(ctx: ShellContext) -> MotionChannel:
    """The session's motion channel (it says when the controller keeps a move waiting)."""
    return MotionChannel(ctx.ws.arm, ctx.ws.sensor, geometry=ctx.geometry, on_waiting=_waiting)


def _safe_z(ctx: ShellContext) -> float:
    return float(ctx.config.safe_p_base_m[2])


def tip_position(ctx: ShellContext) -> np.ndarray:
    """Where the tool tip is now (nominal forward kinematics of the joint sensors), (3,) [m]."""
    return forward(ctx.ws.arm.joints(), ctx.geometry)


class MotionStopped(ForcetraceError):
    """A shell motion ended early on a jam or the force watch; the arm was stopped safely."""


def _watched(ctx: ShellContext, target_m: np.ndarray, motion: Callable[[MotionChannel], bool]) -> bool:
    """Run a channel motion; a jam or too much force is never a dead end: note where
    (``ctx.stopped_at_m``), stop safely and raise MotionStopped saying what happened (the force
    watch is armed first, `arm_watch`)."""
    link = channel(ctx)
    arm_watch(ctx, link)
    try:
        arrived = motion(link)
    except (ControllerLocked, ForceLimit) as error:
        report = stop(ctx, f_hint_n=getattr(error, "f_base_n", None))
        ctx.stopped_at_m = report.tip_m if report.tip_m is not None else target_m
        raise MotionStopped(stopped_text(error, report, target_m)) from None
    ctx.stopped_at_m = None
    return arrived


def move_to(ctx: ShellContext, p_target: np.ndarray, *, should_abort: Abort = _never) -> bool:
    """MOVE: the safe point-to-point move to p (3,) [m] (`MotionChannel.go_over`: up to the
    safe height, across, straight down), never sweeping the probe through the part.

    Returns:
        False if Ctrl-X stopped it between two set points.

    Raises:
        Unreachable: a point of the path is (nothing moved).
    """
    p = np.asarray(p_target, dtype=float)
    return _watched(ctx, p, lambda link: link.go_over(p, safe_z_m=_safe_z(ctx), should_abort=should_abort))


def travel(ctx: ShellContext, q_target: np.ndarray, *, should_abort: Abort = _never) -> bool:
    """Move to joint angles q (5,) [rad] in watched joint-space steps (CORRECT, ZERO: moves at
    the safe height or of the wrist only).

    Returns:
        False if Ctrl-X stopped it between two steps (the arm stands at the last one).

    Raises:
        Unreachable: q is outside the joint limits (nothing moved).
    """
    q = np.asarray(q_target, dtype=float)
    return _watched(ctx, forward(q, ctx.geometry),
                    lambda link: link.travel(q, safe_z_m=_safe_z(ctx), should_abort=should_abort))


def line_to(ctx: ShellContext, p_target: np.ndarray, *, should_abort: Abort = _never) -> bool:
    """Move the tip along a straight line to p (3,) [m], watched (short steps below the safe
    height).

    Returns:
        False if stopped by Ctrl-X. Raises Unreachable, before moving, if any point is.
    """
    p = np.asarray(p_target, dtype=float)
    return _watched(ctx, p, lambda link: link.line_to(p, safe_z_m=_safe_z(ctx), should_abort=should_abort))


def outside_the_table(ctx: ShellContext, p_base_m: np.ndarray, away_xy: np.ndarray) -> np.ndarray:
    """Where the ray from p (3,) [m] along away_xy (2,) leaves the area parts lie in (the table
    search's: `forcetrace.tracing.search.DEFAULT_PATTERN` round the force-table origin, plus the probe
    radius), at p's height, (3,) [m]; p itself if it is outside already. Coming down there and
    then across to p at that height meets a part, if it stands in the way, on its side (where
    the probe is compliant and the watch stops it), never on its top."""
    pattern = DEFAULT_PATTERN
    reach = pattern.half_width_m + ctx.ws.probe_radius_m + pattern.clearance_m
    p = np.asarray(p_base_m, dtype=float)
    offset = p[:2] - np.asarray(ctx.ws.table_origin_m, dtype=float)[:2]
    unit = np.asarray(away_xy, dtype=float)[:2] / max(float(np.hypot(*away_xy[:2])), 1e-12)
    exits = [(np.sign(u) * reach - d) / u for u, d in zip(unit, offset) if abs(u) > 1e-12]
    distance = max(0.0, min(exits)) if exits else 0.0
    return np.array([*(p[:2] + distance * unit), p[2]])


def arm_watch(ctx: ShellContext, link: MotionChannel | None = None) -> bool:
    """Arm the force watch for a motion: initialise and bias the sensor first if it is not yet
    and the probe is at the safe height (nothing on the table is that tall). False if the sensor
    cannot watch (not initialised and the probe is low: a jam is still recovered)."""
    link = link or channel(ctx)
    if link.watch_armed:
        return True
    if tip_position(ctx)[2] < _safe_z(ctx) - 1e-3:
        return False
    ctx.ws.sensor.initialise()
    ctx.ws.sensor.bias()
    print("force watch on: force controller initialised and biased at the safe height")
    return True


def stop(ctx: ShellContext, *, f_hint_n: np.ndarray | None = None) -> StopReport:
    """Reset the controller, back off along -F, lift to the safe height (never raises)."""
    return channel(ctx).stop_safely(lift_z_m=_safe_z(ctx), f_hint_n=f_hint_n)


def go_safe(ctx: ShellContext, *, should_abort: Abort = _never) -> bool:
    """SAFE: straight up to the safe height if below it, then across to the safe position.

    Returns:
        False if stopped by Ctrl-X on the way.
    """
    safe = np.asarray(ctx.config.safe_p_base_m, dtype=float)
    here = tip_position(ctx)
    if here[2] < safe[2] - 1e-4:
        if not lift(ctx, here, should_abort=should_abort) or should_abort():
            return False
    return travel(ctx, inverse(safe, ctx.geometry), should_abort=should_abort)


def lift(ctx: ShellContext, p_base_m: np.ndarray, *, should_abort: Abort = _never) -> bool:
    """Straight up from p to the safe height; where that is out of reach, as high as it can."""
    target = channel(ctx).lift_reachable(p_base_m, safe_z_m=_safe_z(ctx))
    return line_to(ctx, target, should_abort=should_abort)


def retreat(ctx: ShellContext, *, f_xy_hint: np.ndarray | None = None) -> None:
    """Park safely after an abort: reset a locked controller, back off the object, lift.

    Backs off `forcetrace.arm.parking.BACK_OFF_M` against the sensed contact force (or `f_xy_hint`,
    (2,) [N] in the base frame, when the sensor cannot tell), then goes straight up to the safe
    height (`lift`: as high as it can where that is out of reach).
    """
    link = channel(ctx)
    try:
        link.joints()
    except ControllerLocked:
        link.reset()
    here = tip_position(ctx)
    f = link.force_base_n()
    f_xy = f[:2] if f is not None and touching(f, ctx.config.f_contact_min_n) else None
    f_xy = f_xy if f_xy is not None else f_xy_hint
    try:
        if f_xy is not None and np.hypot(*f_xy) > 0:
            away = backed_off(here, f_xy)
            line_to(ctx, away)
            here = away
        lift(ctx, here)
    except MotionStopped as stopped:  # already reset, backed off and lifted: say so
        print(f"warning: {stopped}")


def park_on_leaving(ctx: ShellContext) -> StopReport:
    """Before the session ends (QUIT, Ctrl-D, SIGTERM, SIGHUP): back off along -F if the probe
    presses on something, lift to the safe height (`MotionChannel.stop_safely`); no motion if
    it is already up there and unloaded. Never raises.

    A probe found low with the force controller not initialised (the session never biased it,
    or another program left the probe pressed) is judged by an unbiased reading: the table's
    weight is vertical, so its xy is the contact's direction. Once lifted (nothing on the
    probe) the sensor is biased, so the check that it is unloaded is honest.
    """
    link = channel(ctx)
    unbiased = not link.watch_armed and _low(ctx)
    if unbiased:
        try:
            ctx.ws.sensor.initialise()
        except ForcetraceError:
            unbiased = False
    report = link.stop_safely(lift_z_m=_safe_z(ctx))
    if not unbiased or report.tip_m is None:
        return report
    try:
        ctx.ws.sensor.bias()
    except ForcetraceError:
        return report
    return StopReport(link.is_parked(lift_z_m=_safe_z(ctx)), report.force_n, report.tip_m, report.text)


def _low(ctx: ShellContext) -> bool:
    """True if the probe is below the safe height (False if the arm cannot say)."""
    tip = channel(ctx).tip_m()
    return tip is not None and float(tip[2]) < _safe_z(ctx) - 1e-3
