"""The effective stiffness of arm and probe, measured by the trace, and the paper's chatter test.

Paper, section 4 (iii): chattering "occurs when the desired force resolution is smaller than the
product of the effective robot and tool stiffness and the cartesian motion resolution" (eqs
76-77: F_min = K dx_min). Here the force resolution is the band's width, F_jam - F_low (5 oz,
eq 71), and the motion resolution the smallest move the tracer makes, one band correction
(``band_step_m``, about one controller unit at the tip): chatter is predicted when
K x band_step_m > F_jam - F_low.

`StiffnessGauge` watches the trace's own readings and set points (it moves nothing, so it
changes no contour): two consecutive readings in contact (|F_xy| > F_contact_min) whose set
points differ mostly along the contact normal n give a sample (dn, dF) = ((p2 - p1) . n,
(F2 - F1) . n), the first of them right after first contact (the band corrections along F, the
improved algorithm's probe moves). K is the least-squares slope through the first SAMPLES of
them, sum(dF dn) / sum(dn^2): one band correction is about one controller count at the tip, so
a single sample is off by the rounding of its set points to counts, by sensor noise and by the
drift of a sliding contact (on the paper profile single samples scatter from 4 to 14 N/mm about
the 6.6 N/mm of the arm and probe in series). A step into contact (from a reading under
F_contact_min) gives a lower bound: the force rose by (F1 - F0) . n over at most the step's
component along n. The stiffness reported is the larger of the two: with a stiff probe a band
correction often rounds to no controller count at all, and the fit comes out far too soft.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from forcetrace.tracing.config import TraceConfig
from forcetrace.units import newtons_to_ozf

ALONG_NORMAL_COS = 0.7
"""A move counts for a measurement if it went within 45 degrees of the contact normal."""

SAMPLES = 10
"""Samples the stiffness is fitted from (module doc)."""


@dataclass
class StiffnessGauge:
    """The effective stiffness along the contact normal, from consecutive readings (module doc).

    Args:
        config: The loop's parameters (F_contact_min, the band, band_step_m).

    Attributes:
        samples: (dn [m], dF [N]) pairs so far (at most SAMPLES).
        lower_bound_n_per_m: The first contact's approach step's bound [N/m], or None.
    """

    config: TraceConfig
    samples: list[tuple[float, float]] = field(default_factory=list)
    lower_bound_n_per_m: float | None = None
    _last: tuple[np.ndarray, np.ndarray] | None = None

    def observe(self, p_xy_m: np.ndarray, f_base_n: np.ndarray) -> None:
        """Take one reading: set point p (2,) [m] and force F (3,) [N], both in the base frame."""
        p, f = np.array(p_xy_m[:2], dtype=float), np.array(f_base_n[:2], dtype=float)
        last, self._last = self._last, (p, f)
        if last is None or len(self.samples) >= SAMPLES:
            return
        (p0, f0), c = last, self.config
        dp, magnitude = p - p0, float(np.hypot(*f))
        moved = float(np.hypot(*dp))
        if magnitude <= c.f_contact_min_n or moved < 0.5 * c.band_step_m:
            return
        n = f / magnitude
        dn, df = float(dp @ n), float((f - f0) @ n)
        if float(np.hypot(*f0)) <= c.f_contact_min_n:
            # into contact within the move (an oblique face too): the penetration grew by at
            # most dn, so K is at least df / dn. A contact regained after a loss counts only by
            # a move along the normal: a step along the face that meets a corner pushes in by
            # more than its dn (13.5 N/mm "bounds" on a 3-7 N/mm arm).
            first = self.lower_bound_n_per_m is None and not self.samples
            if dn > 1e-7 and df > 0.0 and (first or dn >= ALONG_NORMAL_COS * moved):
                self.lower_bound_n_per_m = max(df / dn, self.lower_bound_n_per_m or 0.0)
            return
        if abs(dn) >= ALONG_NORMAL_COS * moved:
            self.samples.append((dn, df))

    @property
    def stiffness_n_per_m(self) -> float | None:
        """The larger of the samples' least-squares slope and the lower bound [N/m]; None before
        first contact."""
        found = [k for k in (self._slope(), self.lower_bound_n_per_m) if k is not None]
        return max(found) if found else None

    def _slope(self) -> float | None:
        """sum(dF dn) / sum(dn^2) of the samples [N/m], None if there are none or it is not > 0."""
        if not self.samples:
            return None
        dn, df = np.array(self.samples).T
        slope = float(df @ dn / (dn @ dn))
        return slope if slope > 0.0 else None

    @property
    def is_lower_bound(self) -> bool:
        """True if `stiffness_n_per_m` is only the approach step's lower bound."""
        slope, bound = self._slope(), self.lower_bound_n_per_m
        return bound is not None and (slope is None or bound > slope)


def chatter_predicted(stiffness_n_per_m: float | None, config: TraceConfig) -> bool | None:
    """The paper's chatter test: K x band_step_m > F_jam - F_low (module doc); None without K."""
    if stiffness_n_per_m is None:
        return None
    return stiffness_n_per_m * config.band_step_m > config.f_jam_n - config.f_band_low_n


def chatter_sentence(stiffness_n_per_m: float, config: TraceConfig, *, lower_bound: bool) -> str:
    """Why the force chatters, for a student: the numbers of the chatter test."""
    df_n = stiffness_n_per_m * config.band_step_m
    band_n = config.f_jam_n - config.f_band_low_n
    what = "at least " if lower_bound else ""
    return (f"the force chatters (paper, eqs 76-77): arm and probe together are {what}"
            f"{stiffness_n_per_m / 1e3:.0f} N/mm stiff, so the smallest move "
            f"({config.band_step_m * 1e3:.2f} mm) changes the force by {what}"
            f"{float(newtons_to_ozf(df_n)):.1f} oz, more than the "
            f"{float(newtons_to_ozf(band_n)):.0f} oz band the tracer must keep it in; "
            "a softer (compliant) probe holds it")
