"""Scaled-integer arithmetic with 16-bit single and 32-bit double width (paper, "Fixed Point
Arithmetic For Forward and Inverse Kinematics").

Representation:
    * Positions: integers in tenths of a millimetre (1 LSB = 1e-4 m).
    * Unit quantities (sines, cosines, C3, K3, ...): integers scaled by SCALE = 10000
      (1 LSB = 1e-4).
    * Angles: integers in 1/SCALE rad (1 LSB = 1e-4 rad; pi = 31416).

Width rules (the 68000's MULS 16x16 -> 32 and DIVS 32/16 -> 16):
    * Every stored *single* fits int16 [-32768, 32767]; every product and every dividend is
      formed in *double* width and must fit int32. A value that does not fit raises
      FixedPointOverflow naming the operation and the value; nothing ever wraps.
    * mul(Y, Z) = (Y * Z) / SCALE and div(W, X) = (W * SCALE) / X, in this order (the paper's
      order; the SCALE factors are never cancelled or combined), quotients truncated toward
      zero as C does.

Numbers are numpy int64 arrays (or Python ints) that merely *hold* the 16/32-bit values;
the width checks are done on whole arrays with np.any, so one pose and a million poses go
through the same code. Every check also refuses a non-integer dtype, so no float can enter
the arithmetic path unnoticed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.errors import ArrayError, FixedPointOverflow

SCALE = 10000
"""Scale of unit quantities and angles: 1 LSB = 1/SCALE (1e-4; angles 1e-4 rad)."""

SINGLE_MIN, SINGLE_MAX = -(2**15), 2**15 - 1
DOUBLE_MIN, DOUBLE_MAX = -(2**31), 2**31 - 1


def as_int_array(value: ArrayLike, what: str) -> np.ndarray:
    """Integer input as an int64 array, any shape.

    Raises:
        ArrayError: The values are not integers (floats, bools, strings).
    """
    a = np.asarray(value)
    if a.dtype.kind not in "iu":
        raise ArrayError(f"{what} must be integers (fixed-point), got dtype {a.dtype}")
    if a.dtype == np.uint64 and np.any(a > np.iinfo(np.int64).max):
        raise FixedPointOverflow(f"{what} = {int(a.max())} does not fit even 64 bits signed")
    return a.astype(np.int64, copy=False)


def _check(a: np.ndarray, what: str, low: int, high: int, width: str) -> np.ndarray:
    if a.dtype.kind != "i":
        raise ArrayError(f"fixed-point {what}: non-integer dtype {a.dtype} in the integer path")
    bad = (a < low) | (a > high)
    if np.any(bad):
        value = int(a[bad].flat[0]) if a.ndim else int(a)
        raise FixedPointOverflow(
            f"{what} = {value} does not fit the {width} width [{low}, {high}]"
        )
    return a


def single(a: ArrayLike, what: str) -> np.ndarray:
    """Check that every element fits the 16-bit single width.

    Args:
        a: Integer values, any shape.
        what: The operation or quantity, for the error message (e.g. "mul", "C3 (eq 29)").

    Returns:
        The values as an int64 array (unchanged).

    Raises:
        FixedPointOverflow: An element outside [-32768, 32767], naming ``what`` and the value.
    """
    return _check(np.asarray(a), what, SINGLE_MIN, SINGLE_MAX, "16-bit single")


def double(a: ArrayLike, what: str) -> np.ndarray:
    """Check that every element fits the 32-bit double width [-2**31, 2**31 - 1].

    Raises:
        FixedPointOverflow: An element outside, naming ``what`` and the value.
    """
    return _check(np.asarray(a), what, DOUBLE_MIN, DOUBLE_MAX, "32-bit double")


def tdiv(w: np.ndarray, x: np.ndarray | int, what: str) -> np.ndarray:
    """Integer quotient w / x truncated toward zero (C semantics), any broadcastable shapes.

    Raises:
        FixedPointOverflow: A zero divisor (the 68000's DIVS traps on it).
    """
    w, x = np.asarray(w), np.asarray(x)
    if np.any(x == 0):
        raise FixedPointOverflow(f"{what}: division by zero")
    q = np.abs(w) // np.abs(x)
    return np.where((w < 0) != (x < 0), -q, q)


def _out(result: np.ndarray, like: tuple) -> np.ndarray | int:
    return int(result) if all(np.ndim(v) == 0 for v in like) else result


def mul(y: ArrayLike, z: ArrayLike, *, what: str = "mul") -> np.ndarray | int:
    """Fixed-point product X = (Y * Z) / SCALE, the paper's order.

    Args:
        y: Single-width integers, any shape; e.g. a distance in [0.1 mm] or a unit quantity
            scaled by SCALE.
        z: Single-width integers scaled by SCALE (1 LSB = 1e-4), broadcastable with y.
        what: The quantity computed, for error messages (e.g. "x (eq 13)").

    Returns:
        The single-width result in y's unit, truncated toward zero (an int for scalar input).

    Raises:
        FixedPointOverflow: An operand or the result does not fit 16 bits, or the product
            does not fit 32 bits; the message names ``what`` and the value.
    """
    y = single(as_int_array(y, f"{what}: operand Y"), f"{what}: operand Y")
    z = single(as_int_array(z, f"{what}: operand Z"), f"{what}: operand Z")
    product = double(y * z, f"{what}: product Y*Z")
    return _out(single(tdiv(product, SCALE, what), f"{what}: (Y*Z)/SCALE"), (y, z))


def div(w: ArrayLike, x: ArrayLike, *, what: str = "div") -> np.ndarray | int:
    """Fixed-point quotient V = (W * SCALE) / X, the paper's order.

    Args:
        w: Single-width integers, any shape.
        x: Single-width non-zero integers in w's unit, broadcastable with w.
        what: The quantity computed, for error messages (e.g. "K3 (eq 46)").

    Returns:
        The single-width ratio scaled by SCALE (1 LSB = 1e-4), truncated toward zero.

    Raises:
        FixedPointOverflow: An operand, the dividend W*SCALE or the result does not fit, or x
            is zero; the message names ``what`` and the value.
    """
    w = single(as_int_array(w, f"{what}: operand W"), f"{what}: operand W")
    x = single(as_int_array(x, f"{what}: operand X"), f"{what}: operand X")
    dividend = double(w * SCALE, f"{what}: dividend W*SCALE")
    return _out(single(tdiv(dividend, x, what), f"{what}: (W*SCALE)/X"), (w, x))


def square(a: ArrayLike) -> np.ndarray | int:
    """Double-width square a*a of a single (no SCALE: e.g. [0.1 mm] -> [(0.1 mm)^2]).

    Used where the square is legitimately double width: a squared distance in tenths of a
    millimetre (4000**2 = 1.6e7) does not fit 16 bits.

    Raises:
        FixedPointOverflow: The operand does not fit 16 bits.
    """
    a = single(as_int_array(a, "square operand"), "square operand")
    return _out(double(a * a, "square"), (a,))


def ratio(num: np.ndarray, a: int, b: int, what: str) -> np.ndarray:
    """trunc(num * SCALE / (a * b)) for a double-width num and single positive a, b.

    Long division in two DIVS steps with the remainder carried, so no intermediate leaves
    32 bits even though num * SCALE would: q, r = num / a; result = (q*SCALE + (r*SCALE)/a) / b.
    Exact (equal to the infinitely precise quotient truncated toward zero).

    Args:
        num: Double-width integers, any shape, with |num| <= a * b (a unit quantity results).
        a: Single-width positive divisor.
        b: Single-width positive divisor.
        what: The quantity, for error messages.

    Returns:
        The single-width result scaled by SCALE.

    Raises:
        FixedPointOverflow: An intermediate or the result does not fit its width.
    """
    sign = np.where(num < 0, -1, 1)
    n = double(np.abs(num), what)
    q, r = n // a, n % a
    high = double(q * SCALE, f"{what}: q*SCALE")
    low = tdiv(double(r * SCALE, f"{what}: r*SCALE"), a, what)
    return single(sign * (double(high + low, what) // b), what)
