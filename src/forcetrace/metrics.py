"""Honest metrics of a recorded contour against the ground truth (shapely).

The probe centre's true path is the object outline offset outwards by the tip radius
(`forcetrace.truth.probe_centre_path`). All distances are in the xy plane of the base frame.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon

from forcetrace.contour import Contour
from forcetrace.truth import point_errors_m, probe_centre_path
from forcetrace.units import newtons_to_ozf

COVERAGE_TOLERANCE_M = 0.001
"""A stretch of true path farther than this from the recorded contour counts as missed [m]."""


@dataclass(frozen=True)
class ContourMetrics:
    """Accuracy of one recorded contour; lengths in [mm], areas in [mm^2], forces in [oz]."""

    points: int
    rms_error_mm: float
    max_error_mm: float
    mean_signed_error_mm: float
    largest_gap_mm: float
    x_extent_error_mm: float
    y_extent_error_mm: float
    area_error_mm2: float
    area_error_fraction: float
    true_perimeter_mm: float
    band_fraction: float
    mean_force_oz: float

    def as_dict(self) -> dict:
        """Plain dict (JSON-ready)."""
        return asdict(self)


def signed_errors_m(p_xy: np.ndarray, path: LineString) -> np.ndarray:
    """Distance of each point (n, 2) [m] to the path, negative inside it (shrunk), shape (n,)."""
    inside = shapely.contains_xy(Polygon(path.coords), p_xy[:, 0], p_xy[:, 1])
    return np.where(inside, -1.0, 1.0) * point_errors_m(p_xy, path)


def largest_gap_m(p_xy: np.ndarray, path: LineString, *, tolerance_m: float = COVERAGE_TOLERANCE_M,
                  spacing_m: float = 0.0001) -> float:
    """Longest stretch of true path farther than tolerance from every recorded point [m].

    Distances are to the points, not to the polyline through them: a straight chord across a
    stretch the probe never touched does not count as covering it. The path is sampled every
    spacing_m; runs wrap round the closed path.
    """
    if len(p_xy) == 0:
        return float(path.length)
    recorded = shapely.multipoints(p_xy)
    n = max(int(path.length / spacing_m), 8)
    samples = shapely.line_interpolate_point(path, np.linspace(0, path.length, n, endpoint=False))
    missed = shapely.distance(samples, recorded) > tolerance_m
    return _longest_cyclic_run(missed) * path.length / n


def _longest_cyclic_run(flags: np.ndarray) -> int:
    """Length of the longest run of True in a cyclic boolean array."""
    if flags.all():
        return len(flags)
    doubled = np.concatenate([flags, flags]).astype(int)
    edges = np.diff(np.concatenate([[0], doubled, [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return int(min(np.max(ends - starts, initial=0), len(flags)))


def band_fraction(f_base_n: np.ndarray, *, f_low_n: float, f_high_n: float) -> float:
    """Fraction of points whose |F_xy| lies inside the band (f_low, f_high) (eq 71)."""
    magnitude = np.hypot(f_base_n[:, 0], f_base_n[:, 1])
    return float(np.mean((magnitude > f_low_n) & (magnitude < f_high_n))) if len(magnitude) else 0.0


def contour_metrics(contour: Contour, *, outline_base: Polygon, probe_radius_m: float,
                    f_low_n: float, f_high_n: float) -> ContourMetrics:
    """Compare a recorded contour with the true probe-centre path.

    Args:
        contour: The recorded contour (nominal Cartesian points in the base frame).
        outline_base: True object outline, in [m] in the base frame.
        probe_radius_m: Probe tip radius [m].
        f_low_n, f_high_n: The force band (eq 71) [N].
    """
    path = probe_centre_path(outline_base, probe_radius_m)
    p_xy = contour.p_base_m[:, :2]
    if len(p_xy) == 0:
        nan = float("nan")
        return ContourMetrics(0, nan, nan, nan, path.length * 1e3, nan, nan, nan, nan,
                              path.length * 1e3, 0.0, nan)
    errors = signed_errors_m(p_xy, path)
    (x0, y0, x1, y1), true_area = path.bounds, Polygon(path.coords).area
    area = Polygon(p_xy).area if len(p_xy) >= 3 else 0.0
    forces = np.hypot(contour.f_base_n[:, 0], contour.f_base_n[:, 1])
    return ContourMetrics(
        points=len(p_xy),
        rms_error_mm=float(np.sqrt(np.mean(errors**2)) * 1e3),
        max_error_mm=float(np.max(np.abs(errors)) * 1e3),
        mean_signed_error_mm=float(np.mean(errors) * 1e3),
        largest_gap_mm=largest_gap_m(p_xy, path) * 1e3,
        x_extent_error_mm=float((np.ptp(p_xy[:, 0]) - (x1 - x0)) * 1e3),
        y_extent_error_mm=float((np.ptp(p_xy[:, 1]) - (y1 - y0)) * 1e3),
        area_error_mm2=float((area - true_area) * 1e6),
        area_error_fraction=float((area - true_area) / true_area),
        true_perimeter_mm=float(path.length * 1e3),
        band_fraction=band_fraction(contour.f_base_n, f_low_n=f_low_n, f_high_n=f_high_n),
        mean_force_oz=float(newtons_to_ozf(np.mean(forces))),
    )
