"""The object's outline a recorded contour implies: its probe-centre path offset inwards by the
probe radius (the ball touches the object one radius from its centre).

Used for any closed trace's estimated outline (`forcetrace parts`), for the outline figures of
`forcetrace.evaluation.metrics`, and on the improved algorithm's compensated points.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Polygon

from forcetrace.errors import ForcetraceError


class OutlineError(ForcetraceError):
    """No outline fits inside the probe path (it is narrower than the probe)."""


def object_outline(probe_xy_m: np.ndarray, probe_radius_m: float) -> Polygon:
    """The object's outline: the probe-centre polygon offset inwards by the probe radius.

    Args:
        probe_xy_m: Probe-centre path (compensated, where it was), shape (n, 2), n >= 3, [m]
            in the base frame.
        probe_radius_m: Probe tip radius [m].

    Returns:
        The outline polygon (largest piece if the inward offset splits it) in [m].

    Raises:
        OutlineError: the path is narrower than the probe: nothing is left inside it.
    """
    polygon = shapely.make_valid(Polygon(probe_xy_m))
    inner = polygon.buffer(-probe_radius_m, quad_segs=32)
    if inner.is_empty:
        raise OutlineError("the probe path is narrower than the probe; no outline inside it")
    pieces = getattr(inner, "geoms", [inner])
    return max((g for g in pieces if isinstance(g, Polygon)), key=lambda g: g.area)
