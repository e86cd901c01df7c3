"""What a probe ball of radius r can touch of a nominal outline (2-D, evaluation layer).

The ball's centre stays outside the part's material P. The boundary points it can touch are
those on the boundary of the morphological closing of P by the ball's disc D,

    closing(P) = (P ⊕ D) ⊖ D

(shapely: ``buffer(r).buffer(-r)``): the closing fills every concave corner sharper than the
ball (a corner of any angle below 180° that is not rounded with a radius >= r) and every slot
or gap narrower than 2 r. A stretch of the nominal inside the closing is never touched: its
points were not inspected, whatever the deviations of the recorded points say. A convex part
equals its closing: everything is reached.

Lengths in [m], in the drawing's frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike
from shapely.geometry import LineString, Polygon

QUAD_SEGS = 64
"""Segments per quarter circle of the buffers (the closing's error: r (pi / 256)^2 / 2,
1.1e-4 r)."""

INSIDE_M = 1e-6
"""A nominal point is not reached when it lies at least this far inside the closing [m]
(above the closing's own polygon error for balls up to about 10 mm)."""

MIN_STRETCH_M = 1e-5
"""Shorter unreached pieces (numerical slivers) are dropped [m]."""


@dataclass(frozen=True)
class Reach:
    """The stretches of a nominal outline a ball of radius r cannot touch.

    Attributes:
        probe_radius_m: The ball's radius [m].
        stretches_m: Each unreached stretch as a polyline along the nominal, (k, 2) [m] in the
            drawing frame, in the outline's order.
        pockets: The regions the ball cannot enter (closing minus the part), shapely polygons
            [m] in the drawing frame (what the map hatches).
    """

    probe_radius_m: float
    stretches_m: tuple[np.ndarray, ...]
    pockets: tuple[Polygon, ...]

    @property
    def length_m(self) -> float:
        """Total length of the unreached stretches [m]."""
        return float(sum(_length(s) for s in self.stretches_m))

    def as_json(self) -> list[dict]:
        """The stretches in [mm]: start, end and length of each."""
        return [{"start_mm": [float(v) for v in s[0] * 1e3], "end_mm": [float(v) for v in s[-1] * 1e3],
                 "length_mm": _length(s) * 1e3} for s in self.stretches_m]


def unreachable(nominal_m: ArrayLike, probe_radius_m: float) -> Reach:
    """The stretches of a nominal outline a ball of radius probe_radius_m cannot touch.

    Args:
        nominal_m: The nominal outline's vertices, (k, 2), k >= 3, [m] in the drawing frame.
        probe_radius_m: The ball's radius [m] (0: a point probe reaches everything).

    Returns:
        The Reach (no stretches for a convex outline).
    """
    xy = np.asarray(nominal_m, dtype=float).reshape(-1, 2)
    if probe_radius_m <= 0.0:
        return Reach(probe_radius_m=float(probe_radius_m), stretches_m=(), pockets=())
    part = shapely.make_valid(Polygon(xy))
    closing = part.buffer(probe_radius_m, quad_segs=QUAD_SEGS).buffer(-probe_radius_m, quad_segs=QUAD_SEGS)
    deep = closing.buffer(-INSIDE_M, quad_segs=QUAD_SEGS)
    ring = LineString(np.vstack([xy, xy[:1]]))
    inside = shapely.line_merge(shapely.intersection(ring, deep)) if not deep.is_empty else LineString()
    stretches = [s for s in _parts(inside, "LineString") if s.length >= MIN_STRETCH_M]
    stretches = _joined_across_start(stretches, xy[0])
    pockets = [p for p in _parts(closing.difference(part), "Polygon") if p.area > MIN_STRETCH_M**2]
    return Reach(probe_radius_m=float(probe_radius_m),
                 stretches_m=tuple(np.asarray(s.coords) for s in _in_ring_order(stretches, ring)),
                 pockets=tuple(pockets))


def _parts(geometry, kind: str) -> list:
    """The pieces of a (multi-part) geometry of type `kind` ("LineString", "Polygon")."""
    if geometry.is_empty:
        return []
    if geometry.geom_type == kind:
        return [geometry]
    return [g for g in getattr(geometry, "geoms", []) if g.geom_type == kind]


def _joined_across_start(stretches: list[LineString], start: np.ndarray) -> list[LineString]:
    """One stretch where the outline's first vertex cuts an unreached stretch in two."""
    ends = [i for i, s in enumerate(stretches) if np.allclose(s.coords[-1], start, atol=1e-12)]
    begins = [i for i, s in enumerate(stretches) if np.allclose(s.coords[0], start, atol=1e-12)]
    if len(ends) == 1 and len(begins) == 1 and ends[0] != begins[0]:
        a, b = stretches[ends[0]], stretches[begins[0]]
        joined = LineString(list(a.coords) + list(b.coords)[1:])
        stretches = [s for i, s in enumerate(stretches) if i not in (ends[0], begins[0])] + [joined]
    return stretches


def _in_ring_order(stretches: list[LineString], ring: LineString) -> list[LineString]:
    return sorted(stretches, key=lambda s: ring.project(shapely.Point(s.coords[len(s.coords) // 2])))


def _length(polyline: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(polyline, axis=0), axis=1)))
