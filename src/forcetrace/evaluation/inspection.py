"""Inspection of a traced part against its drawing: alignment, deviations, profile of a line.

Evaluation layer (it measures; nothing that moves the arm reads it). The nominal outline is
given in its drawing's own frame; the recorded probe-centre points in the force-table frame.
An alignment carries the drawing onto the table:

    p_table = R(rotation) p_drawing + (dx, dy),

found by a best fit (`forcetrace.evaluation.alignment`: least squares, CMM software's Gaussian fit, or
minimum zone, its Chebyshev fit), set by datums (`forcetrace.metrology.datums`: a line and a
point, a CMM's 3-2-1 alignment) or given (`fit="none"`: the drawing where a fixture holds it).
A symmetric part's fit reports its smallest equivalent rotation (`forcetrace.metrology.symmetry`).

Each point's deviation is its signed distance to the nominal outline offset outwards by the
probe radius (where a probe centre touching a perfect part would be, the CMM's probe
compensation): + outside the nominal (material where the drawing has none), - inside. The
profile of a line (ISO 1101, ASME Y14.5) is a zone of width t centred on the nominal; the part
needs a zone of width ``profile = 2 max |deviation|``. The two-value form (ASME Y14.5.1, PC-DMIS)
is [largest outward, largest inward], each compared with its own limit (+TOL outward, -TOL
inward; t/2 each by default). The verdict follows ISO 14253-1 with the expanded uncertainty U
(`forcetrace.metrology.uncertainty`) and says "where inspected" when the probe ball cannot reach
part of the drawing (`forcetrace.metrology.reach`) or the trace did not cover all of it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.evaluation.alignment import (AlignmentError, Fit, RigidTransform, RingDistance, fit_ring, offset_ring,
                                  refine_least_squares, refine_minimum_zone, signed_distances)
from forcetrace.metrology.coverage import covered_share
from forcetrace.metrology.reach import Reach, unreachable
from forcetrace.metrology.uncertainty import (COVERAGE_FACTOR, DOES_NOT_CONFORM, NOT_DECIDABLE, Budget,
                                              bootstrap_fit_m, decide)

DEFAULT_TOLERANCE_M = 0.0005
"""Profile tolerance when none is given [m] (a 0.5 mm zone, +-0.25 mm)."""

FITS = ("least-squares", "minimum-zone", "minimax", "none", "datum")
"""Alignments `inspect_points` accepts ("minimax" is "minimum-zone"'s older name)."""

FIT_NAMES = {"least-squares": "least squares (Gaussian)", "minimum-zone": "minimum zone (Chebyshev)",
             "minimax": "minimum zone (Chebyshev)", "none": "none (the drawing as placed)",
             "datum": "datum alignment (3-2-1: line A, point B)"}
"""What CMM software calls each alignment."""

FULL_COVERAGE = 0.99
"""A trace covers its nominal fully when at least this share of the probe path has points."""


@dataclass(frozen=True)
class Limits:
    """The profile zone's limits, each a positive distance from the nominal [m].

    Attributes:
        plus_m: How far outside the nominal a point may lie (+TOL).
        minus_m: How far inside (-TOL, as a positive number).
    """

    plus_m: float
    minus_m: float

    @classmethod
    def symmetric(cls, width_m: float) -> Limits:
        """A zone of width t centred on the nominal: +-t/2."""
        return cls(width_m / 2.0, width_m / 2.0)

    @property
    def width_m(self) -> float:
        """The zone's width t = plus + minus [m]."""
        return self.plus_m + self.minus_m


@dataclass(frozen=True)
class Inspection:
    """The outcome of inspecting recorded points against a nominal outline.

    Attributes:
        fit: The alignment (transform drawing -> table, signed deviations of the points).
        points_table_m: Recorded probe-centre points, (n, 2) [m] in the table frame.
        nominal_drawing_m: The nominal outline, (k, 2) [m] in the drawing frame.
        probe_radius_m: Probe tip radius the nominal was offset by [m].
        tolerance_m: Width t of the profile tolerance zone [m] (plus + minus).
        limits: The zone's outward and inward limits (None: +-t/2).
        reach: What of the nominal the probe ball cannot touch (None: not computed).
        budget: The uncertainty budget of a deviation (None: not computed, U unknown).
        covered: Share of the nominal's probe path the points cover (0..1), or None.
        trace_complete: False for a trace that stopped before it closed.
        datums: Names of datums A and B of a datum alignment, or None.
    """

    fit: Fit
    points_table_m: np.ndarray
    nominal_drawing_m: np.ndarray
    probe_radius_m: float
    tolerance_m: float
    limits: Limits | None = None
    reach: Reach | None = None
    budget: Budget | None = None
    covered: float | None = None
    trace_complete: bool = True
    datums: tuple[str, str] | None = None

    @property
    def transform(self) -> RigidTransform:
        """Carries drawing coordinates to the table frame."""
        return self.fit.transform

    @property
    def zone(self) -> Limits:
        """The zone's limits (+-t/2 unless given)."""
        return self.limits or Limits.symmetric(self.tolerance_m)

    @property
    def deviations_m(self) -> np.ndarray:
        """Signed deviation of each point, (n,) [m], + outside the nominal."""
        return self.fit.distances_m

    @property
    def profile_m(self) -> float:
        """Width of the smallest zone centred on the nominal holding every point [m]."""
        return 2.0 * float(np.max(np.abs(self.deviations_m)))

    @property
    def two_value_m(self) -> tuple[float, float]:
        """[largest outward, largest inward] deviation, each >= 0 [m] (ASME Y14.5.1)."""
        d = self.deviations_m
        return max(0.0, float(np.max(d))), max(0.0, float(-np.min(d)))

    @property
    def within_tolerance(self) -> bool:
        """True when every deviation is inside the zone (largest outward <= +TOL, largest
        inward <= -TOL; for a centred zone: profile <= t), uncertainty aside."""
        out, inward = self.two_value_m
        return out <= self.zone.plus_m and inward <= self.zone.minus_m

    @property
    def uncertainty_m(self) -> float | None:
        """U (k = 2) of a deviation [m], or None when no budget was computed."""
        return None if self.budget is None else self.budget.expanded_m

    @property
    def not_inspected_m(self) -> float | None:
        """Length of the nominal the probe ball cannot touch [m], or None."""
        return None if self.reach is None else self.reach.length_m

    @property
    def decision(self) -> str:
        """ISO 14253-1: "conforms", "does not conform" or "not decidable" (with U; without a
        budget, the plain comparison)."""
        out, inward = self.two_value_m
        return decide(out, inward, plus_m=self.zone.plus_m, minus_m=self.zone.minus_m,
                      expanded_m=self.uncertainty_m or 0.0)

    @property
    def fully_covered(self) -> bool:
        """True when the ball reaches all of the nominal and the trace covers all of it."""
        return (self.trace_complete and not self.not_inspected_m
                and (self.covered is None or self.covered >= FULL_COVERAGE))

    @property
    def verdict(self) -> str:
        """"within tolerance" (or "... where inspected"), "out of tolerance", "not decidable"."""
        decision = self.decision
        if decision == DOES_NOT_CONFORM:
            return "out of tolerance"
        if decision == NOT_DECIDABLE:
            return "not decidable (a deviation is within the uncertainty of a limit)"
        return "within tolerance" if self.fully_covered else "within tolerance where inspected"

    def nominal_table_m(self) -> np.ndarray:
        """The nominal outline placed by the fit, (k, 2) [m] in the table frame."""
        return self.transform.apply(self.nominal_drawing_m)

    def probe_path_table_m(self) -> np.ndarray:
        """The nominal offset by the probe radius, placed by the fit, (k, 2) [m], table frame."""
        return self.transform.apply(offset_ring(self.nominal_drawing_m, self.probe_radius_m))

    def classes(self) -> np.ndarray:
        """-1 under (below -TOL), 0 within the zone, +1 over (above +TOL), per point, (n,)."""
        d = self.deviations_m
        return np.where(d > self.zone.plus_m, 1, np.where(d < -self.zone.minus_m, -1, 0))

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
        out, inward = self.two_value_m
        return {
            "fit": self.fit.method,
            "fit_name": FIT_NAMES.get(self.fit.method, self.fit.method),
            "datums": list(self.datums) if self.datums else None,
            "dx_mm": self.transform.dx_m * 1e3,
            "dy_mm": self.transform.dy_m * 1e3,
            "rotation_deg": self.transform.rotation_deg,
            "rms_deviation_mm": float(np.sqrt(np.mean(d_mm**2))),
            "max_deviation_mm": float(np.max(d_mm)),
            "min_deviation_mm": float(np.min(d_mm)),
            "mean_deviation_mm": float(np.mean(d_mm)),
            "profile_mm": self.profile_m * 1e3,
            "profile_two_value_mm": [out * 1e3, inward * 1e3],
            "tolerance_mm": self.tolerance_m * 1e3,
            "tolerance_plus_mm": self.zone.plus_m * 1e3,
            "tolerance_minus_mm": self.zone.minus_m * 1e3,
            "within_tolerance": self.within_tolerance,
            "uncertainty_mm": None if self.uncertainty_m is None else self.uncertainty_m * 1e3,
            "uncertainty_k": COVERAGE_FACTOR,
            "uncertainty_terms_mm": None if self.budget is None else self.budget.as_json(),
            "decision": self.decision,
            "verdict": self.verdict,
            "not_inspected_mm": None if self.not_inspected_m is None else self.not_inspected_m * 1e3,
            "not_inspected": None if self.reach is None else self.reach.as_json(),
            "nominal_covered": self.covered,
            "points": int(len(d_mm)),
            "points_over": int(np.sum(self.classes() > 0)),
            "points_under": int(np.sum(self.classes() < 0)),
            "probe_radius_mm": self.probe_radius_m * 1e3,
        }


@dataclass(frozen=True)
class Floors:
    """What the workstation and its calibration leave in every point (standard uncertainties,
    [m], None when not known): see `forcetrace.metrology.uncertainty`."""

    encoder_m: float | None = None
    force_noise_m: float | None = None
    calibration_m: float | None = None


def inspect_points(points_table_m: ArrayLike, nominal_drawing_m: ArrayLike, *, probe_radius_m: float,
                   tolerance_m: float = DEFAULT_TOLERANCE_M, fit: str = "least-squares",
                   limits: Limits | None = None, placement: RigidTransform | None = None,
                   datums: str | None = None, symmetric: bool = True,
                   rng: np.random.Generator | None = None, floors: Floors | None = None,
                   trace_complete: bool = True) -> Inspection:
    """Align the nominal outline with recorded probe-centre points and measure their deviations.

    Args:
        points_table_m: Recorded probe-centre points, (n, 2), n >= 3, [m] in the table frame.
        nominal_drawing_m: Nominal outline vertices, (k, 2), [m] in the drawing frame.
        probe_radius_m: Probe tip radius [m] (the nominal is offset outwards by it).
        tolerance_m: Profile tolerance zone width t [m] (> 0); ignored when limits are given.
        fit: One of FITS: "least-squares", "minimum-zone" ("minimax"), "none" (the drawing
            at `placement`) or "datum" (`datums`).
        limits: The zone's outward and inward limits (default +-t/2).
        placement: The drawing's placement in the table frame for fit "none" (default: as
            drawn).
        datums: Datum edges "A,B" for fit "datum" (`forcetrace.metrology.datums`).
        symmetric: Report a symmetric part's smallest equivalent rotation (best fits only).
        rng: Draws the bootstrap of the fit's uncertainty; None: no uncertainty is computed.
        floors: The workstation's and calibration's standard uncertainties (with rng).
        trace_complete: False for a trace that stopped before it closed.

    Returns:
        The Inspection.

    Raises:
        AlignmentError: too few points, a bad outline, a bad tolerance, an unknown fit, datums
            that are not edges of the drawing.
    """
    if limits is not None:
        tolerance_m = limits.width_m
        bad = not (limits.plus_m > 0.0 and limits.minus_m > 0.0 and np.isfinite(limits.width_m))
    else:
        bad = not (tolerance_m > 0.0 and np.isfinite(tolerance_m))
    if bad:
        raise AlignmentError(f"tolerance {tolerance_m!r} m is not valid; valid: a positive width")
    if fit not in FITS:
        raise AlignmentError(f"fit {fit!r} is not valid; valid: {', '.join(FITS)}")
    points = np.asarray(points_table_m, dtype=float).reshape(-1, 2)
    nominal = np.asarray(nominal_drawing_m, dtype=float).reshape(-1, 2)
    target = RingDistance(offset_ring(nominal, probe_radius_m))
    transform, refit, names = _align(points, nominal, target, fit=fit, probe_radius_m=probe_radius_m,
                                     placement=placement, datums=datums, symmetric=symmetric)
    result = Fit(transform=transform, distances_m=signed_distances(points, target, transform), method=fit)
    budget = None
    if rng is not None:
        fit_m = 0.0 if refit is None else bootstrap_fit_m(
            points, transform, refit, lambda t: signed_distances(points, target, t), rng=rng)
        floors = floors or Floors()
        budget = Budget(encoder_m=floors.encoder_m, force_noise_m=floors.force_noise_m,
                        calibration_m=floors.calibration_m, fit_m=fit_m)
    covered = covered_share(points, transform.apply(target.vertices_m))
    return Inspection(fit=result, points_table_m=points, nominal_drawing_m=nominal,
                      probe_radius_m=float(probe_radius_m), tolerance_m=float(tolerance_m),
                      limits=limits, reach=unreachable(nominal, probe_radius_m), budget=budget,
                      covered=covered, trace_complete=trace_complete, datums=names)


Refit = Callable[[np.ndarray, RigidTransform], RigidTransform]


def _align(points: np.ndarray, nominal: np.ndarray, target: RingDistance, *, fit: str,
           probe_radius_m: float, placement: RigidTransform | None, datums: str | None,
           symmetric: bool) -> tuple[RigidTransform, Refit | None, tuple[str, str] | None]:
    """(placement drawing -> table, how to refit a resample or None, datum names or None)."""
    from forcetrace.evaluation.alignment import MIN_POINTS

    if len(points) < MIN_POINTS or not np.all(np.isfinite(points)):
        raise AlignmentError(f"a fit needs at least {MIN_POINTS} finite points, got {len(points)}")
    if fit == "none":
        return placement or RigidTransform(), None, None
    if placement is not None:
        raise AlignmentError(f"a placement of the drawing is given only with fit 'none', not {fit!r}")
    if fit == "datum":
        from forcetrace.metrology.datums import datum_fit, parse_datums

        if not datums:
            raise AlignmentError("fit 'datum' needs datums A,B (edges of the drawing, e.g. E1,E2)")
        edges = parse_datums(datums, nominal)
        start = fit_ring(points, nominal, offset_m=probe_radius_m).transform

        def refit_datum(sample: np.ndarray, around: RigidTransform) -> RigidTransform:
            return datum_fit(sample, edges, probe_radius_m=probe_radius_m, start=around)

        return refit_datum(points, start), refit_datum, (edges[0].name, edges[1].name)
    if datums:
        raise AlignmentError(f"datums are used only with fit 'datum', not {fit!r}")
    method = "least-squares" if fit == "least-squares" else "minimax"
    transform = fit_ring(points, nominal, method=method, offset_m=probe_radius_m).transform
    if symmetric:
        from forcetrace.metrology.symmetry import centroid_m, rotational_order, smallest_equivalent

        transform = smallest_equivalent(transform, order=rotational_order(nominal), centre_m=centroid_m(nominal))

    def refit_best(sample: np.ndarray, around: RigidTransform) -> RigidTransform:
        if method == "least-squares":
            return refine_least_squares(sample, target, around, iterations=8)
        return refine_minimum_zone(sample, target, around)

    return transform, refit_best, None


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
    from forcetrace.evaluation.alignment import RingDistance

    a = np.asarray(a_xy_m, dtype=float).reshape(-1, 2)
    b = np.asarray(b_xy_m, dtype=float).reshape(-1, 2)
    fit = fit_ring(a, b)
    b_on_a = fit.transform.apply(b)
    back = np.abs(RingDistance(a).signed(b_on_a))
    return Repeatability(transform=fit.transform, distances_m=np.concatenate([np.abs(fit.distances_m), back]),
                         points_a=len(a), points_b=len(b))
