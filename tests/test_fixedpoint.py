"""Fixed-point arithmetic (paper, "Fixed Point Arithmetic"): widths, truncation, the worked
example, integer trig against numpy, the fixed/float kinematics bound, formatted I/O."""

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY
from dataclasses import replace
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forcetrace import fixedpoint as fp
from forcetrace.arm import kinematics
from forcetrace.errors import ArrayError, FixedPointOverflow, Unreachable, UsageError

SCALE = fp.SCALE
singles = st.integers(fp.SINGLE_MIN, fp.SINGLE_MAX)
doubles = st.integers(fp.DOUBLE_MIN, fp.DOUBLE_MAX)

BOUND_M = 0.2e-3  # issue 2: fixed inverse read back through float forward, everywhere
GOAL_M = 0.1e-3  # the goal; measured 0.066 mm on a 0.4 mm grid (see test below)
SIN_MAX_LSB = 0.6
ATAN2_MAX_LSB = 1.25
FIXED_FORWARD_MAX_M = 0.3e-3  # fixed forward vs float forward: two truncating /SCALE steps per
# coordinate; measured max 0.266 mm over 9.6e6 points 0.2 mm apart in the workspace


def _truncated(value: Fraction) -> int:
    return int(value)  # int() of a Fraction truncates toward zero, as C does


def test_the_papers_worked_example():
    x = fp.parse_fixed("0.1")
    assert x == 1000
    y = fp.mul(x, x)  # Y = (X*X)/SCALE = 1000000 / 10000
    assert y == 100
    assert fp.format_fixed(y) == "0.0100"


@given(singles, singles)
def test_mul_is_the_truncated_scaled_product_or_overflows(y, z):
    exact = _truncated(Fraction(y * z, SCALE))
    if fp.SINGLE_MIN <= exact <= fp.SINGLE_MAX:
        assert fp.mul(y, z) == exact
    else:
        with pytest.raises(FixedPointOverflow, match=r"\(Y\*Z\)/SCALE = -?\d+ does not fit"):
            fp.mul(y, z)


@given(singles, singles.filter(lambda v: v != 0))
def test_div_is_the_truncated_scaled_quotient_or_overflows(w, x):
    exact = _truncated(Fraction(w * SCALE, x))
    if fp.SINGLE_MIN <= exact <= fp.SINGLE_MAX:
        assert fp.div(w, x) == exact
    else:
        with pytest.raises(FixedPointOverflow, match="16-bit single"):
            fp.div(w, x)


def test_truncation_is_toward_zero():
    assert fp.mul(-3, 5000) == -1  # -1.5 -> -1, not -2
    assert fp.mul(3, 5000) == 1
    assert fp.div(-1, 3) == -3333
    assert fp.div(1, -3) == -3333
    assert fp.tdiv(np.array([-7, 7]), 2, "t").tolist() == [-3, 3]


def test_vectorised_arithmetic_equals_scalar():
    y = np.array([[1000, -2500], [32767, -32768]])
    z = np.array([5000, 3])
    expected = [[fp.mul(int(a), int(b)) for a, b in zip(row, z)] for row in y]
    np.testing.assert_array_equal(fp.mul(y, z), expected)


def test_single_width_overflow_raises_naming_the_operation_and_value():
    with pytest.raises(FixedPointOverflow, match=r"mul: \(Y\*Z\)/SCALE = 107367"):
        fp.mul(32767, 32767)
    with pytest.raises(FixedPointOverflow, match=r"div: \(W\*SCALE\)/X = 40000"):
        fp.div(4, 1)
    with pytest.raises(FixedPointOverflow, match="operand Y = 32768"):
        fp.mul(32768, 1)
    with pytest.raises(FixedPointOverflow, match="16-bit"):
        fp.single(np.array([0, -32769]), "x")


def test_double_width_overflow_raises():
    fp.double(np.array([fp.DOUBLE_MAX, fp.DOUBLE_MIN]), "edge")  # fits
    with pytest.raises(FixedPointOverflow, match=r"x = 2147483648 does not fit the 32-bit"):
        fp.double(2**31, "x")
    with pytest.raises(FixedPointOverflow, match="atan2 y"):
        fp.atan2(2**31, 1)
    with pytest.raises(FixedPointOverflow, match="32-bit"):
        fp.ratio(np.array([2**31]), 100, 100, "r")
    assert fp.square(-32768) == 2**30  # a single squared always fits double


def test_division_by_zero_raises():
    with pytest.raises(FixedPointOverflow, match="division by zero"):
        fp.div(1, 0)


def test_floats_are_refused():
    with pytest.raises(ArrayError, match="integers"):
        fp.mul(0.5, 1000)
    with pytest.raises(ArrayError, match="integers"):
        fp.inverse(np.array([0.3, 0.0, 0.02]))
    with pytest.raises(ArrayError, match=r"\(\.\.\., 3\)"):
        fp.inverse(np.array([3000, 0]))


