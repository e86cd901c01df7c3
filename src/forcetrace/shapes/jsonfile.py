"""The JSON shape format.

One object with a "name" (optional; default: the file's stem), an optional "height_m" and
exactly one of:
- "outline": [[x, y], ...] vertices in [m] in the force-table frame (closed implicitly; a
  repeated closing point is dropped; clockwise is reoriented counter-clockwise);
- "circle": {"radius": r, "centre": [x, y] (optional)} in [m];
- "ellipse": {"a": a, "b": b, "centre": [x, y] (optional)}, semi-axes along x and y in [m];
- "rounded_rectangle": {"width": w, "height": h, "radius": r} in [m], centred on the origin.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from forcetrace.errors import ShapeError
from forcetrace.shapes import primitives
from forcetrace.shapes.shape import DEFAULT_HEIGHT_M, Shape, shape_from_outline

GEOMETRY_KEYS = ("outline", "circle", "ellipse", "rounded_rectangle")
"""The keys of which a shape JSON object has exactly one."""

_VALID = 'valid: {"name": ..., "outline": [[x, y], ...]} in m, or "circle"/"ellipse"'


def shape_from_json_text(text: str, *, default_name: str) -> Shape:
    """Parse a shape JSON document.

    Args:
        text: The JSON document.
        default_name: Name used when the document has no "name".

    Returns:
        The validated Shape.

    Raises:
        ShapeError: Not JSON, or not a valid shape document (the message says what is valid).
    """
    try:
        document = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise ShapeError(f"shape file is not JSON ({_one_line(exc)}); {_VALID}") from None
    return shape_from_json_dict(document, default_name=default_name)


def shape_from_json_dict(document: Any, *, default_name: str) -> Shape:
    """Make a Shape from a decoded shape JSON object (see the module docstring)."""
    if not isinstance(document, dict):
        raise ShapeError(f"shape JSON must be an object, got {type(document).__name__}; {_VALID}")
    if not document:
        raise ShapeError(f"shape JSON is empty; {_VALID}")
    name = document.get("name", default_name)
    if not isinstance(name, str) or not name.strip():
        raise ShapeError(f"shape JSON 'name' must be a non-empty string, got {name!r}")
    height_m = _number(document.get("height_m", DEFAULT_HEIGHT_M), "height_m")
    return shape_from_outline(name, _geometry(document), height_m=height_m)


def _geometry(document: dict) -> np.ndarray:
    """The outline vertices the document describes, shape (n, 2), [m]."""
    present = [key for key in GEOMETRY_KEYS if key in document]
    if len(present) != 1:
        raise ShapeError(
            f"shape JSON must have exactly one of {', '.join(GEOMETRY_KEYS)}; got "
            f"{present or 'none'}"
        )
    key = present[0]
    builder = {
        "outline": _outline,
        "circle": _circle,
        "ellipse": _ellipse,
        "rounded_rectangle": _rounded_rectangle,
    }[key]
    return builder(document[key])


def _outline(value: Any) -> np.ndarray:
    if not isinstance(value, list) or not value:
        raise ShapeError('shape JSON "outline" must be a non-empty list of [x, y] in m')
    return np.array([_pair(point, "outline point") for point in value], dtype=float)


def _circle(value: Any) -> np.ndarray:
    fields = _fields(value, "circle", ("radius",))
    radius = _positive(fields["radius"], "circle radius")
    return primitives.circle_outline(radius, centre_m=_centre(value))


def _ellipse(value: Any) -> np.ndarray:
    fields = _fields(value, "ellipse", ("a", "b"))
    a_m = _positive(fields["a"], "ellipse a")
    b_m = _positive(fields["b"], "ellipse b")
    return primitives.ellipse_outline(a_m, b_m, centre_m=_centre(value))


def _rounded_rectangle(value: Any) -> np.ndarray:
    fields = _fields(value, "rounded_rectangle", ("width", "height", "radius"))
    width = _positive(fields["width"], "rounded_rectangle width")
    height = _positive(fields["height"], "rounded_rectangle height")
    radius = _positive(fields["radius"], "rounded_rectangle radius")
    if radius > min(width, height) / 2:
        raise ShapeError(
            f"rounded_rectangle radius {radius} m is too large; valid: at most "
            f"min(width, height) / 2 = {min(width, height) / 2} m"
        )
    if width > 1.0 or height > 1.0:
        raise ShapeError("rounded_rectangle is too large; valid: width, height of a few cm")
    return primitives.rounded_rectangle_outline(width, height, radius)


def _fields(value: Any, what: str, required: tuple[str, ...]) -> dict:
    if not isinstance(value, dict) or any(key not in value for key in required):
        raise ShapeError(f'shape JSON "{what}" must be an object with {", ".join(required)} in m')
    return value


def _centre(value: dict) -> tuple[float, float]:
    return _pair(value.get("centre", [0.0, 0.0]), "centre")


def _pair(value: Any, what: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ShapeError(f"{what} {_short(value)} is not valid; valid: [x, y] numbers in m")
    return _number(value[0], what), _number(value[1], what)


def _positive(value: Any, what: str) -> float:
    number = _number(value, what)
    if not 0.0 < number <= 1.0:
        raise ShapeError(f"{what} {number!r} is not valid; valid: a positive length in m (<= 1)")
    return number


def _number(value: Any, what: str) -> float:
    """A finite float from a JSON number (not a bool, a string or null)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ShapeError(f"{what} {_short(value)} is not valid; valid: a finite number")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise ShapeError(f"{what} {_short(value)} is not finite; valid: a finite number")
    return number


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())
