"""Long motions as short set points: the host-side stand-in for the trajectory generator the
controller lacks (paper, MOVE: "no guarantee as to the path robot will take").

The controller drives each joint as a step, independently, so a long move's tip path curves
(tens of mm on a 70 mm drop) and can sweep into the object or saturate the drives. Long moves
are therefore sent as joint-space steps of at most MAX_JOINT_STEP_RAD, or as points along a
straight Cartesian line at most LINE_STEP_M apart.
"""

from __future__ import annotations

import numpy as np

MAX_JOINT_STEP_RAD = float(np.radians(5.0))
"""Largest change of any joint in one set point of a long joint-space move [rad]."""

LINE_STEP_M = 0.005
"""Longest set-point spacing along a straight-line move [m] (strays < 1 mm sideways)."""


def joint_path(q_from: np.ndarray, q_to: np.ndarray, *,
               max_step_rad: float = MAX_JOINT_STEP_RAD) -> np.ndarray:
    """Equal joint-space steps from q_from to q_to (both (5,) [rad]), shape (k, 5), ending at q_to."""
    q_from, q_to = np.asarray(q_from, dtype=float), np.asarray(q_to, dtype=float)
    steps = max(1, int(np.ceil(np.max(np.abs(q_to - q_from)) / max_step_rad)))
    return q_from + np.outer(np.arange(1, steps + 1) / steps, q_to - q_from)


def line_path(p_from: np.ndarray, p_to: np.ndarray, *, max_step_m: float = LINE_STEP_M) -> np.ndarray:
    """Points on the straight line from p_from to p_to ((3,) [m]), shape (k, 3), ending at p_to."""
    p_from, p_to = np.asarray(p_from, dtype=float), np.asarray(p_to, dtype=float)
    steps = max(1, int(np.ceil(np.linalg.norm(p_to - p_from) / max_step_m)))
    return p_from + np.outer(np.arange(1, steps + 1) / steps, p_to - p_from)
