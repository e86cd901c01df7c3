"""The rotational symmetry of a nominal outline, and the smallest equivalent rotation of a fit.

A part whose outline maps onto itself when turned by 360°/n about its centroid (a square's
n = 4, a 10-tooth gear's n = 10) has n equally good placements; inspection reports the one of
smallest |rotation| (CMM software does the same), so every trace of a gear placed at 37° reads
1°, not 37°, 73° or -71° depending on where its fit started. A circle (every rotation maps it
onto itself) reports rotation 0.

Lengths in [m], angles in [rad] unless named _deg.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from numpy.typing import ArrayLike
from shapely.affinity import rotate
from shapely.geometry import Polygon

from forcetrace.evaluation.alignment import RigidTransform

MAX_ORDER = 72
"""Highest order tried; an outline symmetric under every order up to it is a circle (order 0)."""

SAME_AREA = 1e-4
"""Turned outlines are the same when their symmetric difference is below this fraction of the
area (a drawing's arcs are flattened; their vertices need not map onto each other)."""


def rotational_order(nominal_m: ArrayLike) -> int:
    """The order n of the outline's rotational symmetry about its centroid.

    Args:
        nominal_m: Outline vertices, (k, 2), k >= 3, [m].

    Returns:
        1 for no symmetry, n for symmetry under turns of 360°/n, 0 for a circle.
    """
    polygon = shapely.make_valid(Polygon(np.asarray(nominal_m, dtype=float).reshape(-1, 2)))
    if polygon.is_empty or polygon.area <= 0.0:
        return 1
    centre = polygon.centroid
    limit = SAME_AREA * polygon.area

    def symmetric(order: int) -> bool:
        turned = rotate(polygon, 360.0 / order, origin=centre)
        return bool(polygon.symmetric_difference(turned).area <= limit)

    if all(symmetric(n) for n in (MAX_ORDER, MAX_ORDER - 1)):
        return 0
    for order in range(MAX_ORDER, 1, -1):
        if symmetric(order):
            return order
    return 1


def centroid_m(nominal_m: ArrayLike) -> np.ndarray:
    """The outline polygon's centroid, shape (2,) [m]."""
    polygon = shapely.make_valid(Polygon(np.asarray(nominal_m, dtype=float).reshape(-1, 2)))
    return np.asarray(polygon.centroid.coords[0], dtype=float)


def smallest_equivalent(transform: RigidTransform, *, order: int, centre_m: ArrayLike) -> RigidTransform:
    """The placement equivalent to `transform` (drawing -> table) with the smallest |rotation|.

    Turning the drawing first by phi = 2 pi k / order about its centroid c leaves the placed
    outline where it is: p = R(theta) (R(phi) (x - c) + c) + t = R(theta + phi) x +
    R(theta) (c - R(phi) c) + t.

    Args:
        transform: A fit's placement of the drawing.
        order: The outline's symmetry (`rotational_order`): 1 none, 0 a circle.
        centre_m: The outline's centroid in the drawing frame, (2,) [m].
    """
    if order == 1:
        return transform
    theta = transform.rotation_rad
    if order == 0:
        phi = -theta
    else:
        step = 2.0 * math.pi / order
        phi = -step * round(theta / step)
    c = np.asarray(centre_m, dtype=float)
    turn = RigidTransform(phi)
    shift = transform.matrix @ (c - turn.matrix @ c) + np.array([transform.dx_m, transform.dy_m])
    return RigidTransform(theta + phi, float(shift[0]), float(shift[1]))
