"""A closed outline simplified into lines and circular arcs within a tolerance (for CAD, CNC).

Three passes:

1. Runs, greedy from the sharpest corner: each run takes as many following vertices as a
   straight line fits (the orthogonal least-squares line of the run, every vertex within the
   tolerance) or, only where it is longer, an arc fits (the least-squares circle, every vertex
   and chord middle within the tolerance, a radius at most `max_radius`, the angle monotone)
   *and* the arc beats the best line over its span by more than the tolerance. A straight
   edge traced with noise is one line, never a shallow arc of a huge radius.
2. Short runs between two lines vanish when every vertex of theirs lies within CORNER_SLACK
   times the tolerance of the two lines meeting at their intersection: a traced sharp corner's
   few scattered vertices (chord middles included; the probe ball rolls round a convex corner, and the compensated
   points there scatter more) come back as a sharp corner, not as a short chamfer.
3. Ends: two lines meet where their fitted lines intersect (a corner stays sharp) when that is
   within CORNER_REACH tolerances of one of their vertices; elsewhere a segment ends at its last
   vertex projected onto its line. An arc runs through its ends and
   its middle vertex.

Arcs are written as DXF bulges: bulge = tan(included angle / 4), positive counter-clockwise.
Lengths in the caller's unit (the export uses [mm]).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.errors import ForcetraceError

MAX_ARC_RAD = 1.5 * math.pi
"""Largest included angle of one arc [rad] (a full circle is split into at least two)."""

ARC_RADIUS_FACTOR = 2.0
"""An arc's radius is at most this many times the outline's size (unless max_radius is given)."""

CORNER_SLACK = 2.0
"""A short run's vertices within this many tolerances of a corner of its neighbours' lines
make it part of the corner."""

CORNER_REACH = 8.0
"""Two lines meet at their intersection only when it lies within this many tolerances of one of
their vertices (two short, noisy lines turning a little cross far away)."""

CORNER_MIN_RAD = math.radians(3.0)
"""Two lines meet at their intersection only when they turn by at least this much."""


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

    @property
    def radius(self) -> float:
        """The arc's radius (infinite for a line)."""
        return arc_geometry(self)[1] if self.is_arc else math.inf


@dataclass(frozen=True)
class _Run:
    """Vertices first..last of the chain, fitted by a line (point, unit direction) or an arc."""

    first: int
    last: int
    arc: bool
    point: np.ndarray
    direction: np.ndarray


def fit_lines_arcs(ring: ArrayLike, tolerance: float, *, max_radius: float | None = None) -> list[Segment]:
    """Lines and arcs through a closed outline, its vertices within about `tolerance` of them.

    Args:
        ring: Outline vertices, shape (n, 2), n >= 3, closed implicitly.
        tolerance: Largest distance of a vertex from its run's line or arc (> 0), same unit as
            ring.
        max_radius: Largest arc radius (same unit); default ARC_RADIUS_FACTOR x the outline's
            size.

    Returns:
        Segments end to end, the last ending where the first starts.

    Raises:
        SegmentError: fewer than 3 vertices, non-finite numbers, or a tolerance <= 0.
    """
    xy = _vertices(ring)
    if not (math.isfinite(tolerance) and tolerance > 0.0):
        raise SegmentError(f"tolerance {tolerance!r} is not valid; valid: a positive length")
    size = float(np.max(np.ptp(xy, axis=0)))
    limit = ARC_RADIUS_FACTOR * size if max_radius is None else float(max_radius)
    first = _sharpest_corner(xy)
    chain = np.vstack([np.roll(xy, -first, axis=0), xy[first:first + 1]])  # n + 1, closed
    runs = _absorb_short(chain, _runs(chain, tolerance, limit), tolerance)
    return _segments(chain, runs, tolerance)


