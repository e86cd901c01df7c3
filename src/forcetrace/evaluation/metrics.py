"""Evaluation: the ONLY reader of a true outline (metrics, error plots, calibration's reference).

A real part on a real table has no outline file, so nothing that moves the arm may depend on
one: the tracer, the runner, the table search, the session and the shell's motion code never
import this module (tests/test_evaluation.py checks the import graph). A `Truth` is given by the
user (``--truth NAME|FILE [--truth-place DX,DY,DEG]``) or, in the simulator, defaults to the
simulated object as placed; it only measures a finished run.

The probe is a ball of radius r; touching the outline, its centre lies on the outline offset
outwards by r (`probe_centre_path`). All distances are in the xy plane of the base frame.
Without a truth every truth-dependent figure (TRUTH_FIELDS) is None (JSON null), never NaN.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike
from shapely.geometry import LineString, Polygon

from forcetrace.contour import Contour

COVERAGE_TOLERANCE_M = 0.002
"""A stretch of true path farther than this from the recorded contour counts as missed [m].

Wider than the uncompensated shrink of the paper's workstation, so that a trace that touched a
stretch is not counted as missing it: under F_jam (15 oz, 4.2 N) the paper profile's radial
compliance (about 0.34 mm/N) puts the recorded probe centre about 1.4 mm inside the true path,
plus up to about 0.3 mm of parametric error. A stretch the probe never touched (a notch cut
across, a shortcut) lies farther off."""

TRUTH_FIELDS = ("rms_error_mm", "max_error_mm", "mean_signed_error_mm", "largest_gap_mm",
                "x_extent_error_mm", "y_extent_error_mm", "area_error_mm2", "area_error_fraction",
                "true_perimeter_mm", "moves_per_mm")
"""Every metric that needs a true outline; all None when there is none."""

IMPROVED_TRUTH_FIELDS = ("raw_rms_error_mm", "raw_max_error_mm", "outline_rms_error_mm",
                         "outline_max_error_mm")
"""The improved algorithm's extra truth figures (raw points; object outline vs true outline)."""


@dataclass(frozen=True)
class Truth:
    """A known outline to measure against.

    Attributes:
        name: What it is ("square", a file's stem, ...), reported as ``truth``.
        outline_table_m: The outline (placed) in [m] in the table frame, a shapely Polygon.
        table_origin_m: Table origin (x, y) in [m] in the base frame.
    """

    name: str
    outline_table_m: Polygon
    table_origin_m: tuple[float, float]

    @classmethod
    def of_shape(cls, shape: Any, table_origin_m: ArrayLike) -> Truth:
        """The truth of a (placed) `forcetrace.shapes.Shape` on the table at table_origin_m [m]."""
        origin = np.asarray(table_origin_m, dtype=float).reshape(-1)[:2]
        return cls(name=shape.name, outline_table_m=shape.outline,
                   table_origin_m=(float(origin[0]), float(origin[1])))

    @property
    def outline_base(self) -> Polygon:
        """The outline in [m] in the base frame."""
        return shapely.affinity.translate(self.outline_table_m, xoff=self.table_origin_m[0],
                                          yoff=self.table_origin_m[1])

    def vertices_table_m(self) -> list[list[float]]:
        """Outline vertices [[x, y], ...] in [m] in the table frame (for the part library)."""
        return [list(p) for p in self.outline_table_m.exterior.coords]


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
    """Unsigned distance of each recorded point (n, 2) [m] to the true path, shape (n,) [m]."""
    points = shapely.points(np.asarray(p_xy, dtype=float).reshape(-1, 2))
    return np.asarray(shapely.distance(points, path), dtype=float)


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
    n = max(int(path.length / spacing_m), 8)
    samples = shapely.points(_points_along(path, np.linspace(0, path.length, n, endpoint=False)))
    # A tree of the points answers "within the tolerance of some point" without measuring
    # every sample against every point.
    covered, _ = shapely.STRtree(shapely.points(p_xy)).query(samples, predicate="dwithin", distance=tolerance_m)
    missed = np.full(n, tolerance_m == tolerance_m)  # a NaN tolerance: no distance exceeds it
    missed[covered] = False
    return _longest_cyclic_run(missed) * path.length / n


