"""Closed-form kinematics of the 5-joint arm (paper, "Robot Kinematic Equations", eqs 1-69).

Frames and conventions (paper, Table 3 and Figure 3):
    * Base frame: x in front of the robot, y to its left, z up from the table top, origin on the
      table under the waist axis.
    * Joint angles are the paper's *equation* angles theta1..theta5 in [rad], measured from the
      software-defined zero of Figure 3: arm stretched out horizontally along x, wrist pointing
      along the arm. theta2 > 0 lifts the upper arm, theta3 < 0 bends the elbow down
      (shoulder-up solution, S3 <= 0, eq 30).
    * Tracing pose: approach vector straight down (theta234 = 0, eq 8) and wrist roll parallel
      to the base y axis (theta15 = 0, eq 9). `forward` assumes this pose; `correct` produces it.
    * Controller units: what the robot controller's serial port speaks (integers). A joint's
      controller reading is ``zero_units + direction * units_per_rad * theta`` (Figure 3's
      software zero offsets and the gear ratios, both approximate on a real arm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.errors import Unreachable

JOINT_NAMES = ("waist", "shoulder", "elbow", "wrist pitch", "wrist roll")

_DEG = np.pi / 180.0


@dataclass(frozen=True)
class ArmGeometry:
    """Link lengths (Table 3), joint limits and controller-unit mapping (Figure 3).

    Attributes:
        l1: Height of the shoulder axis above the table [m].
        l2: Shoulder to elbow [m].
        l3: Elbow to wrist [m].
        l4: Wrist to tool along the normal to the tool [m].
        l5: Wrist to tool tip along the tool axis [m].
        lower_rad: Lower joint limits, theta1..theta5 [rad].
        upper_rad: Upper joint limits, theta1..theta5 [rad].
        zero_units: Controller reading at the software zero, per joint [controller units].
        units_per_rad: Gear ratio times encoder resolution, per joint [units/rad]
            (nominal 0.01 deg per unit).
        direction: +1 or -1 per joint: the controller's sense of rotation against the paper's.
    """

    l1: float = 0.230
    l2: float = 0.220
    l3: float = 0.220
    l4: float = 0.000
    l5: float = 0.120
    lower_rad: tuple[float, ...] = (-150 * _DEG, -30 * _DEG, -160 * _DEG, -135 * _DEG, -180 * _DEG)
    upper_rad: tuple[float, ...] = (150 * _DEG, 120 * _DEG, 0.0, 135 * _DEG, 180 * _DEG)
    zero_units: tuple[int, ...] = (0, 9000, -9000, 0, 0)
    units_per_rad: tuple[float, ...] = (100 / _DEG,) * 5
    direction: tuple[int, ...] = (1, -1, 1, -1, 1)

    def to_controller(self, q: ArrayLike) -> np.ndarray:
        """Equation angles -> controller set points.

        Args:
            q: Joint angles, shape (..., 5), in [rad].

        Returns:
            Integer controller units, shape (..., 5), rounded to the nearest unit.
        """
        q = _joint_array(q)
        scale = np.asarray(self.direction) * np.asarray(self.units_per_rad)
        return np.rint(np.asarray(self.zero_units) + scale * q).astype(np.int64)

    def from_controller(self, units: ArrayLike) -> np.ndarray:
        """Controller units, shape (..., 5) -> equation angles, shape (..., 5), in [rad]."""
        units = _joint_array(units)
        scale = np.asarray(self.direction) * np.asarray(self.units_per_rad)
        return (units - np.asarray(self.zero_units)) / scale


DEFAULT_GEOMETRY = ArmGeometry()


def _joint_array(q: ArrayLike) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (5,):
        raise ValueError(f"joint angles must have shape (..., 5), got {q.shape}")
    return q


def _point_array(p: ArrayLike) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    if p.shape[-1:] != (3,):
        raise ValueError(f"points must have shape (..., 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise Unreachable(f"point {p[~np.isfinite(p).all(axis=-1)][0].tolist()} is not finite")
    return p


def forward(q: ArrayLike, geometry: ArmGeometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """Tool-tip position from joint angles in the tracing pose (eqs 11-14).

    Assumes the wrist constraints theta234 = 0, theta15 = 0 (eqs 8-9); theta4 and theta5 are
    not read.

    Args:
        q: Joint angles, shape (..., 5), in [rad].
        geometry: Link lengths.

    Returns:
        Tip positions, shape (..., 3), in [m] in the base frame.
    """
    q = _joint_array(q)
    g = geometry
    t1, t2, t23 = q[..., 0], q[..., 1], q[..., 1] + q[..., 2]
    radius = g.l2 * np.cos(t2) + g.l3 * np.cos(t23) + g.l4  # eq 11
    height = g.l1 + g.l2 * np.sin(t2) + g.l3 * np.sin(t23) - g.l5  # eq 12
    return np.stack([radius * np.cos(t1), radius * np.sin(t1), height], axis=-1)  # eqs 13-14


def inverse(p: ArrayLike, geometry: ArmGeometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """Joint angles that put the tool tip at p, approach vector down, shoulder up.

    Implements eqs 16-20, 29-31, 46, 60b, 67-69.

    Args:
        p: Tip positions, shape (..., 3), in [m] in the base frame.
        geometry: Link lengths and joint limits.

    Returns:
        Joint angles theta1..theta5, shape (..., 5), in [rad].

    Raises:
        Unreachable: |C3| > 1 (eq 29) or a joint limit, naming the first such point.
    """
    p = _point_array(p)
    g = geometry
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    theta1 = np.arctan2(y, x)  # eq 18
    k1 = np.hypot(x, y) - g.l4  # eqs 16, 19
    k2 = z - g.l1 + g.l5  # eqs 17, 20
    c3 = (k1 * k1 + k2 * k2 - g.l2**2 - g.l3**2) / (2 * g.l2 * g.l3)  # eq 29
    _check_reach(p, c3)
    s3 = -np.sqrt(1.0 - c3 * c3)  # eq 30, shoulder up
    theta3 = np.arctan2(s3, c3)  # eq 31
    theta2 = _shoulder_angle(k1, k2, c3, s3, g)
    q = np.stack([theta1, theta2, theta3, -(theta2 + theta3), -theta1], axis=-1)  # eqs 68-69
    _check_limits(p, q, g)
    return q


def _shoulder_angle(k1, k2, c3, s3, g: ArmGeometry) -> np.ndarray:
    """theta2 by eq 60b (S3 != 0) or eq 67 (S3 == 0, arm stretched)."""
    straight = s3 == 0.0
    if not np.any(straight):
        k3 = (g.l2 + g.l3 * c3) / (g.l3 * s3)  # eq 46
        return np.arctan2(k1 - k2 * k3, -k2 - k1 * k3)  # eq 60b
    with np.errstate(divide="ignore", invalid="ignore"):
        k3 = (g.l2 + g.l3 * c3) / (g.l3 * s3)
        bent = np.arctan2(k1 - k2 * k3, -k2 - k1 * k3)
    return np.where(straight, np.arctan2(k2, k1), bent)  # eq 67


def _check_reach(p: np.ndarray, c3: np.ndarray) -> None:
    bad = ~(np.abs(c3) <= 1.0)
    if np.any(bad):
        index = np.argwhere(bad)[0]
        point = p[tuple(index)] if p.ndim > 1 else p
        reach = "beyond the arm's reach" if c3[tuple(index)] > 1 else "too close to the shoulder"
        raise Unreachable(
            f"point ({point[0]:.4f}, {point[1]:.4f}, {point[2]:.4f}) m is unreachable: "
            f"|C3| = {abs(float(c3[tuple(index)])):.4f} > 1 (eq 29), {reach}"
        )


def _check_limits(p: np.ndarray, q: np.ndarray, g: ArmGeometry) -> None:
    lower, upper = np.asarray(g.lower_rad), np.asarray(g.upper_rad)
    bad = (q < lower) | (q > upper)
    if np.any(bad):
        index = tuple(np.argwhere(bad)[0])
        joint = index[-1]
        point = p[index[:-1]]
        raise Unreachable(
            f"point ({point[0]:.4f}, {point[1]:.4f}, {point[2]:.4f}) m is unreachable: "
            f"joint {joint + 1} ({JOINT_NAMES[joint]}) would be {np.degrees(q[index]):.2f} deg, "
            f"outside its limits [{np.degrees(lower[joint]):.1f}, {np.degrees(upper[joint]):.1f}] deg"
        )


def correct(q: ArrayLike) -> np.ndarray:
    """The CORRECT command's angles: wrist pitch straight down, roll parallel to base y.

    Sets theta4 = -(theta2 + theta3) and theta5 = -theta1 (eqs 68-69), keeps theta1..theta3.

    Args:
        q: Joint angles, shape (..., 5), in [rad].

    Returns:
        Corrected joint angles, shape (..., 5), in [rad].
    """
    q = _joint_array(q).copy()
    q[..., 3] = -(q[..., 1] + q[..., 2])
    q[..., 4] = -q[..., 0]
    return q


def wrist_error_rad(q: ArrayLike) -> np.ndarray:
    """How far the wrist is from the tracing pose: max(|theta234|, |theta15|) in [rad], shape (...)."""
    q = _joint_array(q)
    return np.maximum(np.abs(q[..., 1] + q[..., 2] + q[..., 3]), np.abs(q[..., 0] + q[..., 4]))


def check_limits(q: ArrayLike, geometry: ArmGeometry = DEFAULT_GEOMETRY) -> None:
    """Raise Unreachable if any joint angle, shape (..., 5) in [rad], is outside its limits."""
    q = _joint_array(q)
    _check_limits(forward(q, geometry), q, geometry)
