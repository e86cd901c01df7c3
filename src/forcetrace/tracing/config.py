"""`TraceConfig`: every parameter of the paper's tracing algorithm, with the paper's values.

Every algorithm run by the tracing loop (`forcetrace.tracing.loop`) reads its approach, band,
stopping circle, limits and recovery parameters here; an algorithm's own extras (e.g. the
improved algorithm's `ImprovedConfig`) live with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from forcetrace.errors import UsageError
from forcetrace.units import ozf_to_newtons

POSITIVE_LENGTHS = ("approach_step_m", "step_m", "band_step_m", "stop_radius_m", "max_approach_m",
                    "back_off_m", "reapproach_m", "reapproach_step_m")
"""Lengths that must be above zero (a zero step never gets anywhere: the approach would spin)."""

COUNTS = ("max_band_corrections", "max_halvings", "max_points", "max_reapproaches",
          "max_lockup_retries")
"""Counts: whole numbers, at least 0 (max_points at least 1)."""

OPTIONAL = ("max_moves", "f_band_low_set_n", "f_jam_test_n", "f_reapproach_n", "f_park_n")
"""Parameters that may be None (the loop then uses the paper's rule for them)."""

MOST_MOVES = 10_000_000
"""Most steps one approach or re-approach may take (its length over its step)."""


@dataclass(frozen=True)
class TraceConfig:
    """Every parameter of the paper's algorithm, with the paper's values where it gives them.

    Attributes:
        approach_step_m: Approach increment (paper: 0.6 mm) [m].
        f_contact_min_n: Contact threshold F_contact_min (paper: 5 oz, eq 70) [N].
        f_jam_n: Upper band limit F_jam (paper: 15 oz, eq 71) [N]; the lower limit is
            (F_jam + F_contact_min) / 2 = 10 oz, the paper's desired force.
        step_m: Right-angle step dr (eqs 72-73; the paper gives no number) [m].
        band_step_m: Size of one band-correction move along the force [m], about one
            controller unit at the tip.
        max_band_corrections: Band-correction moves tried before a point is recorded anyway.
        stop_radius_m: Radius of the stopping circle round the first contact (Figure 9) [m].
        max_halvings: Bisections tried after a contact loss before giving up (Figure 10).
        max_approach_m: How far the approach may go before "no object found" [m].
        max_points: Safety limit on the number of recorded points.
        z_m: Tracing height of the probe centre above the table top [m].
        safe_p_base_m: The SAFE position, clear above the force table [m] in the base frame.
        back_off_m: How far the force watchdog backs the probe off along -F before it
            re-approaches [m] (parking after a stop backs off `forcetrace.arm.parking.BACK_OFF_M`).
        reapproach_m: How far a re-approach from the last good point may go towards the
            object after a contact jump (slip) or a loss the bisection did not regain [m].
        reapproach_step_m: Step of a re-approach [m]: finer than the first approach's, as the
            object is known to be within a few mm (keeps the first touch under the watchdog).
        max_reapproaches: Re-approaches allowed per trace before it stops safely.
        max_lockup_retries: Times a set point is retried after a controller lock-up that was
            not a jam (reset, back to the last good point, send again) before a safe stop.
        max_moves: Step budget: set points a trace may send before it ends as failed
            ("step budget used up", parked), or None for no budget but max_points.
        f_band_low_set_n: The band's lower limit [N] if not eq 71's (F_jam + F_contact_min)/2.
        f_jam_test_n: Force [N] past which a lock-up counts as a jam (default F_contact_min).
        f_reapproach_n: Contact threshold [N] of a re-approach (default F_contact_min).
        f_park_n: Force [N] above which parking backs off along -F first (default
            F_contact_min; `forcetrace.arm.parking` takes a share of it).
    """

    approach_step_m: float = 0.0006
    f_contact_min_n: float = float(ozf_to_newtons(5.0))
    f_jam_n: float = float(ozf_to_newtons(15.0))
    step_m: float = 0.0004
    band_step_m: float = 0.00006
    max_band_corrections: int = 12
    stop_radius_m: float = 0.0015
    max_halvings: int = 6
    max_approach_m: float = 0.05
    max_points: int = 4000
    z_m: float = 0.02
    safe_p_base_m: tuple[float, float, float] = (0.22, 0.0, 0.09)
    back_off_m: float = 0.0015
    reapproach_m: float = 0.004
    reapproach_step_m: float = 0.0002
    max_reapproaches: int = 3
    max_lockup_retries: int = 2
    max_moves: int | None = None
    f_band_low_set_n: float | None = None
    f_jam_test_n: float | None = None
    f_reapproach_n: float | None = None
    f_park_n: float | None = None

    def __post_init__(self) -> None:
        self.check()


    def check(self) -> None:
        """Refuse parameters the loop cannot run with, before anything moves.

        Raises:
            UsageError: a number that is not finite, a length or step of zero or less, a count
                below zero (or not whole), F_jam not above F_contact_min > 0, a tracing height
                below 0 or above SAFE, or an approach of more than MOST_MOVES steps.
        """
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            if value is None and f.name in OPTIONAL:
                continue
            if f.name == "max_moves":
                if not (isinstance(value, int) and not isinstance(value, bool)) or value < 1:
                    raise UsageError(f"config max_moves = {value!r}: valid: a whole number >= 1, or None")
                continue
            if f.name in COUNTS:
                if not (isinstance(value, int) and not isinstance(value, bool)) or value < (f.name == "max_points"):
                    raise UsageError(f"config {f.name} = {value!r}: valid: a whole number >= "
                                     f"{int(f.name == 'max_points')}")
            elif not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
                raise UsageError(f"config {f.name} = {value!r}: valid: finite numbers")
            if f.name in POSITIVE_LENGTHS and not value > 0:
                raise UsageError(f"config {f.name} = {value!r}: valid: a length above 0 [m]")
        if len(self.safe_p_base_m) != 3:
            raise UsageError(f"config safe_p_base_m = {self.safe_p_base_m!r}: valid: (x, y, z) [m]")
        if not 0 < self.f_contact_min_n < self.f_jam_n:
            raise UsageError(f"config f_contact_min_n = {self.f_contact_min_n!r}, f_jam_n = "
                             f"{self.f_jam_n!r}: valid: 0 < F_contact_min < F_jam [N]")
        if not 0 <= self.z_m < self.safe_p_base_m[2]:
            raise UsageError(f"config z_m = {self.z_m!r}: valid: from 0 to below SAFE's height "
                             f"{self.safe_p_base_m[2]!r} [m]")
        for length, step in (("max_approach_m", "approach_step_m"), ("reapproach_m", "reapproach_step_m")):
            if getattr(self, length) / getattr(self, step) > MOST_MOVES:
                raise UsageError(f"config {step} = {getattr(self, step)!r}: valid: at least "
                                 f"{length} / {MOST_MOVES} [m]")

    @property
    def f_band_low_n(self) -> float:
        """Lower band limit (F_jam + F_contact_min) / 2 (eq 71) [N], or f_band_low_set_n."""
        if self.f_band_low_set_n is not None:
            return self.f_band_low_set_n
        return 0.5 * (self.f_jam_n + self.f_contact_min_n)

    @property
    def reapproach_contact_n(self) -> float:
        """Contact threshold of a re-approach [N]: f_reapproach_n, else F_contact_min."""
        return self.f_contact_min_n if self.f_reapproach_n is None else self.f_reapproach_n

    @property
    def park_contact_n(self) -> float:
        """Contact level of parking [N]: f_park_n, else F_contact_min."""
        return self.f_contact_min_n if self.f_park_n is None else self.f_park_n

    def is_jam(self, f_now_n: float, f_before_n: float) -> bool:
        """Whether a controller lock-up with |F| = f_now_n [N] (all three axes: pressing down on a
        part's top is a jam too) after the reset, where the last reading before it was
        f_before_n [N], is a jam (the probe pressed into something: the
        force past contact and risen by more than half the band) rather than a plain lock-up."""
        past = self.f_contact_min_n if self.f_jam_test_n is None else self.f_jam_test_n
        return f_now_n > past and f_now_n - f_before_n > 0.5 * (self.f_jam_n - self.f_contact_min_n)


PAPER_CONFIG = TraceConfig()
