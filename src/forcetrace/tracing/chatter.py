"""Chatter: the contact force flipping across the band (paper section 4 (iii), eqs 76-77).

"Chattering occurs when the desired force resolution is smaller than the product of the
effective robot and tool stiffness and the cartesian motion resolution": with a hard probe one
band-correction move (the motion resolution dx_min) changes the force by F_min = K dx_min
(eq 76), more than the band is wide, so the force jumps from below the band to past it and back.

A flip is one change between "below the band" (|F| at or under the band's lower limit, eq 71,
contact lost included) and "pressed past the band" (|F| at or over F_jam) in the sequence of
force readings, readings inside the band in between ignored. `count_flips` counts them in a
stored sequence (`forcetrace analyze`), `ChatterWatch` as the tracer reads (the trace's
``chatter_flips``) and judges the paper's criterion from what it saw. Nothing here reads a
true outline.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.tracing.config import TraceConfig

CHATTER_FLIPS_TO_STOP = 40
"""Flips after which a trace whose force chatters by the paper's criterion stops (parked)..."""

CHATTER_FLIPS_PER_POINT = 0.2
"""... if it flipped at least this often per recorded point: a hard probe flips on a quarter to
two thirds of its points; a compliant one that the criterion only just condemns (the ideal
profile's 20 N/mm probe) flips now and then at a corner, and closes."""


def chatter_stops(flips: int, points: int) -> bool:
    """Whether `flips` flips over `points` recorded points end the trace (the constants above)."""
    return flips >= CHATTER_FLIPS_TO_STOP and flips >= CHATTER_FLIPS_PER_POINT * points


def force_states(force_n: ArrayLike, *, low_n: float, high_n: float) -> np.ndarray:
    """Each reading's state: -1 below the band (|F| <= low_n), +1 past it (|F| >= high_n), else 0.

    Args:
        force_n: Force magnitudes, shape (n,), in [N].
        low_n: The band's lower limit (eq 71) [N].
        high_n: Its upper limit F_jam [N].

    Returns:
        States, shape (n,), ints in {-1, 0, 1}.
    """
    f = np.asarray(force_n, dtype=float).reshape(-1)
    return np.where(f <= low_n, -1, np.where(f >= high_n, 1, 0))


def count_flips(force_n: ArrayLike, *, low_n: float, high_n: float) -> int:
    """Number of flips between below the band and past it (module doc).

    Args:
        force_n: Force magnitudes in reading order, shape (n,), in [N].
        low_n: The band's lower limit (eq 71) [N].
        high_n: Its upper limit F_jam [N].
    """
    return len(flip_indices(force_n, low_n=low_n, high_n=high_n))


def flip_indices(force_n: ArrayLike, *, low_n: float, high_n: float) -> np.ndarray:
    """Indices of the readings that complete a flip, shape (count_flips,), ints."""
    states = force_states(force_n, low_n=low_n, high_n=high_n)
    where = np.flatnonzero(states != 0)
    return where[1:][np.diff(states[where]) != 0] if len(where) > 1 else np.zeros(0, dtype=int)


@dataclass
class ChatterWatch:
    """Counts flips reading by reading and estimates F_min = K dx_min (eq 76) from them.

    Attributes:
        low_n, high_n: The band (eq 71) [N].
        motion_resolution_m: The smallest move the tracer makes to correct the force, dx_min [m].
        flips: Flips seen so far.
        jumps_n: Each flip straight across the band (from one reading below it to the next past
            it, or back): the change of |F| scaled to the motion resolution, |dF| dx_min /
            max(|dp|, dx_min) [N] with dp the set point's move between the two readings. A
            band correction (|dp| = dx_min) counts its whole jump; a long step that met a corner
            (the improved algorithm's 0.5-1 mm steps) counts what dx_min of it would have made,
            so F_min stays K dx_min (eq 76) and a compliant arm's corner is no chatter.
    """

    low_n: float
    high_n: float
    motion_resolution_m: float
    flips: int = 0
    jumps_n: list[float] = field(default_factory=list)
    _state: int = 0
    _last_n: float | None = None
    _last_state: int = 0
    _last_p: np.ndarray | None = None

    def see(self, magnitude_n: float, p_xy_m: ArrayLike | None = None) -> bool:
        """Take one reading |F| [N] at set point p_xy_m (2,) [m] in the base frame (None: the
        move since the last reading is taken as dx_min); True if it completes a flip."""
        state = -1 if magnitude_n <= self.low_n else (1 if magnitude_n >= self.high_n else 0)
        flipped = state != 0 and self._state != 0 and state != self._state
        p = None if p_xy_m is None else np.asarray(p_xy_m, dtype=float)[:2]
        if flipped:
            self.flips += 1
            if self._last_n is not None and self._last_state == -state:  # straight across the band
                moved = (self.motion_resolution_m if p is None or self._last_p is None
                         else float(np.hypot(*(p - self._last_p))))
                scale = self.motion_resolution_m / max(moved, self.motion_resolution_m)
                self.jumps_n.append(abs(magnitude_n - self._last_n) * scale)
        if state != 0:
            self._state = state
        self._last_n, self._last_state, self._last_p = magnitude_n, state, p
        return flipped

    @property
    def f_min_n(self) -> float | None:
        """F_min = K dx_min (eq 76) as the flips show it: the median force jump of a flip [N]."""
        return float(np.median(self.jumps_n)) if self.jumps_n else None

    @property
    def chatters(self) -> bool:
        """The paper's criterion holds: the band is narrower than F_min (eq 76)."""
        f_min = self.f_min_n
        return f_min is not None and self.high_n - self.low_n < f_min

    def sentence(self) -> str:
        """Why the force chatters (or that it did not), one sentence for the trace's message."""
        f_min = self.f_min_n
        if f_min is None:
            return "the force did not chatter"
        k = f_min / self.motion_resolution_m * 1e-3
        verdict = "narrower" if self.chatters else "not narrower"
        return (f"the force chattered ({self.flips} flips across the band): the band's "
                f"{self.high_n - self.low_n:.2f} N is {verdict} than stiffness x motion resolution "
                f"(about {k:.0f} N/mm x {self.motion_resolution_m * 1e3:.2f} mm = {f_min:.2f} N, "
                "paper section 4 (iii), eq 76)")


HARD_PROBE_STEP_M = 0.0001
"""Approach and re-approach step of a hard probe [m]. The tip of the paper's arm with a rigid
probe is about 31-35 N/mm radially, so the first reading past contact is at most
F_contact_min + 35 N/mm x 0.1 mm = 4.9 N, under the watchdog's 27 oz (7.5 N) and the controller's
40 oz jam: the 0.6 mm step of the compliant probe would press 20 N into the part at first touch."""


HARD_PROBE_DR_M = 0.0002
"""Right-angle step dr of a hard probe [m]: a step whose direction is a few degrees into the
part presses K dr sin(angle) into it; half the compliant probe's 0.4 mm halves that."""


def for_hard_probe(config: TraceConfig) -> TraceConfig:
    """`config` with the approach and re-approach steps (HARD_PROBE_STEP_M) and the right-angle
    step (HARD_PROBE_DR_M) of a hard probe."""
    return replace(config, approach_step_m=min(config.approach_step_m, HARD_PROBE_STEP_M),
                   reapproach_step_m=min(config.reapproach_step_m, HARD_PROBE_STEP_M),
                   step_m=min(config.step_m, HARD_PROBE_DR_M))
