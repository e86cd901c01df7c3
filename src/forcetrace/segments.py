"""A closed outline simplified into lines and circular arcs within a tolerance (for CAD, CNC).

Greedy from the sharpest corner: each segment runs from a vertex as far along the outline as a
straight line, or a circular arc through its first, middle and last vertices, keeps every
vertex it spans, and the middle of every chord between them, within the tolerance; the longer of the two wins (the line on a tie). Arcs are
written as DXF bulges: bulge = tan(included angle / 4), positive counter-clockwise.

Lengths in the caller's unit (the export uses [mm]).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.errors import ForcetraceError

MAX_ARC_RAD = 1.5 * math.pi
"""Largest included angle of one arc [rad] (a full circle is split into at least two)."""


class SegmentError(ForcetraceError, ValueError):
    """An outline or tolerance the fit cannot use."""


@dataclass(frozen=True)
class Segment:
    """One line or arc of a closed chain.

    Attributes:
        start: Start point, shape (2,).
        end: End point, shape (2,) (the next segment's start).
        bulge: 0 for a line; tan(included angle / 4) for an arc, + counter-clockwise.
    """

    start: np.ndarray
    end: np.ndarray
    bulge: float = 0.0

    @property
    def is_arc(self) -> bool:
        """True for an arc."""
        return self.bulge != 0.0


def fit_lines_arcs(ring: ArrayLike, tolerance: float) -> list[Segment]:
    """Lines and arcs through a closed outline, every vertex within `tolerance` of them.

    Args:
        ring: Outline vertices, shape (n, 2), n >= 3, closed implicitly.
        tolerance: Largest distance of a vertex from its segment (> 0), same unit as ring.

    Returns:
        Segments end to end, the last ending where the first starts.

    Raises:
        SegmentError: fewer than 3 vertices, non-finite numbers, or a tolerance <= 0.
    """
    xy = _vertices(ring)
    if not (math.isfinite(tolerance) and tolerance > 0.0):
        raise SegmentError(f"tolerance {tolerance!r} is not valid; valid: a positive length")
    n = len(xy)
    first = _sharpest_corner(xy)
    chain = np.vstack([np.roll(xy, -first, axis=0), xy[first:first + 1]])  # n + 1, closed
    segments = []
    i = 0
    while i < n:
        line_end = _reach(chain, i, tolerance, _fits_line)
        arc_end = _reach(chain, i, tolerance, _fits_arc) if line_end < n else i
        if arc_end > line_end and arc_end - i >= 2:
            segments.append(Segment(chain[i], chain[arc_end], _bulge(chain, i, arc_end)))
            i = arc_end
        else:
            segments.append(Segment(chain[i], chain[line_end]))
            i = line_end
    return segments


def segment_points(segment: Segment, *, step_rad: float = math.radians(2.0)) -> np.ndarray:
    """Points along a segment (k, 2), start and end included (arcs every step_rad)."""
    if not segment.is_arc:
        return np.vstack([segment.start, segment.end])
    centre, radius, start_angle, sweep = arc_geometry(segment)
    count = max(2, int(math.ceil(abs(sweep) / step_rad)) + 1)
    angles = start_angle + np.linspace(0.0, sweep, count)
    return centre + radius * np.column_stack([np.cos(angles), np.sin(angles)])


def arc_geometry(segment: Segment) -> tuple[np.ndarray, float, float, float]:
    """(centre (2,), radius, start angle [rad], signed sweep [rad]) of an arc segment."""
    sweep = 4.0 * math.atan(segment.bulge)
    chord = segment.end - segment.start
    length = float(np.hypot(*chord))
    radius = length / (2.0 * abs(math.sin(sweep / 2.0)))
    middle = (segment.start + segment.end) / 2.0
    normal = np.array([-chord[1], chord[0]]) / length
    # centre offset along the chord's left normal: + for sweeps below pi, - beyond (CCW)
    offset = radius * math.cos(sweep / 2.0) * math.copysign(1.0, sweep)
    centre = middle + normal * offset
    start_angle = math.atan2(*(segment.start - centre)[::-1])
    return centre, radius, start_angle, sweep


def _vertices(ring: ArrayLike) -> np.ndarray:
    xy = np.asarray(ring, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2 or not np.all(np.isfinite(xy)):
        raise SegmentError("an outline must be finite [x, y] pairs, shape (n, 2)")
    if len(xy) > 1 and np.allclose(xy[0], xy[-1]):
        xy = xy[:-1]
    if len(xy) < 3:
        raise SegmentError(f"an outline needs at least 3 vertices, got {len(xy)}")
    return xy


def _sharpest_corner(xy: np.ndarray) -> int:
    """Index of the vertex with the largest turning angle (a segment should start at a corner)."""
    before = xy - np.roll(xy, 1, axis=0)
    after = np.roll(xy, -1, axis=0) - xy
    turn = np.abs(np.arctan2(before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0],
                             np.einsum("ij,ij->i", before, after)))
    return int(np.argmax(turn))


def _reach(chain: np.ndarray, i: int, tolerance: float,
           fits: Callable[[np.ndarray, float], bool]) -> int:
    """The farthest vertex index j > i (at most len(chain) - 1) with fits(chain[i:j+1])."""
    last = len(chain) - 1
    j = i + 1
    while j < last and fits(chain[i:j + 2], tolerance):
        j += 1
    return j


def _fits_line(points: np.ndarray, tolerance: float) -> bool:
    chord = points[-1] - points[0]
    length = float(np.hypot(*chord))
    if length <= tolerance:
        return bool(np.max(np.linalg.norm(points - points[0], axis=1)) <= tolerance)
    offsets = points - points[0]
    distance = np.abs(offsets[:, 0] * chord[1] - offsets[:, 1] * chord[0]) / length
    along = offsets @ chord / length
    return bool(np.max(distance) <= tolerance and along.min() >= -tolerance
                and along.max() <= length + tolerance)


def _fits_arc(points: np.ndarray, tolerance: float) -> bool:
    if len(points) < 3:
        return False
    circle = _circle(points[0], points[len(points) // 2], points[-1])
    if circle is None:
        return False
    centre, radius = circle
    # vertices and chord midpoints: a polygon's corners all lie on its circumcircle, its
    # chords do not (the sagitta between two vertices must be within the tolerance too)
    probes = np.vstack([points, (points[1:] + points[:-1]) / 2.0])
    if float(np.max(np.abs(np.linalg.norm(probes - centre, axis=1) - radius))) > tolerance:
        return False
    angles = np.unwrap(np.arctan2(points[:, 1] - centre[1], points[:, 0] - centre[0]))
    steps = np.diff(angles)
    monotone = bool(np.all(steps > 0) or np.all(steps < 0))
    return monotone and abs(float(angles[-1] - angles[0])) <= MAX_ARC_RAD


def _circle(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The circle through three points (centre, radius), or None if they are collinear."""
    d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    scale = max(float(np.ptp(np.vstack([a, b, c]), axis=0).max()), 1e-300)
    if abs(d) <= 1e-12 * scale**2:
        return None
    a2, b2, c2 = a @ a, b @ b, c @ c
    centre = np.array([a2 * (b[1] - c[1]) + b2 * (c[1] - a[1]) + c2 * (a[1] - b[1]),
                       a2 * (c[0] - b[0]) + b2 * (a[0] - c[0]) + c2 * (b[0] - a[0])]) / d
    return centre, float(np.linalg.norm(a - centre))


def _bulge(chain: np.ndarray, i: int, j: int) -> float:
    """tan(sweep / 4) of the arc through chain[i], its middle vertex and chain[j]."""
    points = chain[i:j + 1]
    circle = _circle(points[0], points[len(points) // 2], points[-1])
    if circle is None:
        return 0.0
    centre = circle[0]
    angles = np.unwrap(np.arctan2(points[:, 1] - centre[1], points[:, 0] - centre[0]))
    return math.tan(float(angles[-1] - angles[0]) / 4.0)