def _points_along(line: LineString, s_m: np.ndarray) -> np.ndarray:
    """Points of `line` at arc lengths s_m (k,), 0 <= s_m, [m] from its start, shape (k, 2) [m]:
    what ``shapely.line_interpolate_point`` gives to the last bit, without walking the line
    again for each point. GEOS's arithmetic (LengthLocationMap, pointAlongSegmentByFraction):
    segment lengths sqrt(dx*dx + dy*dy) summed in order, the first segment whose end lies
    beyond s, fraction (s - start) / length, point p0 + (p1 - p0) * fraction."""
    coords = np.asarray(line.coords)
    if len(coords) < 2:  # an empty line (of length 0: no gap, wherever its samples are)
        return np.zeros((len(s_m), 2))
    xy = coords[:, :2]
    d = np.diff(xy, axis=0)
    seg_m = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])
    start_m = np.concatenate([[0.0], np.cumsum(seg_m)])
    j = np.minimum(np.searchsorted(start_m[1:], s_m, side="right"), len(seg_m) - 1)
    with np.errstate(divide="ignore", invalid="ignore"):  # past the end: a zero-length last segment
        fraction = (s_m - start_m[j]) / seg_m[j]
    p0, p1 = xy[j], xy[j + 1]
    points = (p1 - p0) * fraction[:, None] + p0
    points[fraction <= 0.0] = p0[fraction <= 0.0]
    points[~(fraction < 1.0)] = p1[~(fraction < 1.0)]  # at or past the end (NaN: past it)
    points[s_m <= 0.0] = xy[0]
    return points