@given(doubles, st.integers(1, fp.SINGLE_MAX), st.integers(1, fp.SINGLE_MAX))
def test_ratio_is_the_exact_truncated_quotient(num, a, b):
    exact = _truncated(Fraction(num * SCALE, a * b))
    try:
        got = fp.ratio(np.array([num]), a, b, "r")[0]
    except FixedPointOverflow:
        assert not abs(num) <= a * b  # only fails outside the documented domain
        return
    assert got == exact


def test_sin_and_cos_against_numpy_on_every_single_angle():
    a = np.arange(fp.SINGLE_MIN, fp.SINGLE_MAX + 1)
    assert np.max(np.abs(fp.sin(a) - np.sin(a / SCALE) * SCALE)) <= SIN_MAX_LSB
    assert np.max(np.abs(fp.cos(a) - np.cos(a / SCALE) * SCALE)) <= SIN_MAX_LSB
    assert fp.sin(fp.HALF_PI) == SCALE and fp.cos(0) == SCALE and fp.sin(0) == 0


@pytest.mark.parametrize("limit", [20, 4000, 2**16, fp.DOUBLE_MAX])
def test_atan2_against_numpy(limit):
    rng = np.random.default_rng(limit)
    y, x = rng.integers(-limit, limit, size=(2, 100_000), endpoint=True)
    error = np.abs(fp.atan2(y, x) - np.arctan2(y, x) * SCALE)
    error = np.minimum(error, 2 * np.pi * SCALE - error)  # +pi and -pi are the same angle
    assert np.max(error) <= ATAN2_MAX_LSB


def test_atan2_quadrants_and_special_cases():
    assert fp.atan2(0, 0) == 0
    assert fp.atan2(0, -5) == fp.PI
    assert fp.atan2(7, 0) == fp.HALF_PI and fp.atan2(-7, 0) == -fp.HALF_PI
    assert fp.atan2(3, 3) == 7854 and fp.atan2(-3, -3) == -23562


@given(st.integers(0, fp.DOUBLE_MAX))
def test_isqrt_is_exact(n):
    assert fp.isqrt(n) == math.isqrt(n)
    root = fp.isqrt_round(n)
    assert abs(Fraction(root) - Fraction(math.isqrt(4 * n)) / 2) <= Fraction(1, 2)
    assert abs(root * root - n) <= root  # nearest: |r^2 - n| <= r


def test_isqrt_of_a_negative_number_raises():
    with pytest.raises(FixedPointOverflow, match="negative"):
        fp.isqrt(-1)


def test_the_arithmetic_path_is_integer_only(monkeypatch):
    def no_float(*args, **kwargs):
        raise AssertionError("float transcendental called in the fixed-point path")

    for name in ("sin", "cos", "tan", "arctan", "arctan2", "sqrt", "hypot", "exp", "log"):
        monkeypatch.setattr(np, name, no_float)
    for name in ("sin", "cos", "atan", "atan2", "sqrt", "hypot"):
        monkeypatch.setattr(math, name, no_float)
    p = np.array([[3000, 500, 200], [2200, -800, 50]])
    q = fp.inverse(p)
    x = fp.forward(q)
    for value in (q, x, fp.sin(q), fp.atan2(p[:, 1], p[:, 0]), fp.isqrt(p[:, 0])):
        assert value.dtype == np.int64
    with pytest.raises(ArrayError, match="non-integer dtype"):
        fp.single(np.array([1.0]), "float sneaking in")


# --- kinematics ----------------------------------------------------------------------------

points_tenths = st.tuples(
    st.integers(2200, 3800), st.integers(-800, 800), st.integers(50, 400)
).map(np.array)


@settings(max_examples=300)
@given(points_tenths)
def test_fixed_inverse_through_float_forward_within_the_bound(p):
    q = fp.inverse(p)
    assert q.dtype == np.int64 and q.shape == (5,)
    back = kinematics.forward(q / SCALE, DEFAULT_GEOMETRY)
    assert np.linalg.norm(back - p * 1e-4) <= BOUND_M


def test_fixed_float_bound_on_a_dense_grid_meets_the_goal():
    x, y, z = np.meshgrid(
        np.arange(2200, 3801, 4), np.arange(-800, 801, 4), np.arange(50, 401, 50), indexing="ij"
    )
    p = np.stack([x, y, z], axis=-1)  # 401 x 401 x 8 points, 0.4 mm apart in x and y
    q = fp.inverse(p)
    error = np.linalg.norm(kinematics.forward(q / SCALE, DEFAULT_GEOMETRY) - p * 1e-4, axis=-1)
    assert np.max(error) <= GOAL_M
    np.testing.assert_array_equal(q[..., 3], -(q[..., 1] + q[..., 2]))  # theta234 = 0
    np.testing.assert_array_equal(q[..., 4], -q[..., 0])  # theta15 = 0


@given(points_tenths)
def test_fixed_forward_matches_float_forward(p):
    q = fp.inverse(p)
    x = fp.forward(q)
    assert x.dtype == np.int64
    assert np.linalg.norm(x * 1e-4 - kinematics.forward(q / SCALE, DEFAULT_GEOMETRY)) <= FIXED_FORWARD_MAX_M