def _runs(chain: np.ndarray, tolerance: float, max_radius: float) -> list[_Run]:
    """Pass 1: the chain cut into line and arc runs sharing their end vertices."""
    n = len(chain) - 1
    runs: list[_Run] = []
    i = 0
    while i < n:
        line_end = _reach(chain, i, lambda pts: _line_error(pts) <= tolerance)
        arc_end = i
        if line_end < n:
            arc_end = _reach(chain, i, lambda pts: _arc_ok(pts, tolerance, max_radius))
        if arc_end > line_end and arc_end - i >= 2 and \
                _line_error(chain[i:arc_end + 1]) > _arc_error(chain[i:arc_end + 1]) + tolerance:
            runs.append(_Run(i, arc_end, True, chain[i], np.zeros(2)))
            i = arc_end
        else:
            point, direction = _line(chain[i:line_end + 1])
            runs.append(_Run(i, line_end, False, point, direction))
            i = line_end
    return runs


def _absorb_short(chain: np.ndarray, runs: list[_Run], tolerance: float) -> list[_Run]:
    """Pass 2: drop a line run between two lines when the two, meeting at their intersection,
    hold its vertices and chord middles within CORNER_SLACK tolerances (the previous run then
    ends where it ended)."""
    changed = True
    while changed and len(runs) > 3:
        changed = False
        for k in range(len(runs)):
            before, middle, after = runs[k - 1], runs[k], runs[(k + 1) % len(runs)]
            if before.arc or middle.arc or after.arc:
                continue
            corner = _intersection(before, after)
            if corner is None or not _near(corner, _run_vertices(chain, before, middle, after), tolerance):
                continue
            vertices = chain[middle.first:middle.last + 1]
            probes = np.vstack([vertices, (vertices[1:] + vertices[:-1]) / 2.0])
            legs = (Segment(_on(before, chain[before.first]), corner), Segment(corner, _on(after, chain[after.last])))
            gaps = np.minimum(*(_distance_to_line_segment(probes, leg) for leg in legs))
            if float(np.max(gaps)) <= CORNER_SLACK * tolerance:
                runs[k - 1] = _Run(before.first, middle.last, False, before.point, before.direction)
                del runs[k]
                changed = True
                break
    return runs


