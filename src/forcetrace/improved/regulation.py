"""Force regulation smoother than thresholding (beyond the paper, section 4 "jagged lines").

The paper holds the force inside a band by separate moves along the force before each
right-angle move (eq 71, Figure 8); the force then wanders over the whole band from point to
point, and every correction costs a move. Here a normal correction toward the desired force is
blended into each tangential step: with the estimated compliance c_n along the normal,

    d_in = gain * (F_desired - |F|) * c_n  +  w * s

where s is the step length and w a running estimate of how fast the wall recedes from the
tangent per metre of step (contour curvature, and the friction tilt of the force, which turns
the right-angle move slightly away from the object). w is learnt from each step's force change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Press:
    """The normal correction of a step as a function of its length s [m]:
    d(s) = clip(offset_m + per_m * s + curvature_per_m / 2 * s^2, -max_m, max_m) [m] along the
    force (into the object).

    Attributes:
        offset_m: The part that corrects the force error [m].
        per_m: The wall-recession feed-forward per metre of step [m/m].
        max_m: Largest |d| [m].
        curvature_per_m: Convex curvature of the path ahead [1/m]: a step along the tangent of
            an arc of radius R leaves it by s^2 / 2R, which the set point follows.
    """

    offset_m: float = 0.0
    per_m: float = 0.0
    max_m: float = math.inf
    curvature_per_m: float = 0.0

    def at(self, step_m: float) -> float:
        """d(step_m) [m]."""
        d = self.offset_m + self.per_m * step_m + 0.5 * self.curvature_per_m * step_m**2
        return max(-self.max_m, min(self.max_m, d))


@dataclass
class NormalRegulator:
    """Proportional normal correction with a learnt wall-recession feed-forward.

    Attributes:
        f_desired_n: Desired contact force [N] (12.5 oz, the middle of the paper's band).
        gain: Proportional gain on the force error (1 = dead-beat with a perfect stiffness).
        smoothing: Weight of the newest observation in the recession estimate (0..1].
        max_correction_m: Largest normal correction in one step [m].
        recession: Current estimate w of wall recession per metre of step [m/m].
    """

    f_desired_n: float
    gain: float = 0.8
    smoothing: float = 0.5
    max_correction_m: float = 0.0004
    recession: float = 0.0

    def correction_m(self, f_mag_n: float, c_normal_m_per_n: float, step_m: float) -> float:
        """Displacement of the set point along the force (into the object) for the next step [m].

        Args:
            f_mag_n: Current |F_xy| [N].
            c_normal_m_per_n: Compliance along the force direction [m/N].
            step_m: Length of the coming tangential step [m].
        """
        return self.press(f_mag_n, c_normal_m_per_n).at(step_m)

    def press(self, f_mag_n: float, c_normal_m_per_n: float) -> Press:
        """The correction of the next step as a function of its length (arguments as
        `correction_m`): the step planner bounds the force with it."""
        return Press(self.gain * (self.f_desired_n - f_mag_n) * c_normal_m_per_n, self.recession,
                     self.max_correction_m)

    def observe(self, *, f_before_n: float, f_after_n: float, c_normal_m_per_n: float,
                commanded_in_m: float, step_m: float) -> None:
        """Learn the recession from one step: commanded penetration minus the observed one.

        Args:
            f_before_n, f_after_n: |F_xy| before and after the step [N].
            c_normal_m_per_n: Compliance along the force [m/N].
            commanded_in_m: The normal correction that was commanded [m].
            step_m: The tangential step length [m].
        """
        observed_in = (f_after_n - f_before_n) * c_normal_m_per_n
        w = (commanded_in_m - observed_in) / step_m
        self.recession += self.smoothing * (w - self.recession)

    def reset(self) -> None:
        """Forget the recession estimate (after a contact loss)."""
        self.recession = 0.0