@given(st.lists(points_tenths, min_size=1, max_size=6))
def test_fixed_vectorised_equals_scalar(points):
    batch = np.stack(points)
    q = fp.inverse(batch)
    for point, row in zip(batch, q):
        np.testing.assert_array_equal(fp.inverse(point), row)
        np.testing.assert_array_equal(fp.inverse(point.tolist()), row)
    np.testing.assert_array_equal(fp.forward(q)[0], fp.forward(q[0]))


def test_fixed_unreachable_points_raise():
    with pytest.raises(Unreachable, match=r"\(9000, 0, 0\) \[0.1 mm\].*beyond"):
        fp.inverse(np.array([[3000, 0, 200], [9000, 0, 0]]))
    with pytest.raises(Unreachable, match="joint 1 \\(waist\\)"):
        fp.inverse([-3000, 100, 200])


def test_fixed_geometry_with_l2_not_l3_has_a_hole_at_the_shoulder():
    g = fp.FixedGeometry.from_geometry(replace(DEFAULT_GEOMETRY, l2=0.2, l3=0.24))
    with pytest.raises(Unreachable, match="too close"):
        fp.inverse([200, 0, g.l1 - g.l5], geometry=g)


def test_a_nearly_straight_elbow_overflows_k3_instead_of_a_wrong_angle():
    with pytest.raises(FixedPointOverflow, match=r"K3 \(eq 46\)"):
        fp.inverse([4300, 0, 1100])  # C3 = 0.91: K3 = (1 + C3) / S3 = -4.6 does not fit


def test_coordinates_beyond_single_width_overflow():
    with pytest.raises(FixedPointOverflow, match="40000"):
        fp.inverse([40000, 0, 0])


# --- formatted input/output ----------------------------------------------------------------


def test_format_fixed_prints_the_point_four_digits_from_the_end():
    assert fp.format_fixed(1000) == "0.1000"
    assert fp.format_fixed(-5) == "-0.0005"
    assert fp.format_fixed(0) == "0.0000"
    assert fp.format_fixed(np.int64(-32768)) == "-3.2768"
    assert fp.format_fixed(123, scale=10) == "12.3"
    assert fp.format_fixed(7, scale=1) == "7"


def test_every_single_round_trips_through_text():
    for value in range(fp.SINGLE_MIN, fp.SINGLE_MAX + 1, 7):
        assert fp.parse_fixed(fp.format_fixed(value)) == value
    assert fp.parse_fixed(fp.format_fixed(fp.SINGLE_MAX)) == fp.SINGLE_MAX


@given(st.decimals(min_value="-3.2767", max_value="3.2767", allow_nan=False, places=7))
def test_parse_truncates_below_the_resolution(number):
    text = format(number, "f")
    assert fp.parse_fixed(text) == _truncated(Fraction(text) * SCALE)


def test_parse_examples():
    assert fp.parse_fixed("0.00001") == 0
    assert fp.parse_fixed("-0.00019") == -1
    assert fp.parse_fixed(" +.5 ") == 5000
    assert fp.parse_fixed("3.") == 30000
    assert fp.parse_fixed("-3.2768") == fp.SINGLE_MIN
    assert fp.parse_fixed("25", scale=1000) == 25000


@pytest.mark.parametrize("text", ["", " ", ".", "-", "1e-3", "--1", "0x10", "1,5", "1.2.3",
                                  "abc", "nan", "inf", "- 1", "١٢"])
def test_bad_text_raises_usage_error_saying_what_is_valid(text):
    with pytest.raises(UsageError, match="expected digits with an optional sign"):
        fp.parse_fixed(text)


@pytest.mark.parametrize("text", ["3.2768", "-3.2769", "5", "9" * 5000])
def test_out_of_range_text_raises_usage_error_with_the_range(text):
    with pytest.raises(UsageError, match=r"valid is -3.2768 to 3.2767"):
        fp.parse_fixed(text)


def test_bad_scale_and_non_integers_are_refused():
    with pytest.raises(UsageError, match="power of ten"):
        fp.parse_fixed("1", scale=1024)
    with pytest.raises(UsageError, match="integers"):
        fp.format_fixed(0.5)
    with pytest.raises(UsageError, match="integers"):
        fp.format_fixed(True)


def test_parse_point_in_metres_to_tenths_of_a_millimetre():
    p = fp.parse_point_tenths_mm("0.3 -0.05,0.00019")
    assert p.dtype == np.int64 and p.tolist() == [3000, -500, 1]
    assert fp.parse_point_tenths_mm(" 0.3, 0, 0.02 ").tolist() == [3000, 0, 200]
    np.testing.assert_array_equal(fp.inverse(p), fp.inverse([3000, -500, 1]))


@pytest.mark.parametrize("text", ["0.3 0", "0.3 0 0.02 1", "", "x y z"])
def test_parse_point_refuses_anything_but_three_numbers(text):
    with pytest.raises(UsageError, match="three numbers x y z in metres|expected digits"):
        fp.parse_point_tenths_mm(text)
