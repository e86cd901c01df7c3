"""Every number a user types, read one way: finite, in range, or one line saying what is valid.

Command-line options (``--seed``, ``--start X,Y``, ``--dpi``, ``--place DX,DY,DEG``, ...), the
shell's typed answers and the sweep's plan all read their numbers through `parse_number` or
`parse_numbers` here, so that ``1e308``, ``nan``, ``inf``, ``--``, a 5000-digit integer or a
lone surrogate is refused the same way everywhere (a `UsageError`: exit 2, one line), never an
OverflowError, a TypeError or a NaN point further down. `number_option` / `numbers_option` wrap
them as argparse types.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from forcetrace.errors import UsageError

MAX_TEXT = 64
"""Longest number text read [characters] (a double needs at most 24; a longer text is refused
before any conversion, so a 5000-digit integer costs nothing)."""

_INTEGER = re.compile(r"[+-]?[0-9]+")


@dataclass(frozen=True)
class Range:
    """The values a number may take.

    Attributes:
        low: Smallest value allowed.
        high: Largest value allowed.
        unit: Unit shown in messages ("m", "deg", "dpi", ...; "" for none).
        integer: Only whole numbers (written without a point or an exponent).
        low_open: ``low`` itself is not allowed (0 < x).
    """

    low: float
    high: float
    unit: str = ""
    integer: bool = False
    low_open: bool = False

    def contains(self, value: float) -> bool:
        """True if `value` is in the range."""
        above = value > self.low if self.low_open else value >= self.low
        return above and value <= self.high

    def describe(self) -> str:
        """The range in words: "a whole number from 0 to 100", "a number 0 < x <= 10 mm"."""
        unit = f" {self.unit}" if self.unit else ""
        kind = "a whole number" if self.integer else "a number"
        if self.low_open:
            return f"{kind} {_fmt(self.low)} < x <= {_fmt(self.high)}{unit}"
        return f"{kind} from {_fmt(self.low)} to {_fmt(self.high)}{unit}"


DIRECTION_COMPONENT = Range(-1e6, 1e6)
"""Each component of a typed direction ("DX,DY": any length, bounded so its length is finite)."""


def _fmt(value: float) -> str:
    return str(int(value)) if float(value).is_integer() and abs(value) < 1e18 else f"{value:g}"


def parse_number(text: object, *, allowed: Range, what: str = "") -> float:
    """One number from typed text, checked against `allowed`.

    Args:
        text: What was typed (anything: a non-string is refused, not converted).
        allowed: The values accepted.
        what: The option or field, for the message ("--dpi", "seed"; "" for none).

    Returns:
        The value (an int when ``allowed.integer``).

    Raises:
        UsageError: Not a number, not finite, not whole where a whole number is asked for, or
            out of range; the message names `what` and what is valid.
    """
    prefix = f"{what}: " if what else ""
    valid = f"valid: {allowed.describe()}"
    if not isinstance(text, str):
        raise UsageError(f"{prefix}no number given; {valid}")
    stripped = text.strip()
    if not stripped or len(stripped) > MAX_TEXT:
        given = "nothing" if not stripped else f"{len(stripped)} characters"
        raise UsageError(f"{prefix}{given} is not a number; {valid}")
    value = whole_number(stripped) if allowed.integer else _real(stripped)
    if value is None:
        kind = "a whole number" if allowed.integer else "a finite number"
        raise UsageError(f"{prefix}{shown(stripped)} is not {kind}; {valid}")
    if not allowed.contains(value):
        raise UsageError(f"{prefix}{shown(stripped)} is out of range; {valid}")
    return value


def parse_numbers(text: object, *, allowed: Sequence[Range], names: Sequence[str],
                  what: str = "") -> tuple[float, ...]:
    """A comma list of numbers ("X,Y", "DX,DY,DEG"), each checked against its range.

    Args:
        text: What was typed.
        allowed: One Range per number, in order.
        names: The numbers' names, in order ("DX", "DY", "DEG").
        what: The option, for the message ("--start"; "" for none).

    Raises:
        UsageError: Not exactly len(allowed) comma-separated numbers, or one of them invalid.
    """
    form = ",".join(names)
    prefix = f"{what} " if what else ""
    if not isinstance(text, str) or len(text) > MAX_TEXT * len(allowed) \
            or len(parts := text.split(",")) != len(allowed):
        given = shown(text) if isinstance(text, str) else "nothing"
        raise UsageError(f"{prefix}{given} is not valid; valid: {form}, {len(allowed)} numbers "
                         "separated by commas")
    return tuple(parse_number(part, allowed=bounds, what=f"{prefix}{name}")
                 for part, bounds, name in zip(parts, allowed, names))


def number_option(allowed: Range) -> Callable[[str], float]:
    """An argparse ``type=`` reading one number in `allowed` (a one-line usage error otherwise)."""
    def read(text: str) -> float:
        try:
            return parse_number(text, allowed=allowed)
        except UsageError as error:
            raise argparse.ArgumentTypeError(str(error)) from None
    read.__name__ = "number"
    return read


def numbers_option(allowed: Sequence[Range], *, names: Sequence[str]) -> Callable[[str], tuple[float, ...]]:
    """An argparse ``type=`` reading a comma list of numbers (see `parse_numbers`)."""
    def read(text: str) -> tuple[float, ...]:
        try:
            return parse_numbers(text, allowed=allowed, names=names)
        except UsageError as error:
            raise argparse.ArgumentTypeError(str(error)) from None
    read.__name__ = "numbers"
    return read


def looks_like_number_list(text: str) -> bool:
    """True for a comma list whose first item is a negative number ("-0.01,0.005,10"): an option
    value, not an option name, although it starts with '-'."""
    head = text.split(",", 1)[0]
    if "," not in text or not head.startswith("-"):
        return False
    try:
        float(head)
    except ValueError:
        return False
    return True


def whole_number(text: str) -> int | None:
    """The integer `text` spells (digits, an optional sign; no point, exponent or '_'), or None."""
    return int(text) if _INTEGER.fullmatch(text) else None


def _real(text: str) -> float | None:
    try:
        value = float(text)
    except (ValueError, OverflowError):
        return None
    return value if math.isfinite(value) else None


def shown(text: str) -> str:
    """The typed text as it can be printed (escaped, shortened)."""
    shown = text.encode("unicode_escape", errors="backslashreplace").decode("ascii")
    return repr(shown if len(shown) <= 40 else shown[:37] + "...")
