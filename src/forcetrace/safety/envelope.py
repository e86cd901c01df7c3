"""The safety envelope: every joint set point is checked against it before it is sent.

Checks (each names itself and its limit when it refuses a set point). The probe's pose comes
from all five joint angles (`forcetrace.arm.kinematics.tool_pose`), never from the tracing-pose
shortcut of `forward`, so a wrist turned away from pointing down is seen where it really is:
    * joint limits: ArmGeometry.lower_rad <= q <= upper_rad;
    * table clearance: the probe ball's lowest point (ball centre minus its radius) and every
      point of the probe from the wrist to the ball at least `table_margin_m` above the table
      top z = 0, at the set point and along the joint-space segment from the previous one (the
      controller drives each joint as a step, so the tip does not go straight); the elbow too;
    * turret: every point of the probe at least `turret_clearance_m` from the waist axis, at
      the set point and along the segment (the turret and the base are a cylinder round it);
    * workspace: horizontal distance of the ball centre from the waist axis and its height;
    * step length: tip displacement from the previous set point. Long moves must be broken up
      by the caller (`forcetrace.arm.paths`, `forcetrace.channel`).

A segment that starts outside the clearance (after a power-up, say) may still rise out of it:
only going lower than both the clearance and the segment's start is refused.

How it is checked: a set point is first posed in plain Python floats (`_clearly_inside`, about
a tenth of the numpy cost on five angles). One that clears every limit by a margin (1e-12 of
the arm's size plus 1 m: thousands of times what the two computations can differ by in
rounding) is accepted there. Any other (near a limit or outside one, malformed, a long
segment) goes to the numpy check (`_check_exactly`), which decides it and words every refusal:
the answer is the same as if every set point went there.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.errors import SafetyViolation
from forcetrace.arm.kinematics import (PROBE_POINTS, ArmGeometry, ToolPose, probe_fractions,
                                   tool_pose)
from forcetrace.safety.monitor import DEFAULT_WATCHDOG_N

SWEEP_SAMPLE_RAD = float(np.radians(0.5))
"""Joint-space spacing of the samples checked along a segment [rad]."""

MAX_SEGMENT_RAD = 2 * math.pi
"""Longest joint-space segment whose samples are checked [rad]: a full turn, more than any joint
turns (the roll's 360 deg). A longer one (a wild joint reading as the move's start, a huge
finite angle) is refused without sizing samples by it (720 at most: a few kB, never gigabytes)."""


@dataclass(frozen=True)
class Envelope:
    """The limits every set point must respect.

    Attributes:
        probe_radius_m: Radius of the probe ball [m] (its centre is what kinematics gives).
        table_margin_m: Least gap between the ball's lowest point and the table top z = 0 [m]
            (the tracing height 20 mm of the centre leaves 17 mm with a 3 mm ball).
        r_min_m, r_max_m: Horizontal distance of the ball centre from the waist axis [m]
            (r_max admits the stretched-out software zero, 0.44 m with the default geometry).
        z_max_m: Highest ball centre [m].
        max_step_m: Longest nominal tip displacement between consecutive set points [m]; a 5 deg
            joint step (`forcetrace.arm.paths.MAX_JOINT_STEP_RAD`) moves the tip at most 0.44 m x
            5 deg = 38 mm, tracing steps are below 1 mm.
        joint_tolerance_rad: Slack on the joint limits for rounding [rad] (one controller unit).
        turret_clearance_m: Least horizontal distance of any probe point from the waist axis
            [m]: the turret's 50 mm radius plus 20 mm.
        f_watchdog_n: The force watchdog's limit on |F_xy| [N]: F_jam (15 oz) + 12 oz = 27 oz,
            above the 22 oz a clean trace reaches on a corner and below the 40 oz at which the
            simulated drives saturate (jam).
    """

    probe_radius_m: float = 0.003
    table_margin_m: float = 0.005
    r_min_m: float = 0.10
    r_max_m: float = 0.445
    z_max_m: float = 0.30
    max_step_m: float = 0.040
    joint_tolerance_rad: float = float(np.radians(0.01))
    turret_clearance_m: float = 0.07
    f_watchdog_n: float = DEFAULT_WATCHDOG_N

    @classmethod
    def for_probe(cls, probe_radius_m: float, *, geometry: ArmGeometry, **overrides) -> Envelope:
        """The envelope for a probe ball of the given radius [m] on the arm of `geometry`: r_max
        admits the stretched-out software zero, l2 + l3 + l4 (eq 11) plus STRETCHED_MARGIN_M
        (0.445 m for the default arm); the other limits as the defaults above."""
        limits = {"r_max_m": geometry.l2 + geometry.l3 + geometry.l4 + STRETCHED_MARGIN_M, **overrides}
        return cls(probe_radius_m=float(probe_radius_m), **limits)

    @property
    def z_min_m(self) -> float:
        """Lowest allowed ball-centre height [m]: radius plus margin above the table top."""
        return self.probe_radius_m + self.table_margin_m


DEFAULT_ENVELOPE = Envelope()

STRETCHED_MARGIN_M = 0.005
"""How far r_max lies beyond the stretched-out arm's reach (l2 + l3 + l4) [m]."""


