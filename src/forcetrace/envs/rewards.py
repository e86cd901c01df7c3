"""The contour-tracing environment's reward: the only part of it that reads the part's truth.

The truth only measures: the coverage term compares the recorded points with the true probe
path (`forcetrace.evaluation.metrics`), exactly as a trace's metrics do after the fact. Nothing here
moves the arm or feeds the observation.

Terms (each returned by name, so ``info["reward_terms"]`` shows them):

    coverage   +COVERAGE_PER_MM for each mm of the true probe-centre path newly within
               `forcetrace.evaluation.metrics.COVERAGE_TOLERANCE_M` of a recorded point.
    band       +BAND_BONUS when the reading is inside the band of eq 71.
    over       -OVER_PER_OZ for each oz of |F| above the band's upper limit F_jam.
    lost       -LOST_PENALTY when the reading shows no contact (eq 70 not met).
    closed     +CLOSE_BONUS x the share of the path covered, once, when the stopping circle
               closes the contour (Figure 9): leaving the circle and stepping back into it
               at once earns next to nothing.
    stopped    -STOP_PENALTY once, when the watchdog, a jam or the envelope ends the episode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from forcetrace.evaluation.metrics import COVERAGE_TOLERANCE_M, Truth, point_errors_m, probe_centre_path
from forcetrace.units import newtons_to_ozf

COVERAGE_PER_MM = 1.0
BAND_BONUS = 0.1
OVER_PER_OZ = 0.05
LOST_PENALTY = 0.05
CLOSE_BONUS = 10.0
STOP_PENALTY = 10.0
SAMPLE_SPACING_M = 0.0001
"""Spacing of the samples along the true probe path [m]."""

TERMS = ("coverage", "band", "over", "lost", "closed", "stopped")
"""The reward's terms, in the order they are reported."""


@dataclass(frozen=True)
class StepOutcome:
    """What one step did, as the reward sees it.

    Attributes:
        f_xy_n: |F_xy| of the step's reading [N] (0 when the episode stopped before a reading).
        recorded_xy_m: The point the step recorded, (2,) [m] in the base frame, or None.
        closed: Whether the step closed the contour.
        stopped: Whether the watchdog, a jam, the envelope or the workspace ended the episode.
    """

    f_xy_n: float
    recorded_xy_m: np.ndarray | None
    closed: bool = False
    stopped: bool = False


class CoverageReward:
    """The reward terms of one episode, measured against the part's true outline.

    Args:
        truth: The part's true outline on the table.
        probe_radius_m: The probe ball's radius [m] (the true probe path is the outline
            offset by it).
        f_contact_min_n, f_band_low_n, f_jam_n: The paper's thresholds (eqs 70-71) [N].
    """

    def __init__(self, truth: Truth, *, probe_radius_m: float, f_contact_min_n: float,
                 f_band_low_n: float, f_jam_n: float) -> None:
        self.path = probe_centre_path(truth.outline_base, probe_radius_m)
        n = max(int(self.path.length / SAMPLE_SPACING_M), 8)
        s = np.linspace(0.0, self.path.length, n, endpoint=False)
        self._samples = shapely.line_interpolate_point(self.path, s)
        self._tree = shapely.STRtree(self._samples)
        self._covered = np.zeros(n, dtype=bool)
        self._sample_m = self.path.length / n
        self.f_contact_min_n, self.f_band_low_n, self.f_jam_n = f_contact_min_n, f_band_low_n, f_jam_n

    @property
    def coverage(self) -> float:
        """Share of the true probe path covered so far, in [0, 1]."""
        return float(self._covered.mean())

    def terms(self, step: StepOutcome) -> dict[str, float]:
        """The reward terms of one step (see the module doc), by name."""
        out = dict.fromkeys(TERMS, 0.0)
        if step.recorded_xy_m is not None:
            out["coverage"] = COVERAGE_PER_MM * 1e3 * self.cover(step.recorded_xy_m)
        f = step.f_xy_n
        if not step.stopped:
            if f <= self.f_contact_min_n:
                out["lost"] = -LOST_PENALTY
            elif self.f_band_low_n < f < self.f_jam_n:
                out["band"] = BAND_BONUS
        if f > self.f_jam_n:
            out["over"] = -OVER_PER_OZ * float(newtons_to_ozf(f - self.f_jam_n))
        out["closed"] = CLOSE_BONUS * self.coverage if step.closed else 0.0
        out["stopped"] = -STOP_PENALTY if step.stopped else 0.0
        return out

    def cover(self, p_xy_m: np.ndarray) -> float:
        """Mark the true path within the coverage tolerance of a recorded point (2,) [m] as
        covered; returns the length newly covered [m]."""
        near = self._tree.query(shapely.points(p_xy_m[0], p_xy_m[1]), predicate="dwithin",
                                distance=COVERAGE_TOLERANCE_M)
        fresh = near[~self._covered[near]]
        self._covered[fresh] = True
        return float(len(fresh)) * self._sample_m

    def rms_error_mm(self, p_xy_m: np.ndarray) -> float | None:
        """RMS distance of recorded points (n, 2) [m] to the true probe path [mm]; None for none."""
        if len(p_xy_m) == 0:
            return None
        errors = point_errors_m(p_xy_m, self.path)
        return float(1e3 * np.sqrt(np.mean(errors ** 2)))
