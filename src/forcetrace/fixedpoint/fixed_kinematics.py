"""Fixed-point twin of forcetrace.arm.kinematics (the paper's kin.c): same equations, integers only.

Units: positions in [0.1 mm] (1 LSB = 1e-4 m), angles in [1/SCALE rad] (1 LSB = 1e-4 rad),
unit quantities (S, C, C3, S3, K3) scaled by SCALE = 10000 (1 LSB = 1e-4).

Where a value is legitimately double width (32 bits) rather than single (16 bits), and why:
    * x*x + y*y, K1**2, K2**2 and the numerator of C3 (eq 29): squared distances in
      [(0.1 mm)^2]; 4000**2 = 1.6e7 does not fit 16 bits. K1**2 is formed from the exact
      x*x + y*y as R**2 - 2*l4*R + l4**2 (eq 19 squared), not from the rounded root R: a
      0.5 LSB error in R would move C3 by up to 3 LSB.
    * l2**2 + l3**2 and 2*l2*l3 (eq 29): geometry constants in [(0.1 mm)^2], same reason.
    * SCALE**2 - C3**2 under the root of eq 30: kept at scale SCALE**2, so that S3 is the
      exact root rather than sqrt(SCALE * (SCALE - mul(C3, C3))), which loses ~50 LSB near
      C3 = 0.
    * The two arguments of atan2 in eq 60b: K1*SCALE - K2*K3 and -K2*SCALE - K1*K3, i.e. both
      arguments times SCALE (atan2 depends only on their ratio), formed as double-width sums
      of MULS products, so the /SCALE truncation of each product does not cost angle.
    * The forward sums l2*C2 + l3*C23 and l2*S2 + l3*S23 (eqs 11-12): both products formed in
      double width, added, then divided by SCALE once (products first, then the SCALE
      division: the paper's order, without truncating between the two products).
Everything else is single width and checked as such; C3 is the exact truncated quotient of
the double numerator by 2*l2*l3 (arith.ratio). K3 (eq 46) is computed with l3 cancelled,
K3 = div(div(l2, l3) + C3, S3): numerator and denominator of eq 46 divided by l3, so that
the quotient is of two unit quantities known to 0.5 LSB instead of two products
mul(l3, C3), mul(l3, S3) truncated to 1 LSB of distance (that cost 10 LSB of K3). K3
overflows for a nearly straight elbow (|K3| > 3.2767, elbow bent less
than about 34 degrees with the default links): that raises FixedPointOverflow, not a wrong
angle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.errors import ArrayError, Unreachable
from forcetrace.fixedpoint.arith import (
    SCALE,
    as_int_array,
    div,
    double,
    mul,
    ratio,
    single,
    tdiv,
)
from forcetrace.arm.kinematics import JOINT_NAMES, ArmGeometry
from forcetrace.arms import default_arm
from forcetrace.fixedpoint.trig import atan2, cos, isqrt_round, sin


@dataclass(frozen=True)
class FixedGeometry:
    """Link lengths and joint limits as the fixed-point program's constants.

    Attributes:
        l1..l5: Link lengths (Table 3) in [0.1 mm], single width.
        lower: Lower joint limits theta1..theta5 in [1/SCALE rad].
        upper: Upper joint limits theta1..theta5 in [1/SCALE rad].
    """

    l1: int
    l2: int
    l3: int
    l4: int
    l5: int
    lower: tuple[int, ...]
    upper: tuple[int, ...]

    @classmethod
    def from_geometry(cls, geometry: ArmGeometry) -> FixedGeometry:
        """Round an ArmGeometry [m, rad] to tenths of a millimetre and 1e-4 rad."""
        lengths = [round(getattr(geometry, f"l{i}") * 1e4) for i in range(1, 6)]
        for i, value in enumerate(lengths, start=1):
            single(np.int64(value), f"link length l{i} [0.1 mm]")
        lower = tuple(int(np.ceil(v * SCALE)) for v in geometry.lower_rad)
        upper = tuple(int(np.floor(v * SCALE)) for v in geometry.upper_rad)
        l1, l2, l3, l4, l5 = lengths
        return cls(l1, l2, l3, l4, l5, lower=lower, upper=upper)


DEFAULT_FIXED_GEOMETRY = FixedGeometry.from_geometry(default_arm().geometry)
"""The default arm's (`forcetrace.arms.default_arm`) fixed-point constants; another arm's are
its description's ``fixed_geometry``."""


def _int_array(a: ArrayLike, last: int, what: str) -> np.ndarray:
    a = as_int_array(a, what)
    if a.shape[-1:] != (last,):
        raise ArrayError(f"{what} must have shape (..., {last}), got {a.shape}")
    return single(a, what)


def inverse(p: ArrayLike, *, geometry: FixedGeometry = DEFAULT_FIXED_GEOMETRY) -> np.ndarray:
    """Joint angles for tip positions, approach vector down, shoulder up, in fixed point.

    Implements eqs 16-20, 29-31, 46, 60b, 67-69 like forcetrace.arm.kinematics.inverse.

    Args:
        p: Tip positions, integer array of shape (..., 3), in [0.1 mm] (1 LSB = 1e-4 m) in the
            base frame; each coordinate single width.
        geometry: The fixed-point link lengths and limits.

    Returns:
        Joint angles theta1..theta5, int64 array of shape (..., 5), in [1/SCALE rad]
        (1 LSB = 1e-4 rad).

    Raises:
        Unreachable: |C3| > 1 (eq 29) or a joint limit, naming the first such point.
        FixedPointOverflow: A value does not fit its width (e.g. K3 for a straight elbow).
        ArrayError: p is not an integer array of shape (..., 3).
    """
    p = _int_array(p, 3, "point [0.1 mm]")
    g = geometry
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    theta1 = atan2(y, x)  # eq 18
    r_squared = double(x * x + y * y, "x^2 + y^2 (eq 16)")
    radius = single(isqrt_round(r_squared), "R (eq 16)")
    k1 = single(radius - g.l4, "K1 (eq 19)")
    k1_squared = double(r_squared - 2 * g.l4 * radius + g.l4 * g.l4, "K1^2 (eq 19)")
    k2 = single(z - g.l1 + g.l5, "K2 (eq 20)")
    c3 = _elbow_cosine(p, k1_squared, k2, g)  # eq 29
    s3 = -isqrt_round(SCALE * SCALE - c3 * c3)  # eq 30, shoulder up
    theta3 = atan2(s3, c3)  # eq 31
    theta2 = _shoulder_angle(k1, k2, c3, s3, g)
    q = np.stack([theta1, theta2, theta3, -(theta2 + theta3), -theta1], axis=-1)  # eqs 68-69
    _check_limits(p, single(q, "joint angle"), g)
    return q


