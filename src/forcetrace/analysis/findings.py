"""The paper's error kinds measured on one recorded contour ("Analysis Of Results").

Evaluation layer: this reads a true outline and moves nothing. Kinds, as the paper names them:

- **Shrink** (compliance, "primarily in x"): the recorded x and y extents minus the true ones.
- **Broad distortion** (parametric errors: link lengths, zero offsets, gear ratios and
  eccentricity): the signed deviation of each point from the true probe-centre path after a
  rigid best fit (`forcetrace.evaluation.alignment.fit_ring`), low-passed along the path (a moving mean
  over ``window_mm`` of path), its own mean removed (that mean is the uniform shrink).
- **Jaggedness** (force thresholding): the high-pass rest of the same deviation, next to what
  force thresholding explains: the high-pass of the force magnitude times the compliance
  measured on the trace (the slope of deviation against force; the trace's own
  ``stiffness_n_per_mm`` metric when it reports one).
- **Chatter** (a hard probe): flips between below the band and pressed past it
  (`forcetrace.tracing.chatter`), from the stored forces.

Every truth figure is None (JSON null) without a truth.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from shapely.geometry import Polygon

from forcetrace.contour import Contour
from forcetrace.evaluation.alignment import fit_ring
from forcetrace.evaluation.metrics import contour_metrics
from forcetrace.tracing.chatter import count_flips

DEFAULT_WINDOW_MM = 10.0
"""Length of path [mm] the low-pass averages over: broader than a few steps' jaggedness
(0.4 mm steps), narrower than a side of the paper's parts (25-50 mm)."""

MIN_POINTS = 8
"""Fewest points the truth figures are measured on."""


@dataclass(frozen=True)
class PathDeviation:
    """Signed deviation of each recorded point from the true path after a rigid fit.

    Attributes:
        s_mm: Arc length along the recorded path, shape (n,), in [mm].
        deviation_mm: Signed deviation (+ outside the true path), shape (n,), in [mm].
        broad_mm: Its low-pass (moving mean over the window), shape (n,), in [mm].
        force_n: Force magnitude |F| of each point, shape (n,), in [N].
    """

    s_mm: np.ndarray
    deviation_mm: np.ndarray
    broad_mm: np.ndarray
    force_n: np.ndarray

    @property
    def jagged_mm(self) -> np.ndarray:
        """The high-pass rest: deviation minus its low-pass, shape (n,), in [mm]."""
        return self.deviation_mm - self.broad_mm


@dataclass(frozen=True)
class Findings:
    """The paper's error kinds on one trace; lengths in [mm], forces in [N].

    Attributes:
        points: Recorded points.
        x_extent_error_mm, y_extent_error_mm: Recorded minus true extent (negative: shrunk).
        x_to_y_shrink: |x-extent error| / |y-extent error|.
        broad_distortion_rms_mm, broad_distortion_max_mm: rms and largest |low-pass residual|
            after the rigid fit, its mean removed.
        jaggedness_rms_mm: rms of the high-pass residual.
        force_variation_rms_n: rms of the high-pass of |F| (point-to-point force variation).
        compliance_mm_per_n: The compliance measured on the trace [mm/N].
        compliance_source: "trace metric" or "deviation vs force" (how it was measured).
        force_threshold_jaggedness_mm: force_variation_rms_n x compliance_mm_per_n.
        chatter_flips: Flips between below the band and pressed past it.
        window_mm: The low-pass window.
    """

    points: int
    x_extent_error_mm: float | None
    y_extent_error_mm: float | None
    x_to_y_shrink: float | None
    broad_distortion_rms_mm: float | None
    broad_distortion_max_mm: float | None
    jaggedness_rms_mm: float | None
    force_variation_rms_n: float | None
    compliance_mm_per_n: float | None
    compliance_source: str | None
    force_threshold_jaggedness_mm: float | None
    chatter_flips: int
    window_mm: float

    def as_json(self) -> dict:
        """A JSON-ready dict (None for what was not measured)."""
        return asdict(self)


def moving_mean(s: np.ndarray, values: np.ndarray, *, window: float, closed: bool) -> np.ndarray:
    """Mean of `values` over the points within window/2 of each point along `s`.

    Args:
        s: Arc length of each point, shape (n,), increasing (any unit).
        values: The values, shape (n,).
        window: Width of the averaging window, the unit of `s`.
        closed: The path closes (the window wraps round its end).

    Returns:
        The low-passed values, shape (n,).
    """
    n = len(s)
    if n == 0:
        return values.copy()
    if closed:
        period = s[-1] + (s[-1] - s[0]) / max(n - 1, 1)
        s = np.concatenate([s - period, s, s + period])
        values = np.concatenate([values, values, values])
    sums = np.concatenate([[0.0], np.cumsum(values)])
    lo = np.searchsorted(s, s - 0.5 * window, side="left")
    hi = np.searchsorted(s, s + 0.5 * window, side="right")
    means = (sums[hi] - sums[lo]) / np.maximum(hi - lo, 1)
    return means[n:2 * n] if closed else means


def path_deviation(contour: Contour, outline_base: Polygon, *, probe_radius_m: float,
                   window_mm: float = DEFAULT_WINDOW_MM, closed: bool = True) -> PathDeviation:
    """The signed deviation along the path after a rigid fit, and its low-pass.

    Args:
        contour: The recorded contour (at least MIN_POINTS points), base frame.
        outline_base: The true object outline in [m] in the base frame.
        probe_radius_m: Probe tip radius [m] (the true probe-centre path is the outline offset by it).
        window_mm: The low-pass window [mm].
        closed: The trace closed (the low-pass wraps round).
    """
    return deviation_of_points(contour.p_base_m[:, :2], np.linalg.norm(contour.f_base_n, axis=1),
                               outline_base, probe_radius_m=probe_radius_m, window_mm=window_mm,
                               closed=closed)


