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

from forcetrace.errors import ControllerLocked, SensorNotInitialised, Unreachable
from forcetrace.kinematics import check_limits, forward, inverse
from forcetrace.shell.context import ShellContext
from forcetrace.shell.stepped import MAX_STEP_RAD

BACK_OFF_M = 0.003
"""How far the probe backs away from the object, against the contact force, on an abort [m]."""

MAX_JOINT_STEP_RAD = MAX_STEP_RAD
"""Largest change of any joint in one set point of a joint-space travel [rad]."""

LINE_STEP_M = 0.005
"""Longest set-point spacing along a straight-line (Cartesian) motion [m]."""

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
    q_now = ctx.ws.arm.joints()
    steps = max(1, int(np.ceil(np.max(np.abs(q_target - q_now)) / MAX_JOINT_STEP_RAD)))
    return _follow(ctx, q_now + np.outer(np.arange(1, steps + 1) / steps, q_target - q_now),
                   should_abort)


def line_to(ctx: ShellContext, p_target: np.ndarray, *, should_abort: Abort = _never) -> bool:
    """Move the tip along a straight line to p (3,) [m], set points LINE_STEP_M apart.

    Returns:
        False if stopped by Ctrl-X. Raises Unreachable, before moving, if any point is.
    """
    p_target = np.asarray(p_target, dtype=float)
    p_now = tip_position(ctx)
    steps = max(1, int(np.ceil(np.linalg.norm(p_target - p_now) / LINE_STEP_M)))
    path = p_now + np.outer(np.arange(1, steps + 1) / steps, p_target - p_now)
    return _follow(ctx, inverse(path, ctx.geometry), should_abort)


def _follow(ctx: ShellContext, q_path: np.ndarray, should_abort: Abort) -> bool:
    for i, q in enumerate(q_path):
        if i and should_abort():
            return False
        ctx.ws.arm.move(q)
    return True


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

    Backs off BACK_OFF_M against the sensed contact force (or `f_xy_hint`, (2,) [N] in the
    base frame, when the sensor cannot tell), then goes straight up to the safe height.
    """
    if _locked(ctx):
        ctx.ws.arm.reset()
    here = tip_position(ctx)
    f_xy = _contact_force_xy(ctx)
    f_xy = f_xy if f_xy is not None else f_xy_hint
    if f_xy is not None and np.hypot(*f_xy) > 0:
        away = here.copy()
        away[:2] -= BACK_OFF_M * np.asarray(f_xy) / np.hypot(*f_xy)
        line_to(ctx, away)
        here = away
    lift(ctx, here)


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
    return f_xy if np.hypot(*f_xy) > 0.25 * ctx.config.f_contact_min_n else None
