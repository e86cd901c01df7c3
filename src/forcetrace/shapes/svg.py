"""SVG input: one closed <path> outline, flattened to a polygon in [m] in the table frame.

Path data: M/m, L/l, H/h, V/v, C/c, S/s, Q/q, T/t, A/a, Z/z, absolute and relative. Curves are
flattened with a chord error below 0.01 mm. The file must hold exactly one <path> with exactly
one closed subpath (ended by Z, or ending on its first point); no `transform` attributes.

Units (how SVG user units map to metres):
- root `width` and `height` with an absolute unit (mm, cm, in, pt, pc, q, px; px = 1/96 in) and
  a `viewBox`: one user unit = width / viewBox-width (the same scale in y is required);
- `width`/`height` with a unit but no `viewBox`: one user unit = 1 px = 25.4/96 mm (CSS);
- no `width`/`height`: one user unit = 1 mm;
- a `width`/`height` without a unit, or in %, is an error (ambiguous).

Placement: SVG x maps to table x and SVG y (down the page) to table -y, so the drawing appears
as drawn when plotted with y up; the outline's bounding-box centre is put at the table origin.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ElementTree

import numpy as np

from forcetrace.errors import ShapeError
from forcetrace.shapes.primitives import CHORD_TOLERANCE_M, arc_segments
from forcetrace.shapes.shape import MAX_VERTICES, Shape, shape_from_outline

_UNIT_M = {
    "mm": 1e-3,
    "cm": 1e-2,
    "q": 0.25e-3,
    "in": 0.0254,
    "pt": 0.0254 / 72,
    "pc": 0.0254 / 6,
    "px": 0.0254 / 96,
}
_LENGTH = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*([a-zA-Z%]*)\s*$")
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_MAX_COORDINATE = 1e6
"""Largest magnitude of a path number in user units (an outline is at most 120 mm across)."""
_MAX_SEGMENTS = MAX_VERTICES
"""Most chords one curve may be flattened into (more means a curve far too large)."""
MAX_SVG_BYTES = 1 << 20
"""Largest SVG document accepted [bytes] (an outline is a few kB)."""
_MIN_RADIUS_RATIO = 1e-9
"""Arcs whose smaller radius is below this fraction of the larger one are degenerate; an arc
whose end points are closer than this fraction of its radius is omitted (as for equal ends)."""
_OTHER_SHAPES = ("rect", "circle", "ellipse", "polygon", "polyline", "line", "text", "use")


def shape_from_svg_text(text: str, *, name: str) -> Shape:
    """Parse an SVG document holding one closed path into a Shape.

    Args:
        text: The SVG document.
        name: The shape's name.

    Returns:
        The validated Shape, outline in [m] in the table frame, centred on the table origin.

    Raises:
        ShapeError: Not SVG, not exactly one closed path, or unsupported content.
    """
    if len(text) > MAX_SVG_BYTES:
        raise ShapeError(f"SVG file is {len(text)} bytes; valid: at most {MAX_SVG_BYTES} (one outline)")
    root = _parse_xml(text)
    metres_per_unit = user_unit_m(root)
    d = _single_path_data(root)
    points = path_points(d, tolerance=CHORD_TOLERANCE_M / metres_per_unit)
    centre = (points.min(axis=0) + points.max(axis=0)) / 2
    xy_m = (points - centre) * metres_per_unit * np.array([1.0, -1.0])
    return shape_from_outline(name, xy_m)


def _parse_xml(text: str) -> ElementTree.Element:
    if "<!DOCTYPE" in text.upper() or "<!ENTITY" in text.upper():
        raise ShapeError("SVG file declares a DOCTYPE or entities; valid: plain SVG without them")
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as exc:
        raise ShapeError(f"shape file is not valid SVG/XML ({exc})") from None
    if _tag(root) != "svg":
        raise ShapeError(f"SVG root element is <{_tag(root)}>; valid: <svg>")
    return root


def _tag(element: ElementTree.Element) -> str:
    return element.tag.rsplit("}", 1)[-1] if isinstance(element.tag, str) else ""


def user_unit_m(root: ElementTree.Element) -> float:
    """Metres per SVG user unit of a document (see the module docstring for the rules)."""
    width, height = root.get("width"), root.get("height")
    if width is None and height is None:
        return 1e-3
    if width is None or height is None:
        raise ShapeError("SVG has only one of width/height; valid: both (with units) or neither")
    width_m, height_m = _length_m(width), _length_m(height)
    view_box = root.get("viewBox")
    if view_box is None:
        return _UNIT_M["px"]
    box = _view_box(view_box)
    scale_x, scale_y = width_m / box[2], height_m / box[3]
    if not math.isclose(scale_x, scale_y, rel_tol=1e-6):
        raise ShapeError(
            "SVG width/height and viewBox scale x and y differently; valid: the same scale"
        )
    return scale_x


def _length_m(text: str) -> float:
    match = _LENGTH.match(text)
    unit = match.group(2).lower() if match else None
    if match is None or unit not in _UNIT_M or float(match.group(1)) <= 0:
        raise ShapeError(
            f"SVG length {text!r} is not valid; valid: a positive number with a unit "
            f"({', '.join(_UNIT_M)}), or no width/height at all (then 1 user unit = 1 mm)"
        )
    return float(match.group(1)) * _UNIT_M[unit]


def _view_box(text: str) -> list[float]:
    numbers = _NUMBER.findall(text)
    if len(numbers) != 4 or float(numbers[2]) <= 0 or float(numbers[3]) <= 0:
        raise ShapeError(f"SVG viewBox {text!r} is not valid; valid: 'min-x min-y width height'")
    return [float(v) for v in numbers]


def _single_path_data(root: ElementTree.Element) -> str:
    """The `d` of the document's only <path>; raises on transforms and other shapes."""
    paths = []
    for element in root.iter():
        tag = _tag(element)
        if element.get("transform") is not None:
            raise ShapeError(f"SVG <{tag}> has a transform; valid: no transform attributes")
        if tag in _OTHER_SHAPES:
            raise ShapeError(f"SVG has a <{tag}>; valid: exactly one <path> element")
        if tag == "path":
            paths.append(element.get("d", ""))
    if len(paths) != 1:
        raise ShapeError(f"SVG has {len(paths)} <path> elements; valid: exactly one")
    return paths[0]


