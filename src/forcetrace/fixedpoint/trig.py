"""Integer-only sin, cos, atan2 and square root (the paper's funcs.c).

Angles are integers in 1/SCALE rad (1 LSB = 1e-4 rad, pi = 31416, 2*pi = 62832); sines and
cosines are scaled by SCALE (1 LSB = 1e-4). The tables are built once at import from the
definitions (as C's constant tables would be written out); every call after that is integer
arithmetic only: table look-ups, shifts, integer products and quotients.

Accuracy (measured in tests/test_fixedpoint.py against numpy on every input that matters):
    * sin, cos: at most 0.5 LSB + 1e-6 (a rounded quarter-wave table, one entry per LSB of angle).
    * atan2: at most 1 LSB (256-segment table of atan on [0, 1] in 1/(4*SCALE) rad, linearly
      interpolated; inputs normalised to 16 bits).
    * isqrt: exact floor; isqrt_round: nearest integer.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.errors import FixedPointOverflow
from forcetrace.fixedpoint.arith import SCALE, as_int_array, double, single

PI = 31416
"""pi in [1/SCALE rad], rounded to the nearest LSB."""
HALF_PI = 15708
TWO_PI = 62832

_SIN_TABLE = np.rint(np.sin(np.arange(HALF_PI + 1) / SCALE) * SCALE).astype(np.int64)
"""sin(k * 1e-4 rad) * SCALE for k = 0..HALF_PI: one entry per angle LSB (all fit int16)."""

_FINE = 4
"""The atan table's unit: 1/(4*SCALE) rad, so pi = 125664 and pi/4 = 31416 fits int16."""
_ATAN_BITS = 8
_RATIO_BITS = 15
_ATAN_TABLE = np.rint(
    np.arctan(np.arange(2**_ATAN_BITS + 1) / 2**_ATAN_BITS) * SCALE * _FINE
).astype(np.int64)
"""atan(i / 256) in [1/(4*SCALE) rad] for i = 0..256 (all fit int16)."""


def _ints(a: ArrayLike, what: str) -> np.ndarray:
    return single(as_int_array(a, what), what)


def _out(result: np.ndarray, *inputs: np.ndarray) -> np.ndarray | int:
    return int(result) if all(np.ndim(v) == 0 for v in inputs) else result


def sin(angle: ArrayLike) -> np.ndarray | int:
    """Integer sine.

    Args:
        angle: Single-width angles, any shape, in [1/SCALE rad] (1 LSB = 1e-4 rad).

    Returns:
        sin(angle) scaled by SCALE (1 LSB = 1e-4), same shape; an int for scalar input.

    Raises:
        FixedPointOverflow: An angle does not fit 16 bits.
    """
    a = _ints(angle, "sin argument")
    return _out(_sin(a), a)


def cos(angle: ArrayLike) -> np.ndarray | int:
    """Integer cosine: cos(a) = sin(a + pi/2). Units as in `sin`."""
    a = _ints(angle, "cos argument")
    return _out(_sin(a + HALF_PI), a)


def _sin(a: np.ndarray) -> np.ndarray:
    a = np.mod(a, TWO_PI)  # [0, 2 pi)
    negative = a >= PI
    a = np.where(negative, a - PI, a)  # [0, pi)
    a = np.where(a > HALF_PI, PI - a, a)  # [0, pi/2]
    value = _SIN_TABLE[a]
    return np.where(negative, -value, value)


def atan2(y: ArrayLike, x: ArrayLike) -> np.ndarray | int:
    """Integer four-quadrant arctangent, the angle of the vector (x, y).

    Args:
        y: Double-width integers, any shape, in any unit (only the ratio y/x counts).
        x: Double-width integers in y's unit, broadcastable with y.

    Returns:
        Angles in [1/SCALE rad] in [-PI, PI] (1 LSB = 1e-4 rad), single width; atan2(0, 0) = 0
        and atan2(0, x < 0) = PI, as C's atan2 does for +0.

    Raises:
        FixedPointOverflow: An input does not fit 32 bits.
    """
    y = double(as_int_array(y, "atan2 y"), "atan2 y")
    x = double(as_int_array(x, "atan2 x"), "atan2 x")
    y, x = np.broadcast_arrays(y, x)
    return _out(_atan2(y, x), y, x)


def _normalise(ay: np.ndarray, ax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shift both magnitudes right by the fewest bits that make the larger fit 16 bits."""
    big = np.maximum(ay, ax)
    top = np.zeros_like(big)  # floor(log2(big)) by binary search, 0 for big = 0
    for step in (16, 8, 4, 2, 1):
        top = top + np.where((big >> (top + step)) > 0, step, 0)
    shift = np.maximum(top - 15, 0)
    return ay >> shift, ax >> shift


def _atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    ay, ax = _normalise(np.abs(y), np.abs(x))
    steep = ay > ax
    num, den = np.where(steep, ax, ay), np.maximum(ay, ax)
    den = np.maximum(den, 1)
    t = double((num << _RATIO_BITS) + den // 2, "atan2 ratio") // den  # rounded, [0, 2**15]
    index = t >> (_RATIO_BITS - _ATAN_BITS)
    frac = t & (2 ** (_RATIO_BITS - _ATAN_BITS) - 1)
    lo = _ATAN_TABLE[np.minimum(index, 2**_ATAN_BITS - 1)]
    hi = _ATAN_TABLE[np.minimum(index + 1, 2**_ATAN_BITS)]
    half = 2 ** (_RATIO_BITS - _ATAN_BITS - 1)
    fine = lo + (((hi - lo) * frac + half) >> (_RATIO_BITS - _ATAN_BITS))
    fine = np.where(index >= 2**_ATAN_BITS, _ATAN_TABLE[-1], fine)  # ratio exactly 1
    fine = np.where(steep, HALF_PI * _FINE - fine, fine)
    fine = np.where(x < 0, PI * _FINE - fine, fine)
    angle = (fine + _FINE // 2) // _FINE  # round to the nearest LSB
    return np.where(y < 0, -angle, angle)


def isqrt(n: ArrayLike) -> np.ndarray | int:
    """Integer square root floor(sqrt(n)), digit by digit (16 steps, shifts and compares).

    Args:
        n: Non-negative double-width integers, any shape, e.g. a squared distance in
            [(0.1 mm)^2] or a unit quantity squared scaled by SCALE**2.

    Returns:
        floor(sqrt(n)), same shape, in the square root of n's unit (up to 46340: check the
        width where it is stored).

    Raises:
        FixedPointOverflow: n does not fit 32 bits or is negative.
    """
    n = double(as_int_array(n, "isqrt argument"), "isqrt argument")
    root, _ = _isqrt(n)
    return _out(root, n)


def isqrt_round(n: ArrayLike) -> np.ndarray | int:
    """Integer square root rounded to the nearest integer. Units and errors as `isqrt`."""
    n = double(as_int_array(n, "isqrt argument"), "isqrt argument")
    root, remainder = _isqrt(n)
    return _out(root + (remainder > root), n)  # n >= (r + 1/2)**2 <=> n - r*r > r


def _isqrt(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if np.any(n < 0):
        raise FixedPointOverflow(f"isqrt argument = {int(n[n < 0].flat[0])} is negative")
    rest, root, bit = n.copy(), np.zeros_like(n), 1 << 30
    for _ in range(16):
        trial = root + bit
        take = rest >= trial
        rest = np.where(take, rest - trial, rest)
        root = np.where(take, (root >> 1) + bit, root >> 1)
        bit >>= 2
    return root, rest
