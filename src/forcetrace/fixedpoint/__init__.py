"""The paper's scaled-integer (fixed-point) arithmetic and kinematics.

Positions in tenths of a millimetre, unit quantities and angles scaled by SCALE = 10000
(1 LSB = 1e-4, angles 1e-4 rad), 16-bit single / 32-bit double width with overflow raised.

Modules: `arith` (widths, mul, div), `trig` (sin, cos, atan2, isqrt), `kinematics`
(inverse, forward), `formatted` (parse_fixed, format_fixed, parse_point_tenths_mm).
"""

from forcetrace.fixedpoint.arith import (
    DOUBLE_MAX,
    DOUBLE_MIN,
    SCALE,
    SINGLE_MAX,
    SINGLE_MIN,
    div,
    double,
    mul,
    ratio,
    single,
    square,
    tdiv,
)
from forcetrace.fixedpoint.formatted import format_fixed, parse_fixed, parse_point_tenths_mm
from forcetrace.fixedpoint.fixed_kinematics import (
    DEFAULT_FIXED_GEOMETRY,
    FixedGeometry,
    forward,
    inverse,
)
from forcetrace.fixedpoint.trig import HALF_PI, PI, TWO_PI, atan2, cos, isqrt, isqrt_round, sin

__all__ = [
    "DEFAULT_FIXED_GEOMETRY",
    "DOUBLE_MAX",
    "DOUBLE_MIN",
    "HALF_PI",
    "PI",
    "SCALE",
    "SINGLE_MAX",
    "SINGLE_MIN",
    "TWO_PI",
    "FixedGeometry",
    "atan2",
    "cos",
    "div",
    "double",
    "format_fixed",
    "forward",
    "inverse",
    "isqrt",
    "isqrt_round",
    "mul",
    "parse_fixed",
    "parse_point_tenths_mm",
    "ratio",
    "single",
    "sin",
    "square",
    "tdiv",
]
