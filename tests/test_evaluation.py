"""Evaluation, the only reader of a true outline: metrics on synthetic contours with known
errors, and the import graph that keeps the truth away from everything that moves the arm."""

import numpy as np
import pytest
from shapely import affinity
from shapely.geometry import box

from forcetrace.contour import Contour, ContourPoint
from forcetrace.evaluation.metrics import COVERAGE_TOLERANCE_M, contour_metrics, largest_gap_m, probe_centre_path
from forcetrace.tracing.runner import band_fraction

OUTLINE = affinity.translate(box(-0.02, -0.02, 0.02, 0.02), 0.3, 0.0)
R = 0.003


def contour_on(path, *, spacing_m=0.0005, inset_m=0.0, force_n=3.0):
    s = np.arange(0, path.length, spacing_m)
    pts = np.array([path.interpolate(d).coords[0] for d in s])
    centre = np.array(OUTLINE.centroid.coords[0])
    pts = centre + (pts - centre) * (1 - inset_m / np.linalg.norm(pts - centre, axis=1))[:, None]
    c = Contour()
    for p in pts:
        c.append(ContourPoint(np.zeros(5), np.array([*p, 0.02]), np.array([force_n, 0, 0]), 0.0))
    return c


def metrics(c):
    return contour_metrics(c, outline_base=OUTLINE, probe_radius_m=R)


def band(c):
    return band_fraction(c.f_base_n, f_low_n=2.78, f_high_n=4.17)


def test_points_on_the_true_path_have_zero_error():
    m = metrics(contour_on(probe_centre_path(OUTLINE, R)))
    assert m.rms_error_mm < 1e-6 and m.max_error_mm < 1e-6
    assert m.largest_gap_mm == 0.0
    assert abs(m.x_extent_error_mm) < 0.01 and abs(m.area_error_fraction) < 1e-3
    assert band(contour_on(probe_centre_path(OUTLINE, R))) == 1.0


def test_an_inset_contour_reads_as_shrunk():
    m = metrics(contour_on(probe_centre_path(OUTLINE, R), inset_m=0.0004))
    assert m.mean_signed_error_mm < -0.3
    assert m.x_extent_error_mm < -0.5 and m.area_error_mm2 < 0


def test_a_missing_stretch_is_reported_as_a_gap():
    path = probe_centre_path(OUTLINE, R)
    c = contour_on(path)
    c.points = c.points[:40] + c.points[60:]  # drop 20 points * 0.5 mm = 10 mm
    gap = largest_gap_m(c.p_base_m[:, :2], path) * 1e3
    # a stretch is missed farther than the tolerance (2 mm) from every point: the 10 mm hole
    # minus the tolerance at each end
    assert gap == pytest.approx(10.0 - 2 * COVERAGE_TOLERANCE_M * 1e3, abs=0.6)


def test_force_outside_the_band_is_counted():
    assert band(contour_on(probe_centre_path(OUTLINE, R), force_n=5.0)) == 0.0


def _gap_by_shapely_distance(p_xy, path, tolerance_m: float, spacing_m: float = 0.0001) -> float:
    """largest_gap_m as it was (shapely.line_interpolate_point samples, shapely.distance to
    the points): the reference values."""
    import shapely

    from forcetrace.evaluation.metrics import _longest_cyclic_run
    if len(p_xy) == 0:
        return float(path.length)
    n = max(int(path.length / spacing_m), 8)
    samples = shapely.line_interpolate_point(path, np.linspace(0, path.length, n, endpoint=False))
    missed = shapely.distance(samples, shapely.multipoints(p_xy)) > tolerance_m
    return _longest_cyclic_run(missed) * path.length / n


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("tolerance_m", [0.001, 0.0, float("nan")])
@pytest.mark.parametrize("repeated", [False, True], ids=["plain", "repeated vertices"])
def test_largest_gap_is_the_same_where_a_point_is_exactly_the_tolerance_from_a_sample(repeated, tolerance_m):
    # points exactly 1 mm off samples of a 100 mm square (on an edge, across it): a sample
    # placed a unit in the last place from where shapely put it changes which are covered
    from shapely.geometry import LineString
    corners = [(0, 0), (0.1, 0), (0.1, 0), (0.1, 0.1), (0, 0.1), (0, 0.1), (0, 0)]
    path = LineString(corners if repeated else dict.fromkeys(corners))
    p_xy = np.array([[0.05, 0.0005], [0.1, 0.05], [0.02, 0.1], [0.02, 0.099]])
    assert largest_gap_m(p_xy, path, tolerance_m=tolerance_m) == _gap_by_shapely_distance(p_xy, path, tolerance_m)