class _Scanner:
    """Reads numbers, flags and command letters from SVG path data."""

    def __init__(self, d: str) -> None:
        self.d = d
        self.pos = 0

    def _skip(self) -> None:
        while self.pos < len(self.d) and self.d[self.pos] in " \t\r\n,":
            self.pos += 1

    def command(self) -> str | None:
        """The next command letter, or None at a number (implicit repeat) or the end."""
        self._skip()
        if self.pos < len(self.d) and self.d[self.pos].isalpha():
            self.pos += 1
            return self.d[self.pos - 1]
        return None

    def at_end(self) -> bool:
        self._skip()
        return self.pos >= len(self.d)

    def number(self) -> float:
        self._skip()
        match = _NUMBER.match(self.d, self.pos)
        if match is None:
            raise ShapeError(f"SVG path data: expected a number at {self._where()}")
        self.pos = match.end()
        value = float(match.group())
        if not math.isfinite(value) or abs(value) > _MAX_COORDINATE:
            raise ShapeError(
                f"SVG path data: number {match.group()!r} is out of range; valid: |v| <= 1e6"
            )
        return value

    def flag(self) -> bool:
        self._skip()
        if self.pos >= len(self.d) or self.d[self.pos] not in "01":
            raise ShapeError(f"SVG path data: expected an arc flag 0 or 1 at {self._where()}")
        self.pos += 1
        return self.d[self.pos - 1] == "1"

    def _where(self) -> str:
        return f"character {self.pos} ({self.d[self.pos:self.pos + 12]!r})"


def path_points(d: str, *, tolerance: float) -> np.ndarray:
    """Flatten SVG path data holding one closed subpath into polygon vertices.

    Args:
        d: The path's `d` attribute.
        tolerance: Largest chord error of flattened curves, in user units.

    Returns:
        Vertices, shape (n, 2), in user units (SVG y down), closing point not repeated.

    Raises:
        ShapeError: Malformed data, or not exactly one closed subpath.
    """
    builder = _PathBuilder(tolerance)
    scanner = _Scanner(d)
    command = scanner.command()
    if command not in ("M", "m"):
        raise ShapeError("SVG path data must start with M or m; valid: 'M x y L ... Z'")
    builder.run(command, scanner)
    while not scanner.at_end():
        builder.run(scanner.command() or builder.repeat_command(), scanner)
    return builder.outline()


