"""Ground truth: where the probe centre should be when it touches an object.

The probe is a ball of radius r; touching the object's outline, its centre lies on the outline
offset outwards by r (a shapely buffer). This is what recorded contours are compared against.
"""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import ArrayLike
from shapely.geometry import LineString, Polygon


def probe_centre_path(outline_base: Polygon, probe_radius_m: float) -> LineString:
    """The probe centre's true path: the outline offset outwards by the tip radius.

    Args:
        outline_base: Object outline in [m] in the base frame (xy plane).
        probe_radius_m: Radius of the probe's round tip [m].

    Returns:
        The closed path (exterior ring of the buffer) in [m] in the base frame.
    """
    return LineString(outline_base.buffer(probe_radius_m, quad_segs=64).exterior.coords)


def point_errors_m(p_xy: ArrayLike, path: LineString) -> np.ndarray:
    """Distance of each recorded point to the true path.

    Args:
        p_xy: Recorded points, shape (n, 2), in [m] in the base frame.
        path: True probe-centre path in the same frame.

    Returns:
        Unsigned distances, shape (n,), in [m].
    """
    points = shapely.points(np.asarray(p_xy, dtype=float).reshape(-1, 2))
    return shapely.distance(points, path)