def check_set_point(envelope: Envelope, q_rad: ArrayLike, q_prev_rad: ArrayLike | None, *,
                    geometry: ArmGeometry) -> None:
    """Raise SafetyViolation if the set point q, reached from q_prev, leaves the envelope.

    Args:
        envelope: The limits.
        q_rad: The set point to send, shape (5,), in [rad] (equation angles).
        q_prev_rad: The previous set point (or the joint reading), shape (5,), in [rad]; None
            skips the segment and step checks (anything but five finite angles is refused).
        geometry: Nominal geometry (tool pose from all five joints, joint limits).

    Raises:
        SafetyViolation: the first check q breaks, naming it and its limit.
    """
    if not _clearly_inside(envelope, q_rad, q_prev_rad, geometry):
        _check_exactly(envelope, q_rad, q_prev_rad, geometry)


def _check_exactly(envelope: Envelope, q_rad: ArrayLike, q_prev_rad: ArrayLike | None,
                   geometry: ArmGeometry) -> None:
    """`check_set_point` in numpy: decides every case and words every refusal."""
    q = np.asarray(q_rad, dtype=float)
    if q.shape != (5,) or not np.all(np.isfinite(q)):
        raise SafetyViolation("set point", f"need five finite joint angles, got {q!r}")
    _check_joints(envelope, q, geometry)
    if q_prev_rad is None:
        pose = tool_pose(q, geometry)
        _check_point(envelope, pose.tip_m)
        _check_probe(envelope, pose, None)
        _check_elbow(envelope, q, geometry)
        return
    q_prev = np.asarray(q_prev_rad, dtype=float)
    if q_prev.shape != (5,) or not np.all(np.isfinite(q_prev)):  # before sizing the samples by it
        raise SafetyViolation("set point", f"the move's start needs five finite joint angles, got {q_prev!r}")
    longest_rad = float(np.max(np.abs(q - q_prev)))
    samples = _segment_samples(q_prev, q) if longest_rad <= MAX_SEGMENT_RAD else np.empty((0, 5))
    # One pose computation for the set point, where it starts and the samples between.
    poses = tool_pose(np.vstack([q, q_prev, samples]), geometry)
    _check_point(envelope, poses.tip_m[0])
    _check_probe(envelope, poses.at(0), None)
    _check_elbow(envelope, q, geometry)
    _check_step(envelope, poses.tip_m[0], poses.tip_m[1])
    if longest_rad > MAX_SEGMENT_RAD:
        raise SafetyViolation("segment", f"a move of {np.degrees(longest_rad):.4g} deg on one joint "
                              "from where it starts, more than any joint turns",
                              limit=f"<= {np.degrees(MAX_SEGMENT_RAD):.0f} deg")
    if len(samples):
        _check_sweep(envelope, poses.at(1), poses.at(slice(2, None)), samples, geometry)


