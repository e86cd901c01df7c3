"""The paper's stopping rule (Figure 9): the contour is closed when a recorded point re-enters
the circle round the first one, after some point has left it."""

from __future__ import annotations

import numpy as np


class StoppingCircle:
    """Figure 9's circle of radius_m [m] round the first recorded point.

    Attributes:
        radius_m: Radius of the circle [m].
        first_xy: The first recorded point, (2,) [m] in the base frame, or None before it.
        has_left: Whether a point has been outside the circle.
    """

    def __init__(self, radius_m: float) -> None:
        self.radius_m = radius_m
        self.first_xy: np.ndarray | None = None
        self.has_left = False

    def closes(self, p_xy: np.ndarray) -> bool:
        """Feed the next recorded point (2,) [m]; True when the contour is closed."""
        if self.first_xy is None:
            self.first_xy = np.asarray(p_xy, dtype=float)
            return False
        inside = float(np.linalg.norm(p_xy - self.first_xy)) <= self.radius_m
        self.has_left = self.has_left or not inside
        return self.has_left and inside