def _longest_cyclic_run(flags: np.ndarray) -> int:
    """Length of the longest run of True in a cyclic boolean array."""
    if flags.all():
        return len(flags)
    doubled = np.concatenate([flags, flags]).astype(int)
    edges = np.diff(np.concatenate([[0], doubled, [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return int(min(np.max(ends - starts, initial=0), len(flags)))


@dataclass(frozen=True)
class ContourMetrics:
    """Accuracy of one recorded contour against a truth; lengths [mm], areas [mm^2].

    Fields are None where they cannot be measured (no recorded points).
    """

    rms_error_mm: float | None
    max_error_mm: float | None
    mean_signed_error_mm: float | None
    largest_gap_mm: float
    x_extent_error_mm: float | None
    y_extent_error_mm: float | None
    area_error_mm2: float | None
    area_error_fraction: float | None
    true_perimeter_mm: float

    def as_dict(self) -> dict[str, float | None]:
        """Plain dict (JSON-ready)."""
        return asdict(self)


def contour_metrics(contour: Contour, *, outline_base: Polygon, probe_radius_m: float) -> ContourMetrics:
    """Compare a recorded contour with the true probe-centre path.

    Args:
        contour: The recorded contour (nominal Cartesian points in the base frame).
        outline_base: True object outline, in [m] in the base frame.
        probe_radius_m: Probe tip radius [m].
    """
    path = probe_centre_path(outline_base, probe_radius_m)
    p_xy = contour.p_base_m[:, :2]
    perimeter_mm = float(path.length * 1e3)
    if len(p_xy) == 0:
        return ContourMetrics(None, None, None, perimeter_mm, None, None, None, None, perimeter_mm)
    errors = signed_errors_m(p_xy, path)
    (x0, y0, x1, y1), true_area = path.bounds, Polygon(path.coords).area
    area = Polygon(p_xy).area if len(p_xy) >= 3 else 0.0
    return ContourMetrics(
        rms_error_mm=float(np.sqrt(np.mean(errors**2)) * 1e3),
        max_error_mm=float(np.max(np.abs(errors)) * 1e3),
        mean_signed_error_mm=float(np.mean(errors) * 1e3),
        largest_gap_mm=largest_gap_m(p_xy, path) * 1e3,
        x_extent_error_mm=float((np.ptp(p_xy[:, 0]) - (x1 - x0)) * 1e3),
        y_extent_error_mm=float((np.ptp(p_xy[:, 1]) - (y1 - y0)) * 1e3),
        area_error_mm2=float((area - true_area) * 1e6),
        area_error_fraction=float((area - true_area) / true_area),
        true_perimeter_mm=perimeter_mm,
    )


def outline_errors_m(outline: Polygon, true_outline: Polygon, *, spacing_m: float = 0.0002) -> np.ndarray:
    """Distances from points every spacing_m along an estimated outline to the true one [m], (n,)."""
    ring = LineString(outline.exterior.coords)
    n = max(int(ring.length / spacing_m), 8)
    samples = shapely.line_interpolate_point(ring, np.linspace(0.0, ring.length, n, endpoint=False))
    return np.asarray(shapely.distance(samples, LineString(true_outline.exterior.coords)), dtype=float)


def truth_metrics(contour: Contour, truth: Truth | None, *, probe_radius_m: float,
                  moves: int) -> dict[str, float | None]:
    """The TRUTH_FIELDS of one contour: measured against `truth`, or all None without one.

    Args:
        contour: The recorded (or compensated) contour, base frame.
        truth: The known outline, or None.
        probe_radius_m: Probe tip radius [m].
        moves: Set points the trace sent (for ``moves_per_mm`` of true perimeter).
    """
    if truth is None:
        return dict.fromkeys(TRUTH_FIELDS)
    m: dict[str, float | None] = dict(contour_metrics(contour, outline_base=truth.outline_base,
                                                      probe_radius_m=probe_radius_m).as_dict())
    perimeter = m["true_perimeter_mm"]
    m["moves_per_mm"] = moves / perimeter if perimeter else None
    return m


def score_outcome(outcome: Any, truth: Truth | None, *, probe_radius_m: float) -> None:
    """Add the truth figures to a finished run's metrics (in place), and ``truth``.

    `outcome` is a `forcetrace.tracing.pipeline.TraceOutcome`. The main figures are those of the result's
    ``contour`` (the algorithm's finished points: for the improved algorithm the compensated
    ones). When the algorithm's finisher changed the recorded points (``result.recorded``),
    IMPROVED_TRUTH_FIELDS are added too (``raw_*`` of the points as recorded, ``outline_*`` of
    the object outline). Without a truth all of them are None and ``truth`` is None.
    """
    result = outcome.result
    outcome.metrics.update(truth_metrics(result.contour, truth, probe_radius_m=probe_radius_m,
                                         moves=result.moves))
    if result.recorded is not None:
        outcome.metrics.update(_improved_figures(result, truth, probe_radius_m))
    outcome.metrics["truth"] = None if truth is None else truth.name


def _improved_figures(result: Any, truth: Truth | None, probe_radius_m: float) -> dict[str, float | None]:
    figures: dict[str, float | None] = dict.fromkeys(IMPROVED_TRUTH_FIELDS)
    if truth is None or result.recorded is None:
        return figures
    raw = truth_metrics(result.recorded, truth, probe_radius_m=probe_radius_m, moves=result.moves)
    figures.update(raw_rms_error_mm=raw["rms_error_mm"], raw_max_error_mm=raw["max_error_mm"])
    from forcetrace.errors import ForcetraceError
    from forcetrace.shapes.implied_outline import object_outline

    xy = result.contour.p_base_m[:, :2]
    try:
        errors = outline_errors_m(object_outline(xy, probe_radius_m), truth.outline_base) if len(xy) >= 3 else None
    except ForcetraceError:
        errors = None
    if errors is not None and len(errors):
        figures.update(outline_rms_error_mm=float(np.sqrt(np.mean(errors**2)) * 1e3),
                       outline_max_error_mm=float(np.max(errors) * 1e3))
    return figures

