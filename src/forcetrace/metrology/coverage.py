"""How much of a nominal outline a trace's points cover (a trace that stopped part-way).

The nominal's probe path (the outline offset by the probe radius, placed by the fit) is sampled
every `SAMPLE_M`; a sample is covered when a recorded point lies within the cover distance of
it: the larger of `COVER_M` and twice the median spacing of consecutive points (a sparse but
complete trace covers its outline). The share is covered samples over all samples.

Lengths in [m].
"""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import ArrayLike
from shapely.geometry import LinearRing

SAMPLE_M = 2e-4
"""Spacing of the samples along the probe path [m]."""

COVER_M = 1e-3
"""A point covers the probe path this far around it, at least [m]."""

_CHUNK = 1_000_000
"""Sample-point pairs handled at once."""


def covered_share(points_m: ArrayLike, path_m: ArrayLike) -> float:
    """The share (0..1) of a closed path within the cover distance of the points.

    Args:
        points_m: Recorded probe-centre points, (n, 2), n >= 1, [m] (same frame as the path).
        path_m: The placed probe path's vertices, (k, 2), k >= 3, [m] (closed implicitly).
    """
    points = np.asarray(points_m, dtype=float).reshape(-1, 2)
    ring = LinearRing(np.asarray(path_m, dtype=float).reshape(-1, 2))
    count = max(16, int(np.ceil(ring.length / SAMPLE_M)))
    samples = shapely.get_coordinates(shapely.line_interpolate_point(
        ring, np.linspace(0.0, ring.length, count, endpoint=False)))
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    reach = max(COVER_M, 2.0 * float(np.median(steps))) if len(steps) else COVER_M
    nearest = np.empty(len(samples))
    rows = max(1, _CHUNK // max(1, len(points)))
    for lo in range(0, len(samples), rows):
        block = samples[lo:lo + rows, None, :] - points[None, :, :]
        nearest[lo:lo + rows] = np.sqrt(np.min(np.einsum("ijk,ijk->ij", block, block), axis=1))
    return float(np.mean(nearest <= reach))