def _elbow_cosine(p, k1_squared, k2, g: FixedGeometry) -> np.ndarray:
    """C3 (eq 29) scaled by SCALE; Unreachable where |C3| > 1."""
    numerator = double(k1_squared + k2 * k2 - (g.l2 * g.l2 + g.l3 * g.l3), "K1^2 + K2^2 - l2^2 - l3^2")
    limit = 2 * g.l2 * g.l3
    bad = np.abs(numerator) > limit
    if np.any(bad):
        index = np.argwhere(bad)[0] if bad.ndim else ()
        point = p[tuple(index)]
        reach = "beyond the arm's reach" if numerator[tuple(index)] > 0 else "too close to the shoulder"
        raise Unreachable(
            f"point {_show(point)} is unreachable: |C3| = "
            f"{abs(int(numerator[tuple(index)])) / limit:.4f} > 1 (eq 29), {reach}"
        )
    return ratio(numerator, 2 * g.l2, g.l3, "C3 (eq 29)")


def _shoulder_angle(k1, k2, c3, s3, g: FixedGeometry) -> np.ndarray:
    """theta2 by eq 60b (S3 != 0) or eq 67 (S3 == 0), in [1/SCALE rad]."""
    straight = s3 == 0
    bent = ~straight
    link_ratio = div(g.l2, g.l3, what="l2/l3")  # scaled by SCALE
    numerator = single(link_ratio + c3, "l2/l3 + C3 (eq 46)")
    k3 = div(numerator, np.where(bent, s3, 1), what="K3 (eq 46), elbow nearly straight")
    k3 = np.where(bent, k3, 0)
    num = double(k1 * SCALE - k2 * k3, "K1 - K2*K3 (eq 60b), times SCALE")
    den = double(-k2 * SCALE - k1 * k3, "-K2 - K1*K3 (eq 60b), times SCALE")
    return np.where(straight, atan2(k2, k1), atan2(num, den))  # eq 67 / eq 60b


def _show(point_tenths: np.ndarray) -> str:
    tenths = ", ".join(str(int(v)) for v in point_tenths)
    metres = ", ".join(f"{int(v) / 1e4:.4f}" for v in point_tenths)
    return f"({tenths}) [0.1 mm] = ({metres}) m"


def _check_limits(p: np.ndarray, q: np.ndarray, g: FixedGeometry) -> None:
    lower, upper = np.asarray(g.lower), np.asarray(g.upper)
    bad = (q < lower) | (q > upper)
    if np.any(bad):
        index = tuple(np.argwhere(bad)[0])
        joint = index[-1]
        raise Unreachable(
            f"point {_show(p[index[:-1]])} is unreachable: joint {joint + 1} "
            f"({JOINT_NAMES[joint]}) would be {int(q[index])} [1e-4 rad], outside its limits "
            f"[{g.lower[joint]}, {g.upper[joint]}] [1e-4 rad]"
        )


def forward(q: ArrayLike, *, geometry: FixedGeometry = DEFAULT_FIXED_GEOMETRY) -> np.ndarray:
    """Tip positions from joint angles in the tracing pose (eqs 11-14), in fixed point.

    Assumes theta234 = 0 and theta15 = 0 (eqs 8-9); theta4 and theta5 are not read.

    Args:
        q: Joint angles, integer array of shape (..., 5), in [1/SCALE rad] (1 LSB = 1e-4 rad).
        geometry: The fixed-point link lengths.

    Returns:
        Tip positions, int64 array of shape (..., 3), in [0.1 mm] (1 LSB = 1e-4 m), truncated
        toward zero.

    Raises:
        FixedPointOverflow: A value does not fit its width.
        ArrayError: q is not an integer array of shape (..., 5).
    """
    q = _int_array(q, 5, "joint angles [1e-4 rad]")
    g = geometry
    t1, t2 = q[..., 0], q[..., 1]
    t23 = single(t2 + q[..., 2], "theta2 + theta3")
    radius = _dot(g.l2, cos(t2), g.l3, cos(t23), "R (eq 11)") + g.l4
    height = _dot(g.l2, sin(t2), g.l3, sin(t23), "H (eq 12)") + g.l1 - g.l5
    radius = single(radius, "R (eq 11)")
    x, y = mul(radius, cos(t1), what="x (eq 13)"), mul(radius, sin(t1), what="y (eq 14)")
    return np.stack(np.broadcast_arrays(x, y, single(height, "H (eq 12)")), axis=-1)


def _dot(a: int, b: np.ndarray | int, c: int, d: np.ndarray | int, what: str) -> np.ndarray:
    """(a*b + c*d) / SCALE: two MULS products summed in double width, one division."""
    return single(tdiv(double(a * b + c * d, what), SCALE, what), what)
