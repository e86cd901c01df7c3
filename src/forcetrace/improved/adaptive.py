"""Adaptive step length (beyond the paper): as long as a concave corner allows, shorter round convex turns.

The paper's dr is fixed (eqs 72-73). Here the next step is

    s = clip(min(turn_per_step / kappa, s_concave, s_ramp), s_min, s_max)

with kappa the convex turn rate of the force direction per metre of travel beyond what sensor
noise explains (it decays slowly after a corner, so the steps stay short round it), s_concave the
longest step for which meeting a concave corner cannot push the force past f_bound, and s_ramp
a limit that grows by `growth` a step from s_min after a contact loss (none otherwise).

The concave bound. Let the probe press on wall 1 with force F1 (the rigid set point C F1 beyond
the ball, C the tip compliance, eq 77 as a matrix) and step s along the unit tangent t, with the
normal correction d(s) (`regulation.Press`) along the normal n blended in, into a corner of any
angle whose second wall the ball already touches (the worst case). The ball wedges in the
corner; the set point ends C F1 + s t + d(s) n from it, so F = F1 + K (s t + d(s) n) (K = C^-1),
and the ball sliding out along one wall only lowers the spring energy. s_concave solves
|F1 + K (s t + d(s) n)| = f_bound_xy: about sqrt(f_bound^2 - |F1|^2) / |K t| for d = 0, longer
where the step runs along the arm's softer (radial) direction and where the correction backs
off. Over any concave turn phi the force on the second wall is at most this: sliding along it,
F1 cos(phi) + s k sin(phi) <= sqrt(F1^2 + (s k)^2), so no corner angle does worse than the wedge.

The bound is on the horizontal force; the peak that matters is |F| in three dimensions. Wedged
between two walls the ball is held by both: the sum of the two normal forces exceeds |F_xy|,
and their friction (the arm's drives wind up vertically under a horizontal load) adds a
vertical force up to about 0.2-0.25 |F_xy| (measured on gears and crosses, paper profile). The
horizontal bound is therefore f_bound / sqrt(1 + r^2), r the largest |F_z| / |F_xy| seen at
loaded readings (at least `vertical_ratio`, the prior).

No limit on how fast the step grows after a concave corner: the bound holds whatever the step
before it was, and a concave corner's jump of the force direction is no curvature to slow down
for (the path beyond it is the second wall, straight). Only convex turns shorten the step: round
a convex corner the ball's centre follows a 3 mm arc and too long a step loses contact.

The stiffness. The bound needs the stiffness a wedged ball meets, the incremental one with
the ball held by two walls. The calibration identifies the compliance that maps force to
deflection while sliding (the secant the compensation needs); on the re-identified paper profile
(radial compliance 2.3 times the tangential, backlash) that came out up to 20 % softer than a
wedged ball pushes back: a step planned for 19.4 oz met a corner at 22.7 oz. The identified
stiffness is therefore multiplied by `stiffness_factor`: a prior (1.15, with the calibration's
own probe moves used where they found the arm stiffer; the worst seen was 1.22), raised whenever a step's force change exceeds what the identified stiffness predicts for
its whole displacement (`observe_stiffness`), so an arm stiffer than identified is learnt at its
first corner.

Anticipating corners. With a relaxed bound (`ImprovedConfig.f_bound_relaxed_n`), `CornerWatch`
says where one is likely, from the force direction's trend
(the turn of the normal is positive on convex stretches, tracing with the object on the left):
a concave trend over the last few steps (the summed turn, whose direction noise does not grow
with the window, below -concave_per_m per metre), a sudden turn (a corner just passed, more may
follow), the first steps after contact, a loss or a force spike. Elsewhere (straight and convex
stretches) the bound is computed for f_bound_relaxed. A concave corner met unforeseen can then
exceed f_bound (on gears, stars, webs and brackets it reached 21.5-23.6 oz with 25 oz relaxed):
the default plans every step for f_bound.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from forcetrace.improved.regulation import Press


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


def wedge_force_n(f_xy_n: np.ndarray, displacement_xy_m: np.ndarray, stiffness_xy: np.ndarray) -> float:
    """|F| [N] of a probe wedged where it was when its set point moves by displacement_xy_m
    ((2,) [m]) from force f_xy_n ((2,) [N]) on tip stiffness stiffness_xy ((2, 2) [N/m])."""
    return float(np.linalg.norm(np.asarray(f_xy_n, float) + np.asarray(stiffness_xy, float) @ displacement_xy_m))


def concave_step_m(f_xy_n: np.ndarray, tangent_xy: np.ndarray, normal_xy: np.ndarray,
                   stiffness_xy: np.ndarray, f_bound_n: float, press: Press = Press()) -> float:
    """Longest step [m] along t, with the press's normal correction, after which a concave
    corner met at its start leaves |F_xy| <= f_bound (module doc).

    Args:
        f_xy_n: Force on the current wall F1, shape (2,), [N] in the base frame.
        tangent_xy: Unit step direction t, shape (2,).
        normal_xy: Unit direction the correction presses along n, shape (2,).
        stiffness_xy: Tip stiffness K, shape (2, 2), [N/m] in the base frame.
        f_bound_n: Bound on |F_xy| [N].
        press: The normal correction d(s) of a step of length s.

    Returns:
        The largest s with |F1 + K (s t + d(s) n)| <= f_bound [m]; 0 if even s = 0 exceeds it.
    """
    t, n = np.asarray(tangent_xy, float), np.asarray(normal_xy, float)
    k = np.asarray(stiffness_xy, float)
    f1 = np.asarray(f_xy_n, float)
    s = concave_bound_m(f1 + press.offset_m * (k @ n), t + press.per_m * n, k, f_bound_n)
    if wedge_force_n(f1, s * t + press.at(s) * n, k) <= f_bound_n * (1.0 + 1e-9):
        return s
    lo, hi = 0.0, s  # the correction is clipped: find the root of the clipped wedge force
    if wedge_force_n(f1, press.at(0.0) * n, k) > f_bound_n:
        return 0.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if wedge_force_n(f1, mid * t + press.at(mid) * n, k) <= f_bound_n else (lo, mid)
    return lo


def convex_step_m(f_mag_n: float, f_keep_n: float, k_normal_n_per_m: float, radius_m: float,
                  press: Press = Press()) -> float:
    """Longest step [m] after which a convex corner met at its start leaves |F| >= f_keep.

    The ball's centre rounds a convex vertex on an arc of radius radius_m (the probe's radius
    less its compression: the tightest arc it can follow); a step s along the tangent leaves
    that arc by about s^2 / (2 radius), which the press's curvature term (the curvature seen so
    far) partly follows. The force then changes by k_n (d(s) - s^2 / (2 radius)).

    Args:
        f_mag_n: |F| now [N].
        f_keep_n: The least force the step may leave [N].
        k_normal_n_per_m: Stiffness along the normal [N/m].
        radius_m: The arc's radius [m].
        press: The step's normal correction.

    Returns:
        The step [m] (inf if no step length can lose the force: the press follows the arc).
    """
    a = 0.5 * (1.0 / radius_m - press.curvature_per_m)
    c = press.offset_m + (f_mag_n - f_keep_n) / k_normal_n_per_m
    if c <= 0.0:
        return 0.0
    if a <= 0.0:
        return math.inf
    b = press.per_m
    return (b + math.sqrt(b * b + 4.0 * a * c)) / (2.0 * a)


@dataclass
class AdaptiveStep:
    """The step-length policy and its state.

    Attributes:
        step_min_m, step_max_m: Limits of the step [m].
        turn_per_step_rad: Largest convex turn of the force direction wanted per step [rad].
        turn_noise_rad: Turn per step that sensor noise alone can cause; ignored [rad].
        growth: Ratio by which the limit after a contact loss grows each step.
        decay: Per-step decay of the remembered turn rate (0..1; higher remembers longer).
        f_bound_n: Bound on |F| (3-D) after meeting a concave corner [N].
        vertical_ratio: Prior of |F_z| / |F_xy| at a corner (module doc); raised by what
            `observe_force` sees.
        step_m: The last step [m].
        concave_m: The last concave bound [m] (below step_min_m: no step is safe from here).
        kappa_per_m: Remembered convex turn rate of the force direction [rad/m].
        ramp_m: The limit after a contact loss [m], None once it passed step_max_m.
        stiffness_factor: What the identified stiffness is multiplied by for the bound
            (module doc, "The stiffness"); raised by `observe_stiffness`.
        force_noise_n: Allowance for the sensor noise in a step's force change [N].
    """

    step_min_m: float
    step_max_m: float
    turn_per_step_rad: float
    turn_noise_rad: float
    growth: float
    decay: float
    f_bound_n: float
    f_bound_relaxed_n: float | None = None
    vertical_ratio: float = 0.25
    loaded_n: float = 0.0
    step_m: float = 0.0
    concave_m: float = math.inf
    kappa_per_m: float = 0.0
    ramp_m: float | None = None
    stiffness_factor: float = 1.0
    force_noise_n: float = 0.1
    corners: CornerWatch = field(default_factory=lambda: CornerWatch())

    def bound_n(self) -> float:
        """The bound on |F| (3-D) the next step is planned for [N]: f_bound_n where a concave
        corner is likely (or always, without f_bound_relaxed_n), else f_bound_relaxed_n."""
        if self.f_bound_relaxed_n is None or self.corners.likely():
            return self.f_bound_n
        return self.f_bound_relaxed_n

    def bound_xy_n(self) -> float:
        """The bound on |F_xy| that keeps |F| (3-D) within bound_n [N] (module doc)."""
        return self.bound_n() / math.hypot(1.0, self.vertical_ratio)

    def next_m(self, f_xy_n: np.ndarray, tangent_xy: np.ndarray, stiffness_xy: np.ndarray, *,
               press: Press = Press(), normal_xy: np.ndarray | None = None,
               convex_m: float = math.inf) -> float:
        """The next step length [m] (arguments as `concave_step_m`; the normal defaults to
        F's direction; convex_m a limit for convex corners, `convex_step_m`)."""
        f = np.asarray(f_xy_n, float)
        n = f / float(np.hypot(f[0], f[1])) if normal_xy is None else np.asarray(normal_xy, float)
        turn = self.turn_per_step_rad / self.kappa_per_m if self.kappa_per_m > 0 else self.step_max_m
        self.concave_m = concave_step_m(f, tangent_xy, n, stiffness_xy, self.bound_xy_n(), press)
        ramp = self.ramp_m if self.ramp_m is not None else self.step_max_m
        s = max(self.step_min_m, min(turn, ramp, self.concave_m, convex_m, self.step_max_m))
        if self.ramp_m is not None:
            self.ramp_m = None if self.ramp_m * self.growth >= self.step_max_m else self.ramp_m * self.growth
        self.step_m = s
        return s

    def observe(self, turn_rad_: float, step_m: float) -> None:
        """Remember the convex turn of the force direction over the last step (beyond the
        noise); a concave turn is left to the concave bound."""
        excess = max(turn_rad_ - self.turn_noise_rad, 0.0)
        self.kappa_per_m = max(excess / step_m, self.decay * self.kappa_per_m)
        self.corners.observe(turn_rad_, step_m)

    def observe_force(self, f_base_n: np.ndarray) -> None:
        """Raise vertical_ratio to |F_z| / |F_xy| of a reading (3,) [N] loaded above loaded_n."""
        f_xy = float(np.hypot(f_base_n[0], f_base_n[1]))
        if self.loaded_n > 0 and f_xy > self.loaded_n:
            self.vertical_ratio = max(self.vertical_ratio, abs(float(f_base_n[2])) / f_xy)

    def observe_stiffness(self, df_xy_n: np.ndarray, planned_df_xy_n: np.ndarray) -> None:
        """Raise stiffness_factor to what a step showed: its force change df ((2,) [N]) against
        the change K * displacement the identified stiffness predicts for a probe that did not
        slide ((2,) [N]). A sliding probe shows less than K * displacement, a wedged one all of
        it: the ratio is a lower bound of the stiffness's error along the step.

        Not while the step grows back after a contact loss (``ramp_m`` set): out of contact the
        gears' play is free and the viscous play is still being taken up over the first steps,
        which adds a force change no stiffness explains (a first step after a regain read
        1.23-1.43 times K * displacement, and the raised factor shortened every later step: a
        star took 0.52 of the paper's time, part_families seed 4242)."""
        if self.ramp_m is not None:
            return
        planned = float(np.linalg.norm(planned_df_xy_n))
        if planned > 10.0 * self.force_noise_n:
            seen = (float(np.linalg.norm(df_xy_n)) - self.force_noise_n) / planned
            self.stiffness_factor = max(self.stiffness_factor, seen)

    def shrink(self) -> None:
        """Start again from the smallest step, growing by `growth` a step (after a contact loss)."""
        self.step_m = self.ramp_m = self.step_min_m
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
