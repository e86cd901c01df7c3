"""The JSON shape format.

One object with a "name" (optional; default: the file's stem), an optional "height_m" and
exactly one of:
- "outline": [[x, y], ...] vertices in [m] in the force-table frame (closed implicitly; a
  repeated closing point is dropped; clockwise is reoriented counter-clockwise);
- "circle": {"radius": r, "centre": [x, y] (optional)} in [m];
- "ellipse": {"a": a, "b": b, "centre": [x, y] (optional), "angle_deg": t (optional)}: semi-axes
  a along x and b along y in [m], then turned t degrees counter-clockwise about its centre;
- "rounded_rectangle": {"width": w, "height": h, "radius": r} in [m], centred on the origin.

"center" is read as "centre". Any other key, at the top or inside a primitive, is refused with
the list of valid keys, so that a misspelt key is never silently ignored.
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

TOP_KEYS = ("name", "height_m", *GEOMETRY_KEYS)
"""Every key a shape JSON object may have."""

PRIMITIVE_KEYS = {
    "circle": ("radius", "centre"),
    "ellipse": ("a", "b", "centre", "angle_deg"),
    "rounded_rectangle": ("width", "height", "radius"),
}
"""Every key each primitive may have ("center" is taken as "centre")."""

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
    _known_keys(document, TOP_KEYS, "shape JSON")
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
    return primitives.circle_outline(radius, centre_m=_centre(fields))


def _ellipse(value: Any) -> np.ndarray:
    fields = _fields(value, "ellipse", ("a", "b"))
    a_m = _positive(fields["a"], "ellipse a")
    b_m = _positive(fields["b"], "ellipse b")
    centre = _centre(fields)
    outline = primitives.ellipse_outline(a_m, b_m, centre_m=centre)
    angle = math.radians(_number(fields.get("angle_deg", 0.0), "ellipse angle_deg"))
    if angle == 0.0:
        return outline
    c, s = math.cos(angle), math.sin(angle)
    return (outline - centre) @ np.array([[c, s], [-s, c]]) + centre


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
    """The primitive's keys ("center" as "centre"), checked: the required ones present, no
    unknown or doubled one."""
    if not isinstance(value, dict) or any(key not in value for key in required):
        raise ShapeError(f'shape JSON "{what}" must be an object with {", ".join(required)} in m')
    if "center" in value and "centre" in value:
        raise ShapeError(f'shape JSON "{what}" has both "centre" and "center"; give one')
    fields = {("centre" if key == "center" else key): item for key, item in value.items()}
    _known_keys(fields, PRIMITIVE_KEYS[what], f'shape JSON "{what}"')
    return fields


def _known_keys(document: dict, valid: tuple[str, ...], what: str) -> None:
    unknown = [key for key in document if key not in valid]
    if unknown:
        raise ShapeError(f"{what} has unknown key {_short(unknown[0])}; valid keys: {', '.join(valid)}")


def _centre(fields: dict) -> tuple[float, float]:
    return _pair(fields.get("centre", [0.0, 0.0]), "centre")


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
