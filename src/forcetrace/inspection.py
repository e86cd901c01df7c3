"""Inspection of a traced part against its drawing: best fit, deviations, profile of a line.

Evaluation layer (it measures; nothing that moves the arm reads it). The nominal outline is
given in its drawing's own frame; the recorded probe-centre points in the force-table frame.
The best-fit rigid transform (`forcetrace.alignment`) carries the drawing onto the table:

    p_table = R(rotation) p_drawing + (dx, dy).

Each point's deviation is its signed distance to the nominal outline offset outwards by the
probe radius (where a probe centre touching a perfect part would be, the CMM's probe
compensation): + outside the nominal (material where the drawing has none), - inside. The
profile of a line (ISO 1101, ASME Y14.5) is a zone of width t centred on the nominal; the part
needs a zone of width ``profile = 2 max |deviation|`` and is within tolerance when profile <= t.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.alignment import Fit, RigidTransform, fit_ring, offset_ring

DEFAULT_TOLERANCE_M = 0.0005
"""Profile tolerance when none is given [m] (a 0.5 mm zone, +-0.25 mm)."""


@dataclass(frozen=True)
class Inspection:
    """The outcome of inspecting recorded points against a nominal outline.

    Attributes:
        fit: The best fit (transform drawing -> table, signed deviations of the points).
        points_table_m: Recorded probe-centre points, (n, 2) [m] in the table frame.
        nominal_drawing_m: The nominal outline, (k, 2) [m] in the drawing frame.
        probe_radius_m: Probe tip radius the nominal was offset by [m].
        tolerance_m: Width t of the profile tolerance zone [m].
    """

    fit: Fit
    points_table_m: np.ndarray
    nominal_drawing_m: np.ndarray
    probe_radius_m: float
    tolerance_m: float

    @property
    def transform(self) -> RigidTransform:
        """Carries drawing coordinates to the table frame."""
        return self.fit.transform

    @property
    def deviations_m(self) -> np.ndarray:
        """Signed deviation of each point, (n,) [m], + outside the nominal."""
        return self.fit.distances_m

    @property
    def profile_m(self) -> float:
        """Width of the smallest zone centred on the nominal holding every point [m]."""
        return 2.0 * float(np.max(np.abs(self.deviations_m)))

    @property
    def within_tolerance(self) -> bool:
        """True when the profile fits the tolerance zone (profile <= t)."""
        return self.profile_m <= self.tolerance_m

    def nominal_table_m(self) -> np.ndarray:
        """The nominal outline placed by the fit, (k, 2) [m] in the table frame."""
        return self.transform.apply(self.nominal_drawing_m)

    def probe_path_table_m(self) -> np.ndarray:
        """The nominal offset by the probe radius, placed by the fit, (k, 2) [m], table frame."""
        return self.transform.apply(offset_ring(self.nominal_drawing_m, self.probe_radius_m))

    def classes(self) -> np.ndarray:
        """-1 under (below -t/2), 0 within the zone, +1 over (above +t/2), per point, (n,)."""
        half = self.tolerance_m / 2.0
        return np.where(self.deviations_m > half, 1, np.where(self.deviations_m < -half, -1, 0))

    def largest(self, count: int = 3) -> list[int]:
        """Indices of the largest |deviations|, at least n/8 points apart along the contour."""
        order = np.argsort(-np.abs(self.deviations_m))
        spacing = max(1, len(order) // 8)
        chosen: list[int] = []
        for index in order:
            if all(min(abs(index - c), len(order) - abs(index - c)) >= spacing for c in chosen):
                chosen.append(int(index))
            if len(chosen) == count:
                break
        return chosen

    def as_json(self) -> dict:
        """The figures in [mm] and [deg] (the `inspect --json` keys)."""
        d_mm = self.deviations_m * 1e3
        return {
            "fit": self.fit.method,
            "dx_mm": self.transform.dx_m * 1e3,
            "dy_mm": self.transform.dy_m * 1e3,
            "rotation_deg": self.transform.rotation_deg,
            "rms_deviation_mm": float(np.sqrt(np.mean(d_mm**2))),
            "max_deviation_mm": float(np.max(d_mm)),
            "min_deviation_mm": float(np.min(d_mm)),
            "mean_deviation_mm": float(np.mean(d_mm)),
            "profile_mm": self.profile_m * 1e3,
            "tolerance_mm": self.tolerance_m * 1e3,
            "within_tolerance": self.within_tolerance,
            "points": int(len(d_mm)),
            "points_over": int(np.sum(self.classes() > 0)),
            "points_under": int(np.sum(self.classes() < 0)),
            "probe_radius_mm": self.probe_radius_m * 1e3,
        }


def inspect_points(points_table_m: ArrayLike, nominal_drawing_m: ArrayLike, *, probe_radius_m: float,
                   tolerance_m: float = DEFAULT_TOLERANCE_M, fit: str = "least-squares") -> Inspection:
    """Fit the nominal outline onto recorded probe-centre points and measure their deviations.

    Args:
        points_table_m: Recorded probe-centre points, (n, 2), n >= 3, [m] in the table frame.
        nominal_drawing_m: Nominal outline vertices, (k, 2), [m] in the drawing frame.
        probe_radius_m: Probe tip radius [m] (the nominal is offset outwards by it).
        tolerance_m: Profile tolerance zone width t [m] (> 0).
        fit: "least-squares" or "minimax" (see `forcetrace.alignment`).

    Returns:
        The Inspection.

    Raises:
        AlignmentError: too few points, a bad outline or an unknown fit method.
    """
    from forcetrace.alignment import AlignmentError

    if not tolerance_m > 0.0 or not np.isfinite(tolerance_m):
        raise AlignmentError(f"tolerance {tolerance_m!r} m is not valid; valid: a positive width")
    points = np.asarray(points_table_m, dtype=float).reshape(-1, 2)
    nominal = np.asarray(nominal_drawing_m, dtype=float).reshape(-1, 2)
    result = fit_ring(points, nominal, method=fit, offset_m=probe_radius_m)
    return Inspection(fit=result, points_table_m=points, nominal_drawing_m=nominal,
                      probe_radius_m=float(probe_radius_m), tolerance_m=float(tolerance_m))


@dataclass(frozen=True)
class Repeatability:
    """Two traces of one part compared after a best fit of one onto the other.

    Attributes:
        transform: Carries trace B's points onto trace A's frame (p_A = R p_B + (dx, dy)).
        distances_m: Unsigned distance of every point of A to B's closed contour and of B
            (carried onto A) to A's, (n_a + n_b,) [m].
        points_a, points_b: Point counts.
    """

    transform: RigidTransform
    distances_m: np.ndarray
    points_a: int
    points_b: int

    def as_json(self) -> dict:
        """The figures in [mm] and [deg] (the `parts compare --json` keys)."""
        d_mm = self.distances_m * 1e3
        return {"dx_mm": self.transform.dx_m * 1e3, "dy_mm": self.transform.dy_m * 1e3,
                "rotation_deg": self.transform.rotation_deg,
                "rms_distance_mm": float(np.sqrt(np.mean(d_mm**2))),
                "max_distance_mm": float(np.max(d_mm)),
                "points_a": self.points_a, "points_b": self.points_b}


def compare_contours(a_xy_m: ArrayLike, b_xy_m: ArrayLike) -> Repeatability:
    """Repeatability of two recorded contours of one part: best fit, then distances both ways.

    B's closed contour is fitted onto A's points (least squares, global start); the distances
    are taken from A's points to the fitted B and from the fitted B's points to A, so neither
    trace's point spacing decides the figure.

    Args:
        a_xy_m, b_xy_m: Recorded probe-centre points, (n, 2), n >= 3, [m] (any frames).

    Raises:
        AlignmentError: fewer than 3 points in either.
    """
    from forcetrace.alignment import RingDistance

    a = np.asarray(a_xy_m, dtype=float).reshape(-1, 2)
    b = np.asarray(b_xy_m, dtype=float).reshape(-1, 2)
    fit = fit_ring(a, b)
    b_on_a = fit.transform.apply(b)
    back = np.abs(RingDistance(a).signed(b_on_a))
    return Repeatability(transform=fit.transform, distances_m=np.concatenate([np.abs(fit.distances_m), back]),
                         points_a=len(a), points_b=len(b))
