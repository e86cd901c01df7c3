"""The formatted input/output routines (the paper's ioutils.c): X = input*SCALE, output = X/SCALE.

Fractions exist only in the text: the input routine knows the decimal point comes 4 digits
(log10 SCALE) before the end of the stored number, the output routine prints it there.
Digits below the resolution are truncated (toward zero), so "0.00001" reads as 0. No float
is involved: the text's digits become the integer directly.
"""

from __future__ import annotations

import re

import numpy as np

from forcetrace.errors import UsageError
from forcetrace.fixedpoint.arith import SCALE, SINGLE_MAX, SINGLE_MIN

_NUMBER = re.compile(r"([+-]?)([0-9]*)(?:\.([0-9]*))?")


def _decimals(scale: int) -> int:
    digits = len(str(scale)) - 1
    if not isinstance(scale, int) or scale < 1 or scale != 10**digits:
        raise UsageError(f"scale must be a power of ten (1, 10, ..., 10000), got {scale!r}")
    return digits


def _range_text(scale: int) -> str:
    return f"{format_fixed(SINGLE_MIN, scale=scale)} to {format_fixed(SINGLE_MAX, scale=scale)}"


def parse_fixed(text: str, *, scale: int = SCALE) -> int:
    """Read a decimal number into a scaled single-width integer (X = input * SCALE).

    Args:
        text: A decimal number such as "0.1", "-.25", "+3", "2."; surrounding spaces allowed,
            no exponent.
        scale: A power of ten; its number of zeros is the number of digits kept after the
            point (1 LSB = 1/scale of the text's unit).

    Returns:
        The number times scale, digits beyond the resolution truncated toward zero
        ("0.1" -> 1000, "0.00001" -> 0, "-0.00019" -> -1 with SCALE = 10000).

    Raises:
        UsageError: The text is not such a number, or the value does not fit 16 bits
            (-3.2768 to 3.2767 with SCALE = 10000); the message says what is valid.
    """
    decimals = _decimals(scale)
    match = _NUMBER.fullmatch(text.strip()) if isinstance(text, str) else None
    if match is None or not (match.group(2) or match.group(3)):
        raise UsageError(
            f"{text!r} is not a decimal number: expected digits with an optional sign and "
            f"decimal point, such as 0.1, -0.25 or 3, in the range {_range_text(scale)}"
        )
    sign, whole, fraction = match.group(1), match.group(2).lstrip("0") or "0", match.group(3) or ""
    if len(whole) > 12:  # far beyond any width; keeps int() away from huge digit strings
        raise UsageError(f"{text.strip()[:16]}... is out of range: valid is {_range_text(scale)}")
    value = int(whole) * scale + int((fraction[:decimals]).ljust(decimals, "0") or "0")
    value = -value if sign == "-" else value
    if not SINGLE_MIN <= value <= SINGLE_MAX:
        raise UsageError(f"{text.strip()} is out of range: valid is {_range_text(scale)}")
    return value


def format_fixed(value: int, *, scale: int = SCALE) -> str:
    """Print a scaled integer with the decimal point log10(scale) digits from the end.

    Args:
        value: A scaled integer (Python or numpy int), 1 LSB = 1/scale.
        scale: A power of ten.

    Returns:
        The decimal text, e.g. 1000 -> "0.1000", -5 -> "-0.0005", 123456 -> "12.3456".

    Raises:
        UsageError: value is not an integer or scale not a power of ten.
    """
    decimals = _decimals(scale)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise UsageError(f"format_fixed prints integers (scaled values), got {value!r}")
    whole, fraction = divmod(abs(int(value)), scale)
    sign = "-" if value < 0 else ""
    return f"{sign}{whole}.{fraction:0{decimals}d}" if decimals else f"{sign}{whole}"


def parse_point_tenths_mm(text: str) -> np.ndarray:
    """Read "x y z" in metres (the MOVE command's input) into tenths of a millimetre.

    Args:
        text: Three decimal numbers in [m], separated by spaces and/or commas, e.g.
            "0.3 0 0.02" or "0.3, -0.05, 0.01".

    Returns:
        The point, int64 array of shape (3,), in [0.1 mm] (1 LSB = 1e-4 m), each coordinate
        truncated toward zero as `parse_fixed` does.

    Raises:
        UsageError: Not exactly three numbers, or one is not a valid number in range.
    """
    fields = [f for f in re.split(r"[\s,]+", text.strip()) if f] if isinstance(text, str) else []
    if len(fields) != 3:
        raise UsageError(
            f"{text!r} is not a point: expected three numbers x y z in metres, "
            f"e.g. 0.3 0 0.02 (each {_range_text(SCALE)})"
        )
    return np.array([parse_fixed(f, scale=SCALE) for f in fields], dtype=np.int64)