class _PathBuilder:
    """Executes path commands, collecting the points of each subpath."""

    def __init__(self, tolerance: float) -> None:
        self.tolerance = tolerance
        self.budget = MAX_VERTICES
        """Vertices the outline may still take: curves are refused before they are flattened."""
        self.subpaths: list[tuple[list[np.ndarray], bool]] = []
        self.current = np.zeros(2)
        self.last_control: np.ndarray | None = None
        self.last_command = ""

    def repeat_command(self) -> str:
        """The command implied by a number after a command's arguments (M repeats as L)."""
        if self.last_command in "Zz":
            raise ShapeError("SVG path data: numbers after Z; valid: a command letter")
        return {"M": "L", "m": "l"}.get(self.last_command, self.last_command)

    def run(self, command: str, scanner: _Scanner) -> None:
        handler = _HANDLERS.get(command.upper())
        if handler is None:
            raise ShapeError(f"SVG path command {command!r} is not valid; valid: MLHVCSQTAZ")
        relative = command.islower()
        handler(self, scanner, relative)
        if command.upper() not in "CSQT":
            self.last_control = None
        self.last_command = command

    def point(self, scanner: _Scanner, relative: bool) -> np.ndarray:
        p = np.array([scanner.number(), scanner.number()])
        return p + self.current if relative else p

    def add(self, points: np.ndarray) -> None:
        points = np.atleast_2d(points)
        self.spend(len(points))
        if not self.subpaths or self.subpaths[-1][1]:
            self.subpaths.append(([self.current.copy()], False))
        self.subpaths[-1][0].extend(points)
        self.current = points[-1].copy()

    def spend(self, count: float) -> int:
        """Take `count` vertices from the budget (checked before a curve is flattened)."""
        if not count <= self.budget:
            raise ShapeError(f"SVG path needs more than {MAX_VERTICES} vertices at 0.01 mm chord "
                             "error; valid: one outline at most 120 mm across")
        self.budget -= int(count)
        return int(count)

    def outline(self) -> np.ndarray:
        drawn = [(pts, closed) for pts, closed in self.subpaths if len(pts) > 1]
        if len(drawn) != 1:
            raise ShapeError(f"SVG path has {len(drawn)} subpaths; valid: exactly one outline")
        points, closed = drawn[0]
        xy = np.array(points)
        if not closed and np.linalg.norm(xy[-1] - xy[0]) > self.tolerance:
            raise ShapeError("SVG path is not closed; valid: a closed outline (end with Z)")
        return xy


def _move(b: _PathBuilder, s: _Scanner, relative: bool) -> None:
    b.current = b.point(s, relative and b.last_command != "")
    b.subpaths.append(([b.current.copy()], False))


def _line(b: _PathBuilder, s: _Scanner, relative: bool) -> None:
    b.add(b.point(s, relative))


def _horizontal(b: _PathBuilder, s: _Scanner, relative: bool) -> None:
    x = s.number() + (b.current[0] if relative else 0.0)
    b.add(np.array([x, b.current[1]]))


def _vertical(b: _PathBuilder, s: _Scanner, relative: bool) -> None:
    y = s.number() + (b.current[1] if relative else 0.0)
    b.add(np.array([b.current[0], y]))


def _close(b: _PathBuilder, s: _Scanner, relative: bool) -> None:
    if not b.subpaths:
        return
    points, _ = b.subpaths[-1]
    b.subpaths[-1] = (points, True)
    b.current = points[0].copy()


def _reflected(b: _PathBuilder, kinds: str) -> np.ndarray:
    if b.last_control is not None and b.last_command.upper() in kinds:
        return 2 * b.current - b.last_control
    return b.current.copy()


def _cubic(b: _PathBuilder, s: _Scanner, relative: bool, smooth: bool = False) -> None:
    p1 = _reflected(b, "CS") if smooth else b.point(s, relative)
    p2, p3 = b.point(s, relative), b.point(s, relative)
    b.add(cubic_points(b.current, p1, p2, p3, b.tolerance, max_segments=b.budget))
    b.last_control = p2


def _quadratic(b: _PathBuilder, s: _Scanner, relative: bool, smooth: bool = False) -> None:
    p1 = _reflected(b, "QT") if smooth else b.point(s, relative)
    p2 = b.point(s, relative)
    p0 = b.current
    b.add(cubic_points(p0, p0 + 2 / 3 * (p1 - p0), p2 + 2 / 3 * (p1 - p2), p2, b.tolerance,
                       max_segments=b.budget))
    b.last_control = p1


def _arc(b: _PathBuilder, s: _Scanner, relative: bool) -> None:
    rx, ry, rotation_deg = abs(s.number()), abs(s.number()), s.number()
    large, sweep = s.flag(), s.flag()
    end = b.point(s, relative)
    b.add(arc_points(b.current, end, rx, ry, rotation_deg, large, sweep, b.tolerance,
                     max_segments=b.budget))


_HANDLERS = {
    "M": _move,
    "L": _line,
    "H": _horizontal,
    "V": _vertical,
    "Z": _close,
    "C": _cubic,
    "S": lambda b, s, r: _cubic(b, s, r, smooth=True),
    "Q": _quadratic,
    "T": lambda b, s, r: _quadratic(b, s, r, smooth=True),
    "A": _arc,
}


