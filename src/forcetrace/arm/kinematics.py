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

import functools
import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.errors import ArmError, ArrayError, Unreachable

JOINT_NAMES = ("waist", "shoulder", "elbow", "wrist pitch", "wrist roll")

@dataclass(frozen=True)
class ArmGeometry:
    """Link lengths (Table 3), joint limits and controller-unit mapping (Figure 3).

    Made from an arm's description (`forcetrace.arms`: ``load_arm(NAME|FILE).geometry``); there is
    no default here: the arm a command was given is passed down explicitly.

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

    l1: float
    l2: float
    l3: float
    l4: float
    l5: float
    lower_rad: tuple[float, ...]
    upper_rad: tuple[float, ...]
    zero_units: tuple[float, ...]
    units_per_rad: tuple[float, ...]
    direction: tuple[int, ...]

    def __post_init__(self) -> None:
        """Check every field, so no function downstream meets a geometry it cannot use.

        Raises:
            ArmError: naming the field and what is valid: l1, l2, l3 > 0 and l5 >= 0 (l4, an
                offset to either side, any finite length) [m]; five finite limits each side with
                lower < upper [rad]; five finite zero_units; five finite, nonzero units_per_rad;
                five directions of +1 or -1. Sequences are kept as tuples.
        """
        names = [field.name for field in fields(self)]
        checked = checked_arm([(name, getattr(self, name)) for name in names], angle_unit="rad",
                              gear_unit="units/rad")
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    def to_controller(self, q: ArrayLike, *, rounded: bool = True) -> np.ndarray:
        """Equation angles -> controller set points.

        Args:
            q: Joint angles, shape (..., 5), in [rad].
            rounded: Round to whole units (a set point, an encoder count); False gives the
                exact fractional units (a simulated motor's position between counts).

        Returns:
            Controller units, shape (..., 5): integers rounded to the nearest unit, or floats.
        """
        q = _joint_array(q)
        units = self._zero_units + self._units_per_rad * q
        return np.rint(units).astype(np.int64) if rounded else units

    def from_controller(self, units: ArrayLike) -> np.ndarray:
        """Controller units, shape (..., 5) -> equation angles, shape (..., 5), in [rad]."""
        units = _joint_array(units)
        return (units - self._zero_units) / self._units_per_rad

    @functools.cached_property
    def _zero_units(self) -> np.ndarray:
        """zero_units as an array, (5,) [controller units] (built once per geometry)."""
        return _read_only(np.asarray(self.zero_units))

    @functools.cached_property
    def _units_per_rad(self) -> np.ndarray:
        """direction * units_per_rad, (5,) [units/rad]: the signed scale (built once)."""
        return _read_only(np.asarray(self.direction) * np.asarray(self.units_per_rad))


_LENGTH_RULES = (">", ">", ">", None, ">=")
"""Which of l1..l5 must be positive (">"), which may be zero (">="), which may be of either sign
(None: l4, the offset along the normal to the tool): the inverse divides by l2 and l3 (eqs
29-30), the shoulder stands above the table and the probe points down from the wrist."""


def checked_arm(values: Sequence[tuple[str, object]], *, angle_unit: str, gear_unit: str) -> dict[str, tuple]:
    """Check an arm's ten fields, as (name, value) in ArmGeometry's order (l1..l5, lower and upper
    limits, zero units, gear ratios, directions), under whatever names the caller gives them.

    Returns:
        The five per-joint fields as tuples, by name.

    Raises:
        ArmError: naming the field and what is valid (see ArmGeometry).
    """
    links, ((low_name, low), (high_name, high), (zero_name, zero), (gear_name, gear), (sign_name, sign)) = \
        values[:5], values[5:]
    for (name, value), least in zip(links, _LENGTH_RULES):
        checked_length(name, value, least=least)
    lower = checked_joints(low_name, low, unit=angle_unit)
    upper = checked_joints(high_name, high, unit=angle_unit)
    check_limit_order((low_name, lower), (high_name, upper), unit=angle_unit)
    return {low_name: lower, high_name: upper,
            zero_name: checked_joints(zero_name, zero, unit="controller units"),
            gear_name: checked_gears(gear_name, gear, unit=gear_unit),
            sign_name: checked_directions(sign_name, sign)}


def _fail(field: str, value: object, valid: str) -> ArmError:
    """The error naming `field`, the `value` given (on one line, at most 60 characters) and what
    is `valid`."""
    shown = " ".join(repr(value).split())
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    return ArmError(f"{field} = {shown}: valid: {valid}")


def checked_number(field: str, value: object, *, unit: str, valid: str = "") -> float:
    """`value` if it is a finite real number [unit] (an int or a float, not a bool or a string).

    Raises:
        ArmError: naming `field` and what is `valid` (default: a finite number [unit]).
    """
    if (isinstance(value, bool) or not isinstance(value, numbers.Real)
            or not math.isfinite(float(value))):
        raise _fail(field, value, valid or f"a finite number [{unit}]")
    return value  # type: ignore[return-value]  # a Real, kept as given (int or float)


MAX_LINK_M = 10.0
"""The longest link (and the largest offset) an arm may have [m]: far beyond a table-top arm, and
short enough that no square of a length overflows."""


def checked_length(field: str, value: object, *, least: str | None, unit: str = "m") -> float:
    """`value`, a number [m] that is > 0 (`least` ">"), >= 0 (">=") or of any sign (None), at
    most MAX_LINK_M in size.

    Raises:
        ArmError: naming `field` and what is valid.
    """
    valid = (f"a number {least} 0 and <= {MAX_LINK_M:g} [{unit}]" if least
             else f"a number from -{MAX_LINK_M:g} to {MAX_LINK_M:g} [{unit}]")
    number = checked_number(field, value, unit=unit, valid=valid)
    if (least == ">" and not number > 0) or (least == ">=" and not number >= 0) or abs(number) > MAX_LINK_M:
        raise _fail(field, value, valid)
    return number


def checked_joints(field: str, values: object, *, unit: str) -> tuple[float, ...]:
    """`values` as a tuple of exactly five finite numbers [unit], one per joint (never one number
    numpy would broadcast over all five).

    Raises:
        ArmError: naming `field` (and the joint) and what is valid.
    """
    if isinstance(values, (str, bytes)) or not isinstance(values, (Sequence, np.ndarray)) \
            or np.ndim(values) != 1 or len(values) != len(JOINT_NAMES):
        raise _fail(field, values, f"five finite numbers [{unit}], one per joint ({', '.join(JOINT_NAMES)})")
    return tuple(checked_number(f"{field}[{i}] ({JOINT_NAMES[i]})", v, unit=unit) for i, v in enumerate(values))


def check_limit_order(lower: tuple[str, tuple[float, ...]], upper: tuple[str, tuple[float, ...]], *,
                      unit: str) -> None:
    """Each joint's lower limit below its upper one; `lower` and `upper` are (field, limits).

    Raises:
        ArmError: naming the joint, both limits and what is valid.
    """
    (low_field, lows), (high_field, highs) = lower, upper
    for name, low, high in zip(JOINT_NAMES, lows, highs):
        if not low < high:
            raise ArmError(f"{high_field} of the {name} = {high!r} is not above {low_field} = "
                           f"{low!r}: valid: lower < upper [{unit}] for every joint")


def checked_gears(field: str, values: object, *, unit: str) -> tuple[float, ...]:
    """`values` as five finite, nonzero numbers [unit] (a zero gear ratio maps every angle to
    one controller reading).

    Raises:
        ArmError: naming `field` (and the joint) and what is valid.
    """
    gears = checked_joints(field, values, unit=unit)
    for i, gear in enumerate(gears):
        if gear == 0:
            raise _fail(f"{field}[{i}] ({JOINT_NAMES[i]})", gear, f"a finite number other than 0 [{unit}]")
    return gears


def checked_directions(field: str, values: object) -> tuple[int, ...]:
    """`values` as five senses of rotation, each +1 or -1.

    Raises:
        ArmError: naming `field` (and the joint) and what is valid.
    """
    signs = checked_joints(field, values, unit="+1 or -1")
    for i, sign in enumerate(signs):
        if sign not in (1, -1):
            raise _fail(f"{field}[{i}] ({JOINT_NAMES[i]})", sign, "+1 or -1")
    return tuple(int(sign) for sign in signs)


if TYPE_CHECKING:
    DEFAULT_GEOMETRY: ArmGeometry
    """The default arm's geometry (`forcetrace.arms.default_arm`), for tests, examples and
    plug-ins; forcetrace itself passes down the arm it was given."""
else:
    def __getattr__(name: str) -> ArmGeometry:
        """DEFAULT_GEOMETRY, read from the arm registry when first asked for (the registry
        builds its geometries with this module)."""
        if name == "DEFAULT_GEOMETRY":
            from forcetrace.arms import default_arm

            return default_arm().geometry
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _read_only(array: np.ndarray) -> np.ndarray:
    """`array`, made read-only (a geometry's cached arrays are shared by every caller)."""
    array.flags.writeable = False
    return array


def _joint_array(q: ArrayLike) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (5,):
        raise ArrayError(f"joint angles must have shape (..., 5), got {q.shape}")
    return q


def _point_array(p: ArrayLike) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    if p.shape[-1:] != (3,):
        raise ArrayError(f"points must have shape (..., 3), got {p.shape}")
    return p


def forward(q: ArrayLike, geometry: ArmGeometry) -> np.ndarray:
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
    if q.shape == (5,):
        try:
            return np.array(_forward_one(q, geometry))
        except ValueError:  # math.cos of an infinite angle: the array code's NaN instead
            pass
    g = geometry
    t1, t2, t23 = q[..., 0], q[..., 1], q[..., 1] + q[..., 2]
    radius = g.l2 * np.cos(t2) + g.l3 * np.cos(t23) + g.l4  # eq 11
    height = g.l1 + g.l2 * np.sin(t2) + g.l3 * np.sin(t23) - g.l5  # eq 12
    return np.stack([radius * np.cos(t1), radius * np.sin(t1), height], axis=-1)  # eqs 13-14


def _forward_one(q: np.ndarray, g: ArmGeometry) -> list[float]:
    """`forward` of one joint vector q (5,) [rad] on plain floats: the tip (x, y, z) [m].

    The same operations in the same order as the array code; math.sin/cos return the same
    floats as np.sin/cos (both libm), only without numpy's per-call overhead.
    """
    t1, t2, t3 = q[:3].tolist()
    t23 = t2 + t3
    radius = g.l2 * math.cos(t2) + g.l3 * math.cos(t23) + g.l4  # eq 11
    height = g.l1 + g.l2 * math.sin(t2) + g.l3 * math.sin(t23) - g.l5  # eq 12
    return [radius * math.cos(t1), radius * math.sin(t1), height]  # eqs 13-14


PROBE_POINTS = 5
"""How many points `ToolPose.probe_points_m` places along the probe by default."""


@dataclass(frozen=True)
class ToolPose:
    """Where the whole probe is, from all five joint angles (no tracing-pose assumption).

    Attributes:
        tip_m: Probe-ball centre, shape (..., 3), in [m] in the base frame.
        wrist_m: Wrist pitch axis point, shape (..., 3), in [m] in the base frame.
        flange_m: Tool origin (wrist + l4 along the tool), shape (..., 3), in [m].
        rotation: Tool frame in the base frame, shape (..., 3, 3): columns x (along the hand),
            y, z (up the tool axis: the probe points along -z); the roll theta5 turns x and y.
    """

    tip_m: np.ndarray
    wrist_m: np.ndarray
    flange_m: np.ndarray
    rotation: np.ndarray

    def at(self, index: int | slice) -> ToolPose:
        """The pose(s) at `index` of the leading axis (one pose for an int, some for a slice)."""
        return ToolPose(tip_m=self.tip_m[index], wrist_m=self.wrist_m[index],
                        flange_m=self.flange_m[index], rotation=self.rotation[index])

    def probe_points_m(self, count: int = PROBE_POINTS) -> np.ndarray:
        """Points along the probe from the wrist through the flange to the ball centre,
        shape (..., count, 3), in [m] (what the envelope keeps off the table and turret)."""
        wrist, flange, tip = (a[..., None, :] for a in (self.wrist_m, self.flange_m, self.tip_m))
        to_flange, to_tip = probe_fractions(count)
        first = wrist + (flange - wrist) * to_flange
        second = flange + (tip - flange) * to_tip
        return np.concatenate([first, second], axis=-2)


@functools.lru_cache(maxsize=8)
def probe_fractions(count: int) -> tuple[np.ndarray, np.ndarray]:
    """Fractions (k, 1) of the wrist-to-flange and flange-to-tip legs at which
    `ToolPose.probe_points_m` places its `count` points (computed once per count; do not
    modify the arrays)."""
    half = (count + 1) // 2
    return (np.linspace(0.0, 1.0, half)[:, None],
            np.linspace(0.0, 1.0, count - half + 1)[1:, None])


def tool_pose(q: ArrayLike, geometry: ArmGeometry) -> ToolPose:
    """The probe's pose from theta1..theta5, whatever the wrist does (eqs 1-10 unconstrained).

    The wrist pitch turns the tool in the arm's vertical plane by theta234 = theta2 + theta3 +
    theta4 (0: pointing straight down); the roll theta5 turns it about its own axis (the ball
    is on that axis, so the roll moves the tool frame, not the ball). With theta234 = 0 the
    tip equals `forward`.

    Args:
        q: Joint angles, shape (..., 5), in [rad].
        geometry: Link lengths.

    Returns:
        The tool pose (arrays with the leading shape of q).
    """
    q = _joint_array(q)
    g = geometry
    t1, t2, t23 = q[..., 0], q[..., 1], q[..., 1] + q[..., 2]
    t234, t5 = t23 + q[..., 3], q[..., 4]
    c1, s1 = np.cos(t1), np.sin(t1)
    radial = _columns(c1, s1, 0.0)
    up = _UP
    normal = _columns(-s1, c1, 0.0)
    r_wrist = g.l2 * np.cos(t2) + g.l3 * np.cos(t23)
    z_wrist = g.l1 + g.l2 * np.sin(t2) + g.l3 * np.sin(t23)
    wrist = r_wrist[..., None] * radial + z_wrist[..., None] * up
    along = np.cos(t234)[..., None] * radial + np.sin(t234)[..., None] * up  # tool x before roll
    axis = -np.sin(t234)[..., None] * radial + np.cos(t234)[..., None] * up  # tool z (up the tool)
    flange = wrist + g.l4 * along
    tip = flange - g.l5 * axis
    c5, s5 = np.cos(t5)[..., None], np.sin(t5)[..., None]
    x = c5 * along + s5 * normal
    y = -s5 * along + c5 * normal
    rotation = np.empty(x.shape + (3,))
    rotation[..., 0], rotation[..., 1], rotation[..., 2] = x, y, axis
    return ToolPose(tip_m=tip, wrist_m=wrist, flange_m=flange, rotation=rotation)


_UP = np.array([0.0, 0.0, 1.0])
"""The base frame's z axis (broadcasts against vectors of shape (..., 3))."""


def _columns(x: np.ndarray, y: np.ndarray, z: float) -> np.ndarray:
    """Vectors (..., 3) with components x, y (arrays of one shape) and z (a number)."""
    out = np.empty(np.shape(x) + (3,))
    out[..., 0], out[..., 1], out[..., 2] = x, y, z
    return out


_CHUNK = 16384
"""Poses per pass of `inverse`: the temporaries stay in cache and malloc reuses them."""
_FEW = 64
"""Below this many poses the joint limits are checked by one mask (fewer numpy calls)."""
_LANES = 64


def inverse(p: ArrayLike, geometry: ArmGeometry) -> np.ndarray:
    """Joint angles that put the tool tip at p, approach vector down, shoulder up.

    Implements eqs 16-20, 29-31, 46, 60b, 67-69. Written for speed (about 2x the time of the
    arctan2/hypot/sqrt calls it cannot avoid, see benchmarks/kinematics.py): poses are
    solved in blocks of _CHUNK with contiguous, reused temporaries, and the checks are
    min/max reductions, the full masks being built only to name an offending point.

    Args:
        p: Tip positions, shape (..., 3), in [m] in the base frame.
        geometry: Link lengths and joint limits.

    Returns:
        Joint angles theta1..theta5, shape (..., 5), in [rad].

    Raises:
        Unreachable: |C3| > 1 (eq 29), a non-finite coordinate or a joint limit, naming the
            first such point (block by block).
    """
    p = _point_array(p)
    if p.shape == (3,):
        return _inverse_one(p, geometry)
    flat = p.reshape(-1, 3)
    q = np.empty((flat.shape[0], 5))
    for start in range(0, flat.shape[0], _CHUNK):
        _inverse_block(flat[start : start + _CHUNK], q[start : start + _CHUNK], geometry)
    return q.reshape(p.shape[:-1] + (5,))


def _inverse_one(p: np.ndarray, g: ArmGeometry) -> np.ndarray:
    """`inverse` of one point p (3,) [m]: theta1..theta5 (5,) [rad].

    Plain floats, the same operations in the same order as `_inverse_block` (so the same
    angles to the last bit). np.arctan2 and np.hypot stay: math.atan2 and math.hypot differ
    from them in the last bit. A point out of reach or limits, or links so short that 2 l2 l3
    underflows to zero (the float code cannot divide by it), goes through `_inverse_block`,
    which raises the error naming it.
    """
    try:
        q = _inverse_one_or_none(p, g)
    except ZeroDivisionError:  # numpy divides by zero to inf/NaN, then refuses the point
        q = None
    return _inverse_failing(p, g) if q is None else np.array(q)


def _inverse_one_or_none(p: np.ndarray, g: ArmGeometry) -> list[float] | None:
    """`_inverse_one`'s angles [rad], or None where the block code must decide."""
    x, y, z = p.tolist()
    k1 = float(np.hypot(x, y))  # eqs 16, 19
    if g.l4:
        k1 -= g.l4
    k2 = z - g.l1 + g.l5  # eqs 17, 20
    c3 = (k1 * k1 + k2 * k2 - g.l2**2 - g.l3**2) / (2 * g.l2 * g.l3)  # eq 29
    if not -1.0 <= c3 <= 1.0:  # NaN too
        return None
    s3 = -math.sqrt(1.0 - c3 * c3)  # eq 30, shoulder up
    if s3 == 0.0:  # arm stretched
        t2 = float(np.arctan2(k2, k1))  # eq 67
    else:
        k3 = (c3 * g.l3 + g.l2) / (g.l3 * s3)  # eq 46
        t2 = float(np.arctan2(k1 - k2 * k3, -k2 - k1 * k3))  # eq 60b
    t1, t3 = float(np.arctan2(y, x)), float(np.arctan2(s3, c3))  # eqs 18, 31
    q = [t1, t2, t3, -(t2 + t3), -t1]  # eqs 68-69
    return q if _within_limits(q, g) else None


def _inverse_failing(p: np.ndarray, g: ArmGeometry) -> np.ndarray:
    """`inverse` of one point (3,) [m] that `_inverse_one` could not accept, by the block
    code: raises its Unreachable."""
    q = np.empty((1, 5))
    _inverse_block(p.reshape(1, 3), q, g)
    return q[0]


def _inverse_block(p: np.ndarray, q: np.ndarray, g: ArmGeometry) -> None:
    """`inverse` for points p of shape (n, 3), written into q of shape (n, 5)."""
    x, y, z = p.T.copy()  # contiguous
    np.arctan2(y, x, out=q[:, 0])  # eq 18
    k1 = np.hypot(x, y, out=x)  # eqs 16, 19
    if g.l4:
        k1 -= g.l4
    k2 = np.subtract(z, g.l1, out=z)
    k2 += g.l5  # eqs 17, 20
    c3 = np.multiply(k1, k1, out=y)
    c3 += k2 * k2
    c3 -= g.l2**2
    c3 -= g.l3**2
    c3 /= 2 * g.l2 * g.l3  # eq 29
    _check_reach(p, c3)
    s3 = np.multiply(c3, c3)
    np.subtract(1.0, s3, out=s3)
    np.sqrt(s3, out=s3)
    np.negative(s3, out=s3)  # eq 30, shoulder up
    np.arctan2(s3, c3, out=q[:, 2])  # eq 31
    _shoulder_angle(k1, k2, c3, s3, g, out=q[:, 1])
    np.add(q[:, 1], q[:, 2], out=q[:, 3])
    np.negative(q[:, 3], out=q[:, 3])  # eq 68
    np.negative(q[:, 0], out=q[:, 4])  # eq 69
    if len(p) < _FEW:
        _check_limits(p, q, g)
    else:
        _check_block_limits(p, q, g)


def _shoulder_angle(k1, k2, c3, s3, g: ArmGeometry, *, out: np.ndarray) -> None:
    """theta2 by eq 60b (S3 != 0) or eq 67 (S3 == 0, arm stretched), written into out.

    Reuses the storage of k2, c3 and s3 (the caller is done with them); k1 is only read.
    """
    if s3.size == 0 or s3.max() < 0.0:  # S3 <= 0 everywhere: no zero means all bent
        k3 = np.multiply(c3, g.l3, out=c3)
        k3 += g.l2
        k3 /= g.l3 * s3  # eq 46
        across = np.multiply(k2, k3, out=s3)
        np.subtract(k1, across, out=across)  # K1 - K2 K3
        k3 *= k1
        np.subtract(np.negative(k2, out=k2), k3, out=k3)  # -K2 - K1 K3
        np.arctan2(across, k3, out=out)  # eq 60b
        return
    straight = s3 == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        k3 = (g.l2 + g.l3 * c3) / (g.l3 * s3)
        bent = np.arctan2(k1 - k2 * k3, -k2 - k1 * k3)
    out[...] = np.where(straight, np.arctan2(k2, k1), bent)  # eq 67


def _check_block_limits(p: np.ndarray, q: np.ndarray, g: ArmGeometry) -> None:
    """Joint limits of a block q, shape (n, 5), by min/max reductions.

    numpy reduces an (n, 5) array along axis 0 slowly (inner loops of 5); viewed as
    (n/64, 320) the same reduction runs in long vector loops, then 64 x 5 values remain.
    """
    m = len(q) - len(q) % _LANES
    lows, highs = [q[m:]], [q[m:]]
    if m:
        head = q[:m].reshape(-1, 5 * _LANES)
        lows.append(head.min(axis=0).reshape(-1, 5))
        highs.append(head.max(axis=0).reshape(-1, 5))
    low, high = np.concatenate(lows).min(axis=0), np.concatenate(highs).max(axis=0)
    if np.all(low >= g.lower_rad) and np.all(high <= g.upper_rad):
        return
    _check_limits(p, q, g)


def _check_reach(p: np.ndarray, c3: np.ndarray) -> None:
    if c3.size == 0 or (c3.min() >= -1.0 and c3.max() <= 1.0):  # NaN fails both
        return
    index = tuple(np.argwhere(~(np.abs(c3) <= 1.0))[0])
    point = p[index]
    if not np.all(np.isfinite(point)):
        raise Unreachable(f"point {point.tolist()} is not finite")
    reach = "beyond the arm's reach" if c3[index] > 1 else "too close to the shoulder"
    raise Unreachable(
        f"point ({point[0]:.4f}, {point[1]:.4f}, {point[2]:.4f}) m is unreachable: "
        f"|C3| = {abs(float(c3[index])):.4f} > 1 (eq 29), {reach}"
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


def check_limits(q: ArrayLike, geometry: ArmGeometry) -> None:
    """Raise Unreachable if any joint angle, shape (..., 5) in [rad], is outside its limits."""
    q = _joint_array(q)
    if q.shape == (5,) and _within_limits(q.tolist(), geometry):
        return
    _check_limits(forward(q, geometry), q, geometry)


def _within_limits(q: list[float], g: ArmGeometry) -> bool:
    """True if no angle of q (5 floats) [rad] is below or above its limit (NaN is not)."""
    for angle, low, high in zip(q, g.lower_rad, g.upper_rad):
        if angle < low or angle > high:
            return False
    return True


class NominalKinematics:
    """Closed-form inverse and forward kinematics of one geometry (eqs 11-20): the paper's
    command and measure, used by the paper's algorithm and by the motion channel by default."""

    def __init__(self, geometry: ArmGeometry) -> None:
        self.geometry = geometry

    def command(self, p_base_m: np.ndarray) -> np.ndarray:
        """inverse(p) with the geometry, (5,) [rad]."""
        return inverse(p_base_m, self.geometry)

    def measure(self, q_rad: np.ndarray) -> np.ndarray:
        """forward(q) with the geometry, (3,) [m]."""
        return forward(q_rad, self.geometry)
