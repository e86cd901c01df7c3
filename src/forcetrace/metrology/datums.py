"""Datum features of a drawing and the datum (3-2-1) alignment of a CMM, in the plane.

A part located by its edges in a fixture is measured in the frame those edges define, not in
the frame that fits it best. In the plane a CMM's 3-2-1 alignment becomes a line and a point:

* datum A, a straight edge of the drawing: the recorded points along it are fitted with a
  least-squares line (the CMM's constructed line), which sets the rotation and the offset
  normal to A (two degrees of freedom);
* datum B, a second straight edge, not parallel to A: the mean of its points along its normal
  sets the remaining shift along A (one degree of freedom, the "point" of 3-2-1).

Naming: ``E1``, ``E2``, ... are the drawing's straight edges in the outline's own order (as read
from the file), E1 starting at the outline's first vertex; consecutive collinear segments are
one edge, and only edges at least `MIN_EDGE_M` long count (the short chords of a flattened arc
are not edges). A name that is not an edge is refused with the list of edges and their end
points in mm, so `inspect ... --fit datum --datums ?,?` lists them.

Points belong to a datum when their nearest nominal point (at the current placement) lies on
the datum edge more than one probe diameter from its ends, within `CAPTURE_M` of it. Lengths in
[m], in the drawing frame unless said otherwise.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.evaluation.alignment import AlignmentError, RigidTransform

MIN_EDGE_M = 2e-3
"""Shortest straight edge that counts as a datum feature [m]."""

COLLINEAR_RAD = math.radians(0.5)
"""Consecutive segments turning by less than this are one edge."""

CAPTURE_M = 1e-3
"""Points farther than this from a datum edge (at the start placement) do not belong to it [m]."""

MIN_DATUM_POINTS = 3
"""Fewest points a datum feature needs."""

ITERATIONS = 4
"""Reassign the points and refit this many times."""


@dataclass(frozen=True)
class Edge:
    """A straight edge of the drawing.

    Attributes:
        name: "E1", "E2", ...
        start_m, end_m: Its ends, (2,) [m], in the outline's order.
    """

    name: str
    start_m: np.ndarray
    end_m: np.ndarray

    @property
    def direction(self) -> np.ndarray:
        """Unit vector from start to end, (2,)."""
        d = self.end_m - self.start_m
        return d / float(np.linalg.norm(d))

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(self.end_m - self.start_m))

    def describe(self) -> str:
        """"E3 (36,0)-(36,8) mm"."""
        a, b = self.start_m * 1e3, self.end_m * 1e3
        return f"{self.name} ({a[0]:.4g},{a[1]:.4g})-({b[0]:.4g},{b[1]:.4g}) mm"


def edges(nominal_m: ArrayLike) -> list[Edge]:
    """The drawing's straight edges (see the module doc for the numbering)."""
    xy = np.asarray(nominal_m, dtype=float).reshape(-1, 2)
    n = len(xy)
    heading = [math.atan2(*(xy[(i + 1) % n] - xy[i])[::-1]) for i in range(n)]
    runs: list[list[int]] = []
    for i in range(n):
        turn = abs((heading[i] - heading[i - 1] + math.pi) % (2 * math.pi) - math.pi) if i else math.inf
        if runs and turn < COLLINEAR_RAD:
            runs[-1].append(i)
        else:
            runs.append([i])
    last_turn = abs((heading[0] - heading[-1] + math.pi) % (2 * math.pi) - math.pi)
    if len(runs) > 1 and last_turn < COLLINEAR_RAD:  # the first edge started mid-way along one
        runs[0] = runs.pop() + runs[0]
    found = []
    for run in runs:
        start, end = xy[run[0]], xy[(run[-1] + 1) % n]
        if float(np.linalg.norm(end - start)) >= MIN_EDGE_M:
            found.append((start, end))
    return [Edge(f"E{k + 1}", s, e) for k, (s, e) in enumerate(found)]


def parse_datums(text: str, nominal_m: ArrayLike) -> tuple[Edge, Edge]:
    """Datums "A,B" (edge names, e.g. "E1,E4") looked up in the drawing.

    Raises:
        AlignmentError: not two names, a name that is not an edge (the message lists the
            edges), or A parallel to B.
    """
    known = edges(nominal_m)
    listing = "; ".join(edge.describe() for edge in known) or "none"
    names = [part.strip().upper() for part in text.split(",")]
    if len(names) != 2 or not all(re.fullmatch(r"E[1-9][0-9]*", name) for name in names):
        raise AlignmentError(f"--datums {text!r} is not valid; valid: two edge names A,B such as "
                             f"E1,E2; the drawing's straight edges: {listing}")
    by_name = {edge.name: edge for edge in known}
    missing = [name for name in names if name not in by_name]
    if missing:
        raise AlignmentError(f"the drawing has no straight edge {missing[0]}; its straight edges: {listing}")
    a, b = by_name[names[0]], by_name[names[1]]
    if abs(_cross(a.direction, b.direction)) < math.sin(math.radians(10.0)):
        raise AlignmentError(f"datums {a.name} and {b.name} are (nearly) parallel; valid: B at "
                             "least 10 degrees from A (it fixes the shift along A)")
    return a, b


