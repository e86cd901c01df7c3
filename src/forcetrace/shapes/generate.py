"""Random valid outlines for tests on shapes nobody has seen.

Every random shape is centred on the table origin, 35-60 mm on each side of its bounding box,
and has no notch narrower than 8 mm (a closing with a 4 mm disc leaves the outline unchanged to
within 0.05 mm), so a probe ball of up to 4 mm radius reaches the whole outline except the
apex of concave corners.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import Polygon

from forcetrace.errors import ShapeError
from forcetrace.shapes.shape import Shape, shape_from_outline

RANDOM_KINDS = ("blob", "convex")
"""blob: star-convex with a smooth random radius (concave in places); convex: random polygon."""

SIDE_RANGE_M = (0.035, 0.060)
"""Each bounding-box side of a random shape lies in this range [m]."""

MIN_NOTCH_M = 0.008
"""No notch of a random shape is narrower than this [m]."""

_CLOSING_TOLERANCE_M = 5e-5
_MIN_CORNER_DEG = 60.0
_BLOB_VERTICES = 180
_ATTEMPTS = 200


def random_shape(rng: np.random.Generator, *, kind: str = "blob", name: str | None = None) -> Shape:
    """A random valid shape; the same generator state gives the same shape.

    Args:
        rng: The random generator (consumed).
        kind: One of RANDOM_KINDS.
        name: The shape's name; default "random-<kind>".

    Returns:
        A validated Shape, centred on the table origin, outline in [m] in the table frame.

    Raises:
        ShapeError: `kind` is not one of RANDOM_KINDS.
    """
    if kind not in RANDOM_KINDS:
        valid = ", ".join(RANDOM_KINDS)
        raise ShapeError(f"random shape kind {kind!r} is not valid; valid: {valid}")
    draw = _blob_unit if kind == "blob" else _convex_unit
    for _ in range(_ATTEMPTS):
        xy = _scaled(draw(rng), rng)
        if xy is not None and _acceptable(xy, kind):
            return shape_from_outline(name or f"random-{kind}", xy)
    raise RuntimeError(f"no acceptable random {kind} shape in {_ATTEMPTS} attempts")


def _blob_unit(rng: np.random.Generator) -> np.ndarray:
    """Star-convex outline r(theta) = 1 + sum_k a_k cos(k theta + phi_k), k = 2..5."""
    theta = np.linspace(0.0, 2 * math.pi, _BLOB_VERTICES, endpoint=False)
    k = np.arange(2, 6)[:, None]
    amplitude = rng.uniform(0.0, 0.35, size=(4, 1)) / k
    phase = rng.uniform(0.0, 2 * math.pi, size=(4, 1))
    radius = 1.0 + np.sum(amplitude * np.cos(k * theta + phase), axis=0)
    return np.column_stack([radius * np.cos(theta), radius * np.sin(theta)])


def _convex_unit(rng: np.random.Generator) -> np.ndarray:
    """Convex hull of 5-12 points at random angles and radii 0.7-1."""
    n = int(rng.integers(5, 13))
    theta = np.sort(rng.uniform(0.0, 2 * math.pi, size=n))
    radius = rng.uniform(0.7, 1.0, size=n)
    hull = shapely.MultiPoint(np.column_stack([radius * np.cos(theta), radius * np.sin(theta)]))
    hull = hull.convex_hull
    if not isinstance(hull, Polygon):
        return np.empty((0, 2))
    return np.asarray(hull.exterior.coords)[:-1]


def _scaled(xy: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
    """Centre the bounding box on the origin and scale its longer side into SIDE_RANGE_M."""
    if len(xy) < 3:
        return None
    low, high = xy.min(axis=0), xy.max(axis=0)
    longest = rng.uniform(*SIDE_RANGE_M)
    scaled = (xy - (low + high) / 2) * (longest / float(np.max(high - low)))
    sides = scaled.max(axis=0) - scaled.min(axis=0)
    return scaled if sides.min() >= SIDE_RANGE_M[0] else None


def _acceptable(xy: np.ndarray, kind: str) -> bool:
    polygon = Polygon(xy)
    if not polygon.is_valid:
        return False
    if kind == "convex":
        return _min_corner_deg(xy) >= _MIN_CORNER_DEG
    return notch_defect_m(polygon, MIN_NOTCH_M) <= _CLOSING_TOLERANCE_M


def notch_defect_m(polygon: Polygon, width_m: float) -> float:
    """How far a morphological closing with a disc of diameter `width_m` moves the outline [m].

    Zero (to the buffer's chord error) when no notch is narrower than `width_m` and every
    concave bend has a radius of at least width_m / 2.
    """
    closed = polygon.buffer(width_m / 2, quad_segs=32).buffer(-width_m / 2, quad_segs=32)
    return float(closed.hausdorff_distance(polygon))


def _min_corner_deg(xy: np.ndarray) -> float:
    """Smallest interior angle of a polygon [deg]."""
    to_prev = np.roll(xy, 1, axis=0) - xy
    to_next = np.roll(xy, -1, axis=0) - xy
    cos = np.sum(to_prev * to_next, axis=1) / (
        np.linalg.norm(to_prev, axis=1) * np.linalg.norm(to_next, axis=1)
    )
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).min())
