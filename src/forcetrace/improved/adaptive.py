"""Adaptive step length (beyond the paper): long on straight stretches, short where the force turns.

The paper's dr is fixed (eqs 72-73). Here the next step is

    s = clip(min(turn_per_step / kappa, growth * s_prev, s_concave), s_min, s_max)

with kappa the turn rate of the force direction per metre of travel beyond what sensor noise
explains (it decays slowly after a corner, so the steps stay short round it), and s_concave the
longest step for which meeting a concave corner cannot push the force past f_bound.

The concave bound. Let the probe press on wall 1 with force F1 (the rigid set point C F1 beyond
the ball, C the tip compliance, eq 77 as a matrix) and step s along the unit tangent t into a
corner of any angle whose second wall the ball already touches (the worst case). The ball wedges
in the corner; the set point ends C F1 + s t from it, so F = F1 + s K t (K = C^-1), and the ball
sliding out along one wall only lowers the spring energy. s_concave solves |F1 + s K t| = f_bound:
about sqrt(f_bound^2 - |F1|^2) / |K t|, longer where the step runs along the arm's softer
(radial) direction.

Anticipating corners. The improved algorithm plans every step for its 20 oz bound (about
0.6 mm at 7.5 N/mm from 9.5 oz): on parts nobody tuned for a concave corner can come at any
step. With a relaxed bound (`ImprovedConfig.f_bound_relaxed_n`), `CornerWatch` says where one
is likely, from the force direction's trend
(the turn of the normal is positive on convex stretches, tracing with the object on the left):
a concave trend over the last few steps (the summed turn, whose direction noise does not grow
with the window, below -concave_per_m per metre), a sudden turn (a corner just passed, more may
follow), the first steps after contact, a loss or a force spike. Elsewhere (straight and convex
stretches) the bound is computed for f_bound_relaxed (25 oz: a sharp concave corner met
unforeseen stays under the 27 oz watchdog and far from the 40 oz jam), about 0.85 mm.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np


def turn_rad(n_from, n_to) -> float:
    """Signed angle from unit xy direction n_from to n_to [rad], in (-pi, pi]."""
    return math.atan2(n_from[0] * n_to[1] - n_from[1] * n_to[0], n_from[0] * n_to[0] + n_from[1] * n_to[1])


def concave_bound_m(f_xy_n: np.ndarray, tangent_xy: np.ndarray, stiffness_xy: np.ndarray,
                   f_bound_n: float) -> float:
    """Longest step [m] along t after which a concave corner met at its start leaves |F| <= f_bound.

    Args:
        f_xy_n: Force on the current wall F1, shape (2,), [N] in the base frame.
        tangent_xy: Unit step direction t, shape (2,).
        stiffness_xy: Tip stiffness K = C^-1, shape (2, 2), [N/m] in the base frame.
        f_bound_n: Bound on |F| [N].

    Returns:
        The positive root s of |F1 + s K t| = f_bound [m]; 0 if |F1| is already at the bound.
    """
    kt = np.asarray(stiffness_xy, float) @ np.asarray(tangent_xy, float)
    f1 = np.asarray(f_xy_n, float)
    a, b, c = float(kt @ kt), float(f1 @ kt), float(f1 @ f1) - f_bound_n**2
    if c >= 0.0:
        return 0.0
    return (-b + math.sqrt(b * b - a * c)) / a


@dataclass
class AdaptiveStep:
    """The step-length policy and its state.

    Attributes:
        step_min_m, step_max_m: Limits of the step [m].
        turn_per_step_rad: Largest turn of the force direction wanted per step [rad].
        turn_noise_rad: Turn per step that sensor noise alone can cause; ignored [rad].
        growth: Largest ratio of one step to the previous one.
        decay: Per-step decay of the remembered turn rate (0..1; higher remembers longer).
        f_bound_n: Bound on the force after meeting a concave corner [N].
        step_m: The last step [m].
        kappa_per_m: Remembered turn rate of the force direction [rad/m].
    """

    step_min_m: float
    step_max_m: float
    turn_per_step_rad: float
    turn_noise_rad: float
    growth: float
    decay: float
    f_bound_n: float
    step_m: float = 0.0
    kappa_per_m: float = 0.0
    f_bound_relaxed_n: float | None = None
    corners: CornerWatch = field(default_factory=lambda: CornerWatch())

    def bound_n(self) -> float:
        """The force bound the next step is planned for [N]: f_bound_n where a concave corner
        is likely (or always, without f_bound_relaxed_n), else f_bound_relaxed_n."""
        if self.f_bound_relaxed_n is None or self.corners.likely():
            return self.f_bound_n
        return self.f_bound_relaxed_n

    def next_m(self, f_xy_n: np.ndarray, tangent_xy: np.ndarray, stiffness_xy: np.ndarray) -> float:
        """The next step length [m] (arguments as `concave_bound_m`)."""
        turn = self.turn_per_step_rad / self.kappa_per_m if self.kappa_per_m > 0 else self.step_max_m
        concave = concave_bound_m(f_xy_n, tangent_xy, stiffness_xy, self.bound_n())
        grown = self.growth * self.step_m if self.step_m > 0 else self.step_min_m
        s = max(self.step_min_m, min(turn, grown, concave, self.step_max_m))
        self.step_m = s
        return s

    def observe(self, turn_rad_: float, step_m: float) -> None:
        """Remember the turn of the force direction over the last step (beyond the noise)."""
        excess = max(abs(turn_rad_) - self.turn_noise_rad, 0.0)
        self.kappa_per_m = max(excess / step_m, self.decay * self.kappa_per_m)
        self.corners.observe(turn_rad_, step_m)

    def shrink(self) -> None:
        """Start again from the smallest step (after a contact loss or a force spike)."""
        self.step_m = self.step_min_m
        self.corners.alert()


@dataclass
class CornerWatch:
    """Whether a concave corner is likely within the next step (see module doc).

    Attributes:
        window: Steps whose turns are summed for the trend.
        concave_per_m: Concave turn rate that counts as a trend [rad/m] (25 rad/m: a path
            radius of 40 mm; the summed direction noise over a 4 mm window is about 12 rad/m).
        jump_rad: A single turn larger than this is a corner passing [rad].
        hold_steps: Steps a corner stays likely after a jump or an alert.
    """

    window: int = 5
    concave_per_m: float = 25.0
    jump_rad: float = math.radians(15.0)
    hold_steps: int = 4
    _turns: deque = field(default_factory=deque, repr=False)
    _hold: int = 0

    def __post_init__(self) -> None:
        self.alert()

    def observe(self, turn_rad_: float, step_m: float) -> None:
        """Feed the signed turn of the normal over a step of step_m [m] (+ convex)."""
        self._turns.append((turn_rad_, step_m))
        while len(self._turns) > self.window:
            self._turns.popleft()
        self._hold = max(self._hold - 1, 0)
        if abs(turn_rad_) > self.jump_rad:
            self._hold = self.hold_steps

    def alert(self) -> None:
        """Contact, loss or force spike: forget the trend, a corner is likely for a while."""
        self._turns.clear()
        self._hold = self.hold_steps

    def rate_per_m(self) -> float:
        """Signed turn rate of the normal over the window [rad/m] (+ convex); 0 without data."""
        travel = sum(s for _, s in self._turns)
        return sum(t for t, _ in self._turns) / travel if travel > 0 else 0.0

    def likely(self) -> bool:
        """A concave corner may come within the next step."""
        if self._hold > 0 or len(self._turns) < self.window:
            return True
        return self.rate_per_m() < -self.concave_per_m