def cubic_points(p0, p1, p2, p3, tolerance: float, *, max_segments: int = _MAX_SEGMENTS) -> np.ndarray:
    """Points along a cubic Bezier after p0, with chord error below `tolerance`.

    A chord over parameter step h deviates by at most h^2/8 max|B''|, and
    |B''| <= 6 max(|p0 - 2 p1 + p2|, |p1 - 2 p2 + p3|).

    Args:
        p0, p1, p2, p3: Control points, shape (2,).
        tolerance: Largest chord error, same unit as the points.
        max_segments: Most chords allowed (ShapeError before anything is computed if more).

    Returns:
        shape (n, 2), ending at p3, not including p0.
    """
    p = np.array([p0, p1, p2, p3], dtype=float)
    bound = 6 * max(np.linalg.norm(p[0] - 2 * p[1] + p[2]), np.linalg.norm(p[1] - 2 * p[2] + p[3]))
    n = _segments(math.sqrt(bound / (8 * tolerance)), max_segments)
    t = np.linspace(0.0, 1.0, n + 1)[1:, None]
    u = 1 - t
    return u**3 * p[0] + 3 * u * u * t * p[1] + 3 * u * t * t * p[2] + t**3 * p[3]


def arc_points(start, end, rx, ry, rotation_deg, large, sweep, tolerance, *,
               max_segments: int = _MAX_SEGMENTS) -> np.ndarray:
    """Points along an SVG elliptical arc after `start` (SVG 1.1 F.6.5 endpoint conversion).

    Args:
        start, end: End points, shape (2,).
        rx, ry: Radii (scaled up if too small to reach, per the SVG rules).
        rotation_deg: x-axis rotation of the ellipse [deg].
        large, sweep: The large-arc and sweep flags.
        tolerance: Largest chord error, same unit as the points.
        max_segments: Most chords allowed (ShapeError before anything is computed if more).

    Returns:
        shape (n, 2), ending at `end`, not including `start`.
    """
    start, end = np.asarray(start, float), np.asarray(end, float)
    unit = float(np.linalg.norm(start - end)) / 2  # work in units of the half chord
    if rx == 0 or ry == 0 or unit <= _MIN_RADIUS_RATIO * max(rx, ry):
        return end[None, :]  # SVG: a zero radius draws a line; no arc to the same point
    if min(rx, ry) < _MIN_RADIUS_RATIO * max(rx, ry):
        raise ShapeError(f"SVG arc radii {rx:g}, {ry:g} are degenerate; valid: ratio > 1e-9")
    grow = max(1.0, unit / max(rx, ry))  # radii too small to reach are scaled up anyway
    rx, ry = rx / unit * grow, ry / unit * grow
    phi = math.radians(rotation_deg)
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    x1, y1 = (float(v) for v in rot.T @ ((start - end) / (2 * unit)))
    scale = (x1 / rx) ** 2 + (y1 / ry) ** 2
    if scale > 1:
        rx, ry = rx * math.sqrt(scale), ry * math.sqrt(scale)
    num = rx * rx * ry * ry - rx * rx * y1 * y1 - ry * ry * x1 * x1
    den = rx * rx * y1 * y1 + ry * ry * x1 * x1
    factor = math.sqrt(max(0.0, num / den)) * (-1 if large == sweep else 1)
    centre_prime = factor * np.array([rx * y1 / ry, -ry * x1 / rx])
    centre = rot @ centre_prime * unit + (start + end) / 2
    theta1 = math.atan2((y1 - centre_prime[1]) / ry, (x1 - centre_prime[0]) / rx)
    theta2 = math.atan2((-y1 - centre_prime[1]) / ry, (-x1 - centre_prime[0]) / rx)
    delta = (theta2 - theta1) % (2 * math.pi)
    if not sweep:
        delta -= 2 * math.pi
    n = _segments(arc_segments(max(rx, ry), delta, tolerance / unit), max_segments)
    theta = theta1 + delta * np.linspace(0.0, 1.0, n + 1)[1:]
    local = np.column_stack([rx * np.cos(theta), ry * np.sin(theta)]) * unit
    points = local @ rot.T + centre
    points[-1] = end
    return points


def _segments(count: float, limit: int = _MAX_SEGMENTS) -> int:
    """A chord count, at least 1; raises when a curve would need more than `limit`."""
    if not count <= limit:
        raise ShapeError(
            "SVG curve needs too many segments at 0.01 mm chord error; valid: an outline at "
            "most 120 mm across"
        )
    return max(1, math.ceil(count))
