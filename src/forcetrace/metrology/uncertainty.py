"""The uncertainty of a deviation, and ISO 14253-1's decision rule (evaluation layer).

The expanded uncertainty U = k u_c (k = 2, about 95 %) of one point's deviation combines, in
quadrature, standard uncertainties from

* the workstation's floors (`forcetrace.sim.floors`, from the trace's profile): the encoder's
  resolution (one count, uniform, through each joint's lever) and the force sensor's noise
  through the tip compliance (the compensated point moves by C F);
* the calibration's residual (rms distance of the reference points to the known path after the
  fit, when the trace used a calibration);
* the fit: the transform refitted on bootstrap resamples of the points (drawn with replacement
  by an explicit, seeded generator); the largest standard deviation, over the points, of their
  deviation under those refits.

Decision rule (ISO 14253-1, two-sided zone): conformance is proven when every deviation lies
inside the zone shrunk by U on each side (largest outward <= +TOL - U, largest inward <= -TOL -
U), non-conformance when one lies outside the zone grown by U, and the verdict is "not
decidable" in between.

Lengths in [m] unless named _mm.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from forcetrace.evaluation.alignment import RigidTransform

COVERAGE_FACTOR = 2.0
"""k of the expanded uncertainty U = k u_c."""

BOOTSTRAP_SAMPLES = 32
"""Refits of the bootstrap."""

CONFORMS, DOES_NOT_CONFORM, NOT_DECIDABLE = "conforms", "does not conform", "not decidable"
"""The three outcomes of the decision rule."""


@dataclass(frozen=True)
class Budget:
    """Standard uncertainties of one deviation, each [m] or None when it is not known.

    Attributes:
        encoder_m: The encoder's resolution through the levers.
        force_noise_m: The force sensor's noise through the tip compliance.
        calibration_m: The calibration's residual (None: the trace used no calibration).
        fit_m: The fit's (bootstrap) standard uncertainty (0 for a placement given, not fitted).
    """

    encoder_m: float | None
    force_noise_m: float | None
    calibration_m: float | None
    fit_m: float

    @property
    def combined_m(self) -> float:
        """u_c: the known terms in quadrature [m]."""
        terms = (self.encoder_m, self.force_noise_m, self.calibration_m, self.fit_m)
        return math.sqrt(sum(t * t for t in terms if t is not None))

    @property
    def expanded_m(self) -> float:
        """U = k u_c, k = COVERAGE_FACTOR [m]."""
        return COVERAGE_FACTOR * self.combined_m

    def as_json(self) -> dict:
        """Each standard uncertainty in [mm] (null when not known)."""
        def mm(value: float | None) -> float | None:
            return None if value is None else value * 1e3

        return {"encoder": mm(self.encoder_m), "force_noise": mm(self.force_noise_m),
                "calibration": mm(self.calibration_m), "fit": mm(self.fit_m)}


def bootstrap_fit_m(points_m: np.ndarray, fitted: RigidTransform,
                    refit: Callable[[np.ndarray, RigidTransform], RigidTransform],
                    deviations: Callable[[RigidTransform], np.ndarray], *,
                    rng: np.random.Generator, samples: int = BOOTSTRAP_SAMPLES) -> float:
    """The fit's standard uncertainty of a deviation, by the bootstrap [m].

    Args:
        points_m: The points the fit used, (n, 2) [m].
        fitted: The fit's transform.
        refit: Fits again on a resample (points (m, 2), start transform) -> transform.
        deviations: The deviations of all the points (n,) [m] under a transform.
        rng: The generator drawing the resamples (seeded by the caller).
        samples: How many refits.

    Returns:
        The largest, over the points, standard deviation of their deviation over the refits.

    Raises:
        AlignmentError: fewer than half the resamples could be refitted (a datum fit whose
            datum edges hold a handful of points: a resample can leave one with too few).
    """
    from forcetrace.evaluation.alignment import AlignmentError

    n = len(points_m)
    refitted = []
    for _ in range(samples):
        try:
            refitted.append(deviations(refit(points_m[rng.integers(0, n, n)], fitted)))
        except AlignmentError:  # this resample left a datum with too few points: skipped, counted below
            continue
    if len(refitted) < max(2, samples // 2):
        raise AlignmentError(f"only {len(refitted)} of {samples} bootstrap resamples could be refitted; "
                             "valid: datums with more recorded points along them")
    return float(np.max(np.std(np.array(refitted), axis=0, ddof=1)))


def decide(largest_out_m: float, largest_in_m: float, *, plus_m: float, minus_m: float,
           expanded_m: float) -> str:
    """ISO 14253-1's decision on a two-sided zone [-minus, +plus] with uncertainty U.

    Args:
        largest_out_m: Largest outward deviation, >= 0 [m].
        largest_in_m: Largest inward deviation (as a positive number), >= 0 [m].
        plus_m, minus_m: The zone's outward and inward limits, > 0 [m].
        expanded_m: U [m].

    Returns:
        CONFORMS, DOES_NOT_CONFORM or NOT_DECIDABLE.
    """
    if largest_out_m > plus_m + expanded_m or largest_in_m > minus_m + expanded_m:
        return DOES_NOT_CONFORM
    if largest_out_m <= plus_m - expanded_m and largest_in_m <= minus_m - expanded_m:
        return CONFORMS
    return NOT_DECIDABLE


def workstation_floors_m(profile_name: str) -> tuple[float | None, float | None]:
    """(encoder, force noise) standard uncertainties [m] of a point traced on the simulated
    workstation profile `profile_name` (`forcetrace.sim.floors`, nominal geometry at the
    tracing reference pose); (None, None) for a profile the simulator does not know (a trace
    from hardware or an import without one)."""
    from forcetrace.arm.kinematics import DEFAULT_GEOMETRY
    from forcetrace.errors import ForcetraceError
    from forcetrace.sim.floors import accuracy_floor_mm
    from forcetrace.sim.profile import Profile

    try:
        profile = Profile.named(profile_name)
    except (ForcetraceError, KeyError, ValueError):
        return None, None
    force_mm, encoder_mm = accuracy_floor_mm(profile, DEFAULT_GEOMETRY)
    return encoder_mm * 1e-3, force_mm * 1e-3