def _segments(chain: np.ndarray, runs: list[_Run], tolerance: float) -> list[Segment]:
    """Pass 3: each run's ends (corners where two lines meet), then its segment."""
    ends = []
    for k, run in enumerate(runs):
        after = runs[(k + 1) % len(runs)]
        shared = chain[run.last]
        corner = _intersection(run, after) if not (run.arc or after.arc) else None
        if corner is None or not _near(corner, _run_vertices(chain, run, after), tolerance):
            corner = _on(run, shared) if not run.arc else (_on(after, shared) if not after.arc else shared)
        ends.append(corner)
    segments = []
    for k, run in enumerate(runs):
        start, end = ends[k - 1], ends[k]
        if run.arc:
            middle = chain[(run.first + run.last) // 2]
            segments.append(Segment(start, end, _bulge_through(start, middle, end)))
        else:
            segments.append(Segment(start, end))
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


def _reach(chain: np.ndarray, i: int, fits) -> int:
    """The farthest vertex index j > i (at most len(chain) - 1) with fits(chain[i:j+1])."""
    last = len(chain) - 1
    j = i + 1
    while j < last and fits(chain[i:j + 2]):
        j += 1
    return j


def _line(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The orthogonal least-squares line: (a point on it (2,), unit direction (2,) from the
    first point towards the last)."""
    centre = points.mean(axis=0)
    if len(points) < 3:
        direction = points[-1] - points[0]
    else:
        direction = np.linalg.svd(points - centre)[2][0]
        if float(direction @ (points[-1] - points[0])) < 0.0:
            direction = -direction
    norm = float(np.hypot(*direction))
    return centre, direction / norm if norm > 0.0 else np.array([1.0, 0.0])


def _line_error(points: np.ndarray) -> float:
    """Largest distance of the points from their least-squares line."""
    point, direction = _line(points)
    offsets = points - point
    return float(np.max(np.abs(offsets[:, 0] * direction[1] - offsets[:, 1] * direction[0])))


def _fitted_circle(points: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The algebraic least-squares circle (Kasa) of the points, or None when they are collinear."""
    centre0 = points.mean(axis=0)
    p = points - centre0
    scale = float(np.max(np.abs(p))) or 1.0
    q = p / scale
    a = np.column_stack([q, np.ones(len(q))])
    b = np.einsum("ij,ij->i", q, q)
    solution, *_ = np.linalg.lstsq(a, b, rcond=None)
    centre = solution[:2] / 2.0
    r2 = float(solution[2] + centre @ centre)
    if not math.isfinite(r2) or r2 <= 0.0 or float(np.hypot(*centre)) > 1e6:
        return None
    return centre * scale + centre0, math.sqrt(r2) * scale


def _arc_error(points: np.ndarray) -> float:
    """Largest distance of the points (and their chord middles) from their least-squares circle."""
    circle = _fitted_circle(points)
    if circle is None:
        return math.inf
    centre, radius = circle
    probes = np.vstack([points, (points[1:] + points[:-1]) / 2.0])
    return float(np.max(np.abs(np.linalg.norm(probes - centre, axis=1) - radius)))


def _arc_ok(points: np.ndarray, tolerance: float, max_radius: float) -> bool:
    """The points lie on one arc: within tolerance, radius <= max_radius, angle monotone and
    at most MAX_ARC_RAD."""
    if len(points) < 3:
        return False
    circle = _fitted_circle(points)
    if circle is None or circle[1] > max_radius:
        return False
    centre, _ = circle
    if _arc_error(points) > tolerance:
        return False
    angles = np.unwrap(np.arctan2(points[:, 1] - centre[1], points[:, 0] - centre[0]))
    steps = np.diff(angles)
    monotone = bool(np.all(steps > 0) or np.all(steps < 0))
    return monotone and abs(float(angles[-1] - angles[0])) <= MAX_ARC_RAD


def _intersection(a: _Run, b: _Run) -> np.ndarray | None:
    """Where two line runs' lines cross, or None when they turn by less than CORNER_MIN_RAD."""
    cross = float(a.direction[0] * b.direction[1] - a.direction[1] * b.direction[0])
    if abs(cross) < math.sin(CORNER_MIN_RAD):
        return None
    gap = b.point - a.point
    t = float(gap[0] * b.direction[1] - gap[1] * b.direction[0]) / cross
    return a.point + t * a.direction


def _near(corner: np.ndarray, vertices: np.ndarray, tolerance: float) -> bool:
    """True when a corner lies within CORNER_REACH tolerances of one of the vertices."""
    return bool(np.min(np.linalg.norm(vertices - corner, axis=1)) <= CORNER_REACH * tolerance)


def _run_vertices(chain: np.ndarray, *runs: _Run) -> np.ndarray:
    """The vertices of the runs."""
    return np.vstack([chain[run.first:run.last + 1] for run in runs])


def _on(run: _Run, point: np.ndarray) -> np.ndarray:
    """The point projected onto a line run's line."""
    return run.point + float((point - run.point) @ run.direction) * run.direction


def _distance_to_line_segment(points: np.ndarray, segment: Segment) -> np.ndarray:
    """Distances (n,) of points to a straight segment."""
    ab = segment.end - segment.start
    length2 = float(ab @ ab)
    t = np.clip((points - segment.start) @ ab / length2, 0.0, 1.0) if length2 > 0.0 else np.zeros(len(points))
    return np.linalg.norm(points - (segment.start + t[:, None] * ab), axis=1)


def _bulge_through(start: np.ndarray, middle: np.ndarray, end: np.ndarray) -> float:
    """tan(sweep / 4) of the arc from start through middle to end (0 when they are collinear)."""
    circle = _circle(start, middle, end)
    if circle is None:
        return 0.0
    centre = circle[0]
    angles = np.unwrap(np.arctan2(*(np.vstack([start, middle, end]) - centre)[:, ::-1].T))
    return math.tan(float(angles[2] - angles[0]) / 4.0)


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
