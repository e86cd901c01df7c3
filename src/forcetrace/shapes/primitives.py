"""Outlines of curved and parametric primitives as polygons with a bounded chord error.

Every curve is sampled so that the polygon deviates from the true curve by less than
`CHORD_TOLERANCE_M` (0.01 mm), which is far below the arm's resolution (0.1 mm).
"""

from __future__ import annotations

import math

import numpy as np

CHORD_TOLERANCE_M = 1e-5
"""Largest distance between a true curve and the polygon that stands for it [m] (0.01 mm)."""


def arc_segments(radius: float, sweep_rad: float, tolerance: float) -> int | float:
    """Number of chords for an arc so that the sagitta r (1 - cos(dphi/2)) <= tolerance.

    Uses the stable form dphi = 4 asin(sqrt(tolerance / (2 r))).

    Args:
        radius: Arc radius (any length unit, the same as `tolerance`).
        sweep_rad: Swept angle [rad].
        tolerance: Largest chord error, same unit as `radius`.

    Returns:
        The number of chords, at least 1 (inf if the tolerance is negligible against r).
    """
    if radius <= tolerance:
        return max(1, math.ceil(abs(sweep_rad) / (math.pi / 2)))
    step = 4.0 * math.asin(math.sqrt(tolerance / (2.0 * radius)))
    return max(1, math.ceil(abs(sweep_rad) / step)) if step > 0.0 else math.inf


def circle_outline(radius_m: float, *, centre_m=(0.0, 0.0)) -> np.ndarray:
    """A circle as a CCW polygon whose chord error is below CHORD_TOLERANCE_M.

    Args:
        radius_m: Radius [m].
        centre_m: Centre (x, y) [m] in the table frame.

    Returns:
        Vertices, shape (n, 2), [m], n a multiple of 4 (symmetric about both axes).
    """
    return ellipse_outline(radius_m, radius_m, centre_m=centre_m)


def ellipse_outline(a_m: float, b_m: float, *, centre_m=(0.0, 0.0)) -> np.ndarray:
    """An axis-aligned ellipse (semi-axes a along x, b along y) as a CCW polygon.

    Sampled uniformly in the parameter t: a chord of parameter step dt deviates from the curve
    by about a b dt^2 / (8 |r'(t)|) <= max(a, b) dt^2 / 8, the sagitta of a circle of radius
    max(a, b); the count is chosen from that circle.

    Args:
        a_m: Semi-axis along x [m].
        b_m: Semi-axis along y [m].
        centre_m: Centre (x, y) [m] in the table frame.

    Returns:
        Vertices, shape (n, 2), [m], n a multiple of 4.
    """
    n = 4 * math.ceil(arc_segments(max(a_m, b_m), 2.0 * math.pi, CHORD_TOLERANCE_M) / 4)
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return np.column_stack([centre_m[0] + a_m * np.cos(t), centre_m[1] + b_m * np.sin(t)])


def rounded_rectangle_outline(width_m: float, height_m: float, radius_m: float) -> np.ndarray:
    """A rectangle centred on the origin with circular corners, CCW.

    Args:
        width_m: Size along x [m].
        height_m: Size along y [m].
        radius_m: Corner radius [m], 0 < radius <= min(width, height) / 2.

    Returns:
        Vertices, shape (n, 2), [m].
    """
    n = arc_segments(radius_m, math.pi / 2, CHORD_TOLERANCE_M)
    hx, hy = width_m / 2 - radius_m, height_m / 2 - radius_m
    corners = [(hx, -hy, -90.0), (hx, hy, 0.0), (-hx, hy, 90.0), (-hx, -hy, 180.0)]
    points = []
    for cx, cy, start_deg in corners:
        phi = np.radians(start_deg) + np.linspace(0.0, math.pi / 2, int(n) + 1)
        points.append(np.column_stack([cx + radius_m * np.cos(phi), cy + radius_m * np.sin(phi)]))
    return _drop_repeats(np.vstack(points))


def star_outline(
    points: int, outer_m: float, inner_m: float, *, first_tip_deg: float = 90.0
) -> np.ndarray:
    """A star polygon: `points` tips at radius outer_m, notches at inner_m, CCW.

    Args:
        points: Number of tips (>= 3).
        outer_m: Tip radius [m].
        inner_m: Notch (inner vertex) radius [m].
        first_tip_deg: Direction of the first tip [deg] from the x axis.

    Returns:
        Vertices, shape (2 * points, 2), [m].
    """
    phi = np.radians(first_tip_deg) + np.arange(2 * points) * math.pi / points
    radius = np.where(np.arange(2 * points) % 2 == 0, outer_m, inner_m)
    return np.column_stack([radius * np.cos(phi), radius * np.sin(phi)])


def _drop_repeats(xy: np.ndarray) -> np.ndarray:
    step = np.linalg.norm(xy - np.roll(xy, 1, axis=0), axis=1)
    return xy[step > 1e-15]