def _segment_samples(q_prev: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Joint-space samples strictly between q_prev and q, SWEEP_SAMPLE_RAD apart at most,
    shape (k, 5) [rad] (k = 0 for a segment shorter than two sample spacings)."""
    n = int(np.ceil(np.max(np.abs(q - q_prev)) / SWEEP_SAMPLE_RAD))
    if n < 2:
        return np.empty((0, 5))
    return q_prev + np.outer(np.arange(1, n) / n, q - q_prev)


def _check_joints(envelope: Envelope, q: np.ndarray, g: ArmGeometry) -> None:
    tol = envelope.joint_tolerance_rad
    low, high = np.asarray(g.lower_rad) - tol, np.asarray(g.upper_rad) + tol
    bad = np.flatnonzero((q < low) | (q > high))
    if bad.size:
        i = int(bad[0])
        raise SafetyViolation("joint limit", f"theta{i + 1} = {np.degrees(q[i]):.2f} deg",
                              limit=f"{np.degrees(g.lower_rad[i]):.1f}..{np.degrees(g.upper_rad[i]):.1f} deg")


def _check_point(envelope: Envelope, p: np.ndarray) -> None:
    """Table clearance, workspace radius and height of the ball centre p (3,) [m]."""
    if p[2] < envelope.z_min_m - 1e-9:
        raise SafetyViolation("table clearance", f"ball bottom {1e3 * (p[2] - envelope.probe_radius_m):.1f} mm "
                              f"above the table at {_mm(p)}", limit=f">= {1e3 * envelope.table_margin_m:.1f} mm")
    radius = float(np.hypot(p[0], p[1]))
    if not envelope.r_min_m <= radius <= envelope.r_max_m:
        raise SafetyViolation("workspace radius", f"{1e3 * radius:.1f} mm from the waist axis at {_mm(p)}",
                              limit=f"{1e3 * envelope.r_min_m:.0f}..{1e3 * envelope.r_max_m:.0f} mm")
    if p[2] > envelope.z_max_m:
        raise SafetyViolation("workspace height", f"ball centre at z = {1e3 * p[2]:.1f} mm",
                              limit=f"<= {1e3 * envelope.z_max_m:.0f} mm")


def _check_probe(envelope: Envelope, pose: ToolPose, floor_m: np.ndarray | None) -> None:
    """Every point of the probe (wrist to ball, poses of any leading shape) clear of the table
    (or of `floor_m`, where a segment starts lower) and of the turret."""
    points = pose.probe_points_m()
    z = points[..., 2].copy()
    z[..., -1] -= envelope.probe_radius_m  # the ball's lowest point
    floor = np.asarray(envelope.table_margin_m if floor_m is None
                       else np.minimum(envelope.table_margin_m, floor_m))
    low = z < (floor[..., None] if floor.ndim else floor) - 1e-9
    if np.any(low):
        where = np.unravel_index(int(np.argmax(low)), low.shape)
        raise SafetyViolation("table clearance", f"the probe reaches z = {1e3 * z[where]:.1f} mm "
                              f"at {_mm(points[where])} (tool pose from all five joints)",
                              limit=f">= {1e3 * envelope.table_margin_m:.1f} mm")
    radius = np.hypot(points[..., 0], points[..., 1])
    if radius.min() < envelope.turret_clearance_m:
        p = points[np.unravel_index(int(np.argmin(radius)), radius.shape)]
        raise SafetyViolation("turret clearance", f"the probe passes {1e3 * radius.min():.1f} mm from "
                              f"the waist axis at {_mm(p)} (tool pose from all five joints)",
                              limit=f">= {1e3 * envelope.turret_clearance_m:.0f} mm")


def _check_elbow(envelope: Envelope, q: np.ndarray, g: ArmGeometry) -> None:
    z_elbow = g.l1 + g.l2 * np.sin(q[..., 1])
    if np.min(z_elbow) < envelope.table_margin_m:
        raise SafetyViolation("table clearance", f"elbow at z = {1e3 * np.min(z_elbow):.1f} mm",
                              limit=f">= {1e3 * envelope.table_margin_m:.1f} mm")


def _check_step(envelope: Envelope, p: np.ndarray, p_prev: np.ndarray) -> None:
    step = float(np.linalg.norm(p - p_prev))
    if step > envelope.max_step_m:
        raise SafetyViolation("step length", f"{1e3 * step:.1f} mm from {_mm(p_prev)} to {_mm(p)}; "
                              "break long moves into short set points",
                              limit=f"<= {1e3 * envelope.max_step_m:.1f} mm")


def _check_sweep(envelope: Envelope, start: ToolPose, pose: ToolPose, samples: np.ndarray,
                 g: ArmGeometry) -> None:
    """Samples of the joint-space segment (poses `pose` of `samples`, from the pose `start`)
    must keep the whole probe off the table (or not lower than where the segment starts) and
    off the turret, and the elbow up."""
    start_z = start.probe_points_m()[..., 2].copy()
    start_z[..., -1] -= envelope.probe_radius_m
    tip_z = pose.tip_m[:, 2]
    floor = min(envelope.z_min_m, float(start.tip_m[2]))
    if tip_z.min() < floor - 1e-9:
        raise SafetyViolation("table clearance", f"the move from {_mm(start.tip_m)} sweeps the ball "
                              f"down to z = {1e3 * tip_z.min():.1f} mm", limit=f">= {1e3 * envelope.z_min_m:.1f} mm centre")
    _check_probe(envelope, pose, np.full(len(samples), float(start_z.min())))
    _check_elbow(envelope, samples, g)


def _mm(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{1e3 * v:.1f}" for v in p) + ") mm"


# The plain-float acceptance: a set point and a short segment, no numpy on five angles.

FAST_SAMPLES_MAX = 16
"""Most joint-space sample spacings a segment may span for `_clearly_inside` to pose its samples
itself; a longer one goes to the numpy check."""

_TO_FLANGE, _TO_TIP = (tuple(f[:, 0].tolist()) for f in probe_fractions(PROBE_POINTS))
"""Where `ToolPose.probe_points_m` puts its points along the wrist-to-flange and the
flange-to-tip legs (fractions of each leg)."""


@dataclass(frozen=True)
class _Limits:
    """An envelope's limits for one geometry as plain floats, those on positions tightened by
    `margin_m` (what `_clearly_inside` compares with).

    Attributes:
        low_rad, high_rad: Joint limits with their tolerance, as `_check_joints` computes them [rad].
        margin_m: How far inside a position limit a value must be to be clearly inside [m].
        probe_radius_m, z_min_m, table_margin_m: As in the envelope [m] (untightened).
        tip_z_min_m, tip_z_max_m: Ball-centre height range [m].
        tip_r_min_m, tip_r_max_m: Ball-centre distance range from the waist axis [m].
        probe_z_min_m: Lowest point of the probe at the set point (the ball's lowest point) [m].
        turret_r_min_m: Least distance of a probe point from the waist axis [m].
        elbow_z_min_m: Lowest elbow [m].
        step_max_m: Longest tip step [m].
    """

    low_rad: tuple[float, ...]
    high_rad: tuple[float, ...]
    margin_m: float
    probe_radius_m: float
    z_min_m: float
    table_margin_m: float
    tip_z_min_m: float
    tip_z_max_m: float
    tip_r_min_m: float
    tip_r_max_m: float
    probe_z_min_m: float
    turret_r_min_m: float
    elbow_z_min_m: float
    step_max_m: float


@functools.lru_cache(maxsize=16)
def _limits(envelope: Envelope, g: ArmGeometry) -> _Limits:
    """The limits `_clearly_inside` uses for an envelope and a geometry (computed once each).

    The margin is 1e-12 of the arm's size plus 1 m: the two ways of computing a position
    (numpy's sin and cos in `_check_exactly`, the C library's and another order of operations
    in `_float_pose`) differ by a few units in the last place of the link lengths, about 1e-16
    of them.
    """
    tol = envelope.joint_tolerance_rad
    margin = 1e-12 * (1.0 + sum(abs(v) for v in (g.l1, g.l2, g.l3, g.l4, g.l5, envelope.probe_radius_m)))
    return _Limits(
        low_rad=tuple((np.asarray(g.lower_rad) - tol).tolist()),
        high_rad=tuple((np.asarray(g.upper_rad) + tol).tolist()),
        margin_m=margin, probe_radius_m=envelope.probe_radius_m, z_min_m=envelope.z_min_m,
        table_margin_m=envelope.table_margin_m,
        tip_z_min_m=envelope.z_min_m - 1e-9 + margin, tip_z_max_m=envelope.z_max_m - margin,
        tip_r_min_m=envelope.r_min_m + margin, tip_r_max_m=envelope.r_max_m - margin,
        probe_z_min_m=envelope.table_margin_m - 1e-9 + margin,
        turret_r_min_m=envelope.turret_clearance_m + margin,
        elbow_z_min_m=envelope.table_margin_m + margin, step_max_m=envelope.max_step_m - margin)


_recent: tuple[Envelope, ArmGeometry, _Limits] | None = None
"""The envelope and geometry `_limits_for` was last asked about, and their limits."""


def _limits_for(envelope: Envelope, g: ArmGeometry) -> _Limits:
    """`_limits`, remembered for the last envelope and geometry by identity (a guard asks with
    the same two at every set point; hashing them would cost a tenth of the check)."""
    global _recent
    recent = _recent
    if recent is None or recent[0] is not envelope or recent[1] is not g:
        recent = _recent = (envelope, g, _limits(envelope, g))
    return recent[2]


@dataclass(slots=True)
class _FloatPose:
    """One pose in plain floats: the probe points in the arm's vertical plane, and the elbow.

    Attributes:
        r_m: Distance of each point of `ToolPose.probe_points_m` (wrist first, ball centre last)
            from the waist axis, signed along the arm's horizontal direction theta1 [m].
        z_m: Their heights above the table top [m].
        elbow_z_m: Height of the elbow [m].
    """

    r_m: list[float]
    z_m: list[float]
    elbow_z_m: float


def _clearly_inside(envelope: Envelope, q_rad: ArrayLike, q_prev_rad: ArrayLike | None,
                    g: ArmGeometry) -> bool:
    """True if q, reached from q_prev, passes every check of `_check_exactly` by the margin.

    False decides nothing (malformed, near or outside a limit, a segment longer than
    FAST_SAMPLES_MAX spacings, a geometry or an angle this path cannot pose: any error on the
    way): `_check_exactly` then does, raising what it raises. Arguments as for `check_set_point`.
    """
    try:
        return _clearly_inside_or_raise(envelope, q_rad, q_prev_rad, g)
    except (TypeError, ValueError, OverflowError):
        # a geometry built with lists (no cache key) or with limits numpy would broadcast;
        # math.sin/cos of an angle sum that overflowed to inf (numpy: NaN, then a refusal)
        return False


def _clearly_inside_or_raise(envelope: Envelope, q_rad: ArrayLike, q_prev_rad: ArrayLike | None,
                             g: ArmGeometry) -> bool:
    """`_clearly_inside`, raising whatever its computations raise."""
    limits = _limits_for(envelope, g)
    q = _five_finite(q_rad)
    if q is None or not all(low <= v <= high for low, v, high in zip(limits.low_rad, q, limits.high_rad)):
        return False
    pose = _float_pose(q, g)
    if not _set_point_clear(limits, pose):
        return False
    if q_prev_rad is None:
        return True
    q_prev = _five_finite(q_prev_rad)
    if q_prev is None:
        return False
    spacings = max(abs(v - v_prev) for v, v_prev in zip(q, q_prev)) / SWEEP_SAMPLE_RAD
    if not spacings <= FAST_SAMPLES_MAX:
        return False
    start = _float_pose(q_prev, g)
    return (_tip_step_m(q, pose, q_prev, start) <= limits.step_max_m
            and _sweep_clear(limits, g, q_prev, q, math.ceil(spacings), start))


def _five_finite(q_rad: ArrayLike) -> list[float] | None:
    """q as five finite floats [rad], or None (another shape, or not finite)."""
    q = np.asarray(q_rad, dtype=float)
    if q.shape != (5,):
        return None
    values: list[float] = q.tolist()
    return values if all(map(math.isfinite, values)) else None


def _float_pose(q: Sequence[float], g: ArmGeometry) -> _FloatPose:
    """`tool_pose(q, g).probe_points_m()` and the elbow of one joint vector q (5,) [rad], by the
    same formulas in plain floats (the last bits may differ)."""
    t2, t23 = q[1], q[1] + q[2]
    t234 = t23 + q[3]
    s2 = math.sin(t2)
    r_wrist = g.l2 * math.cos(t2) + g.l3 * math.cos(t23)
    z_wrist = g.l1 + g.l2 * s2 + g.l3 * math.sin(t23)
    c, s = math.cos(t234), math.sin(t234)
    r_flange, z_flange = r_wrist + g.l4 * c, z_wrist + g.l4 * s
    r_tip, z_tip = r_flange + g.l5 * s, z_flange - g.l5 * c
    return _FloatPose(r_m=_along_probe(r_wrist, r_flange, r_tip), z_m=_along_probe(z_wrist, z_flange, z_tip),
                      elbow_z_m=g.l1 + g.l2 * s2)


def _along_probe(wrist: float, flange: float, tip: float) -> list[float]:
    """One coordinate [m] of the probe points, from the wrist's, the flange's and the tip's."""
    return ([wrist + (flange - wrist) * f for f in _TO_FLANGE]
            + [flange + (tip - flange) * f for f in _TO_TIP])


def _set_point_clear(limits: _Limits, pose: _FloatPose) -> bool:
    """`_check_point`, `_check_probe` and `_check_elbow` pass for the set point, by the margin."""
    r_tip, z_tip = abs(pose.r_m[-1]), pose.z_m[-1]
    return (limits.tip_z_min_m <= z_tip <= limits.tip_z_max_m
            and limits.tip_r_min_m <= r_tip <= limits.tip_r_max_m
            and _probe_clear(limits, pose, limits.probe_z_min_m))


def _probe_clear(limits: _Limits, pose: _FloatPose, floor_m: float) -> bool:
    """Every probe point at or above floor_m [m] (the ball by its lowest point), clear of the
    turret, and the elbow up (turret and elbow by the margin)."""
    return (_lowest_m(pose, limits.probe_radius_m) >= floor_m and min(map(abs, pose.r_m)) >= limits.turret_r_min_m
            and pose.elbow_z_m >= limits.elbow_z_min_m)


def _lowest_m(pose: _FloatPose, probe_radius_m: float) -> float:
    """Height of the probe's lowest point [m]: its points', the ball's less its radius."""
    return min(min(pose.z_m[:-1]), pose.z_m[-1] - probe_radius_m)


def _tip_step_m(q: Sequence[float], pose: _FloatPose, q_prev: Sequence[float], start: _FloatPose) -> float:
    """Distance between the ball centres of pose (at q) and start (at q_prev) [m]."""
    r, r_prev = pose.r_m[-1], start.r_m[-1]
    return math.dist((r * math.cos(q[0]), r * math.sin(q[0]), pose.z_m[-1]),
                     (r_prev * math.cos(q_prev[0]), r_prev * math.sin(q_prev[0]), start.z_m[-1]))


def _sweep_clear(limits: _Limits, g: ArmGeometry, q_prev: Sequence[float], q: Sequence[float], n: int,
                 start: _FloatPose) -> bool:
    """`_check_sweep` passes, by the margin, for the n - 1 samples `_segment_samples` puts
    between q_prev (posed `start`) and q (none for n < 2)."""
    tip_floor_m = min(limits.z_min_m, start.z_m[-1]) - 1e-9 + limits.margin_m
    probe_floor_m = min(limits.table_margin_m, _lowest_m(start, limits.probe_radius_m)) - 1e-9 + limits.margin_m
    for k in range(1, n):
        pose = _float_pose([v_prev + k / n * (v - v_prev) for v_prev, v in zip(q_prev, q)], g)
        if not (pose.z_m[-1] >= tip_floor_m and _probe_clear(limits, pose, probe_floor_m)):
            return False
    return True