def datum_fit(points_table_m: ArrayLike, datums: tuple[Edge, Edge], *, probe_radius_m: float,
              start: RigidTransform) -> RigidTransform:
    """The placement (drawing -> table) set by datum A (a line) and datum B (a point).

    Args:
        points_table_m: Recorded probe-centre points, (n, 2) [m] in the table frame.
        datums: Edges A and B (`parse_datums`).
        probe_radius_m: The probe radius [m]: probe centres on an edge lie on it offset
            outwards by this.
        start: A placement near the answer (a best fit), used to assign points to the datums.

    Raises:
        AlignmentError: fewer than MIN_DATUM_POINTS points on A or on B.
    """
    points = np.asarray(points_table_m, dtype=float).reshape(-1, 2)
    a, b = datums
    transform = start
    for _ in range(ITERATIONS):
        local = transform.inverse_apply(points)
        on_a, on_b = _belonging(local, a, probe_radius_m), _belonging(local, b, probe_radius_m)
        for edge, chosen in ((a, on_a), (b, on_b)):
            if int(chosen.sum()) < MIN_DATUM_POINTS:
                raise AlignmentError(f"datum {edge.describe()} has {int(chosen.sum())} recorded points "
                                     f"near it; valid: an edge the trace followed (at least "
                                     f"{MIN_DATUM_POINTS} points within {CAPTURE_M * 1e3:g} mm)")
        transform = _compose(transform, _correction(local, a, b, on_a, on_b, probe_radius_m))
    return transform


def _belonging(local: np.ndarray, edge: Edge, probe_radius_m: float) -> np.ndarray:
    """Points (drawing frame) near the middle part of an edge: mask (n,)."""
    u = edge.direction
    along = (local - edge.start_m) @ u
    across = np.abs(_cross_rows(u, local - edge.start_m))
    margin = 2.0 * probe_radius_m
    return (along > margin) & (along < edge.length_m - margin) & (np.abs(across - probe_radius_m) < CAPTURE_M)


def _correction(local: np.ndarray, a: Edge, b: Edge, on_a: np.ndarray, on_b: np.ndarray,
                probe_radius_m: float) -> RigidTransform:
    """The drawing-frame move C (nominal -> nominal) that puts A's offset line on A's points
    and B's offset line through the mean of B's points."""
    pa = local[on_a]
    centre = pa.mean(axis=0)
    _, _, vt = np.linalg.svd(pa - centre)
    measured = vt[0] if float(vt[0] @ a.direction) >= 0.0 else -vt[0]
    turn = math.atan2(_cross(a.direction, measured), float(a.direction @ measured))
    side_a = _side(local[on_a], a)
    # turn the drawing about A's start, then shift it so that A's offset line passes the centre
    rotation = RigidTransform(turn)
    a0 = a.start_m
    normal_a = side_a * _left(measured)
    offset = float((centre - (a0 + probe_radius_m * normal_a)) @ normal_a)
    shift = rotation.matrix @ (-a.start_m) + a.start_m + offset * normal_a
    c = RigidTransform(turn, float(shift[0]), float(shift[1]))
    # secondary: slide along A until B's offset line passes through B's points on average
    b0, ub = c.apply(b.start_m)[0], rotation.matrix @ b.direction
    side_b = _side(local[on_b], b, placed=c)
    normal_b = side_b * _left(ub)
    gap = float(np.mean((local[on_b] - (b0 + probe_radius_m * normal_b)) @ normal_b))
    slide = gap / float(measured @ normal_b)
    return RigidTransform(turn, c.dx_m + slide * float(measured[0]), c.dy_m + slide * float(measured[1]))


def _side(points: np.ndarray, edge: Edge, *, placed: RigidTransform | None = None) -> float:
    """+1 when the points lie left of the edge (as placed), -1 right: the outward side."""
    placed = placed or RigidTransform()
    start = placed.apply(edge.start_m)[0]
    direction = placed.matrix @ edge.direction
    return float(np.sign(np.mean(_cross_rows(direction, points - start))) or 1.0)


def _compose(outer: RigidTransform, inner: RigidTransform) -> RigidTransform:
    """outer after inner: x -> outer(inner(x))."""
    shift = outer.matrix @ np.array([inner.dx_m, inner.dy_m]) + np.array([outer.dx_m, outer.dy_m])
    return RigidTransform(outer.rotation_rad + inner.rotation_rad, float(shift[0]), float(shift[1]))


def _left(u: np.ndarray) -> np.ndarray:
    return np.array([-u[1], u[0]])


def _cross(u: np.ndarray, v: np.ndarray) -> float:
    return float(u[0] * v[1] - u[1] * v[0])


def _cross_rows(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[0] * v[:, 1] - u[1] * v[:, 0]