def deviation_of_points(p_xy_m: np.ndarray, force_n: np.ndarray, outline_base: Polygon, *,
                        probe_radius_m: float, window_mm: float = DEFAULT_WINDOW_MM,
                        closed: bool = True) -> PathDeviation:
    """`path_deviation` of bare points: recorded probe centres and the force at each.

    Args:
        p_xy_m: Recorded probe-centre points, shape (n, 2), n >= MIN_POINTS, in [m] in the base frame.
        force_n: |F| at each point, shape (n,), in [N].
        outline_base: The true object outline in [m] in the base frame.
        probe_radius_m: Probe tip radius [m].
        window_mm: The low-pass window [mm].
        closed: The trace closed (the low-pass wraps round).
    """
    p_xy = np.asarray(p_xy_m, dtype=float).reshape(-1, 2)
    ring = np.asarray(outline_base.exterior.coords)[:-1]
    fit = fit_ring(p_xy, ring, offset_m=probe_radius_m)
    steps = np.linalg.norm(np.diff(p_xy, axis=0), axis=1)
    s_mm = np.concatenate([[0.0], np.cumsum(steps)]) * 1e3
    deviation = fit.distances_m * 1e3
    broad = moving_mean(s_mm, deviation, window=window_mm, closed=closed)
    return PathDeviation(s_mm=s_mm, deviation_mm=deviation, broad_mm=broad,
                         force_n=np.asarray(force_n, dtype=float).reshape(-1))


def analyse(contour: Contour, outline_base: Polygon | None, *, probe_radius_m: float,
            band_n: tuple[float, float], stiffness_n_per_mm: float | None = None,
            window_mm: float = DEFAULT_WINDOW_MM, closed: bool = True) -> tuple[Findings, PathDeviation | None]:
    """Measure every error kind of one trace.

    Args:
        contour: The recorded contour, base frame.
        outline_base: The true outline in [m] in the base frame, or None (truth figures None).
        probe_radius_m: Probe tip radius [m].
        band_n: The band (lower limit, F_jam) (eq 71) [N]: a flip goes from below it to past it, or back.
        stiffness_n_per_mm: The tip stiffness the trace reported [N/mm], or None (then the
            compliance is measured as the slope of deviation against force).
        window_mm: The low-pass window [mm].
        closed: The trace closed.

    Returns:
        The findings, and the deviation along the path (None without a truth or points).
    """
    force = np.linalg.norm(contour.f_base_n, axis=1) if len(contour) else np.zeros(0)
    flips = count_flips(force, low_n=band_n[0], high_n=band_n[1])
    compliance, source = ((1.0 / stiffness_n_per_mm, "trace metric")
                          if stiffness_n_per_mm and stiffness_n_per_mm > 0 else (None, None))
    if outline_base is None or len(contour) < MIN_POINTS:
        variation = _high_pass_rms(contour, force, window_mm, closed) if len(contour) >= MIN_POINTS else None
        return Findings(len(contour), None, None, None, None, None, None, variation, compliance,
                        source, _product(variation, compliance), flips, window_mm), None
    metrics = contour_metrics(contour, outline_base=outline_base, probe_radius_m=probe_radius_m)
    deviation = path_deviation(contour, outline_base, probe_radius_m=probe_radius_m,
                               window_mm=window_mm, closed=closed)
    broad = deviation.broad_mm - np.mean(deviation.broad_mm)
    force_high = deviation.force_n - moving_mean(deviation.s_mm, deviation.force_n,
                                                 window=window_mm, closed=closed)
    if compliance is None:
        compliance, source = _compliance_from_slope(deviation.jagged_mm, force_high), "deviation vs force"
    variation = _rms(force_high)
    x_err, y_err = metrics.x_extent_error_mm, metrics.y_extent_error_mm
    return Findings(
        points=len(contour), x_extent_error_mm=x_err, y_extent_error_mm=y_err,
        x_to_y_shrink=abs(x_err) / abs(y_err) if x_err is not None and y_err else None,
        broad_distortion_rms_mm=_rms(broad), broad_distortion_max_mm=float(np.max(np.abs(broad))),
        jaggedness_rms_mm=_rms(deviation.jagged_mm), force_variation_rms_n=variation,
        compliance_mm_per_n=compliance, compliance_source=source,
        force_threshold_jaggedness_mm=_product(variation, compliance), chatter_flips=flips,
        window_mm=window_mm), deviation


def _high_pass_rms(contour: Contour, force: np.ndarray, window_mm: float, closed: bool) -> float:
    """rms of the high-pass of |F| along the recorded path [N] (needs no truth)."""
    p_xy = contour.p_base_m[:, :2]
    s_mm = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p_xy, axis=0), axis=1))]) * 1e3
    return _rms(force - moving_mean(s_mm, force, window=window_mm, closed=closed))


def _compliance_from_slope(jagged_mm: np.ndarray, force_high_n: np.ndarray) -> float | None:
    """Compliance [mm/N]: minus the least-squares slope of deviation against force (pressing
    harder records the point further in); None when the force does not vary."""
    variance = float(np.dot(force_high_n, force_high_n))
    if variance <= 1e-18:
        return None
    return -float(np.dot(jagged_mm, force_high_n)) / variance


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def _product(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a * b
