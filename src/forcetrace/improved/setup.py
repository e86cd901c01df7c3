"""The setup moves of the improved tracer: as long as the envelope allows where nothing is near.

The baseline goes to SAFE in 5 deg joint steps and over and down in 5 mm line steps (paper,
Figure 7), about 0.45 s a set point although the motion time grows little with the step
(`benchmarks/sim.py`: 0.24 s for 5 mm, 0.49 s for 35 mm). Here:
  * to SAFE and over to above the start, where the ball is high above the table and any part,
    the set points are as far apart as the envelope's step limit allows (less a margin): the
    fewest equal joint-space steps whose nominal tip chords are all <= max_tip_step_m;
  * down beside the part the baseline's 5 mm line steps are kept: the tip of a step-input move
    strays from the line (2 mm on 5 mm steps, 4-7 mm on 10-20 mm steps, measured on the
    simulator), and the start is only 8 mm clear of the part, whose height is not known.
"""

from __future__ import annotations

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry, forward

MAX_TIP_STEP_M = 0.036
"""Longest nominal tip chord of one setup set point [m]: the envelope's 40 mm less a margin."""


def long_joint_path(q_from: np.ndarray, q_to: np.ndarray, geometry: ArmGeometry, *,
                    max_tip_step_m: float = MAX_TIP_STEP_M, max_steps: int = 400) -> np.ndarray:
    """The fewest equal joint-space steps from q_from to q_to whose tip chords are short enough.

    Args:
        q_from, q_to: Joint angles, (5,) [rad].
        geometry: Nominal geometry (the envelope measures chords with it).
        max_tip_step_m: Longest tip chord of one step [m].
        max_steps: Give up refining beyond this many steps (then returns max_steps steps).

    Returns:
        Set points, shape (k, 5), ending at q_to.
    """
    q_from, q_to = np.asarray(q_from, float), np.asarray(q_to, float)
    for n in range(1, max_steps + 1):
        q = q_from + np.outer(np.arange(0, n + 1) / n, q_to - q_from)
        if np.max(np.linalg.norm(np.diff(forward(q, geometry), axis=0), axis=1)) <= max_tip_step_m:
            return q[1:]
    return q[1:]


def long_line_path(p_from: np.ndarray, p_to: np.ndarray, *,
                   max_tip_step_m: float = MAX_TIP_STEP_M) -> np.ndarray:
    """Equal steps along the line p_from -> p_to ((3,) [m]), each at most max_tip_step_m long:
    the points, shape (k, 3) [m], ending at p_to."""
    p_from, p_to = np.asarray(p_from, float), np.asarray(p_to, float)
    n = max(1, int(np.ceil(np.linalg.norm(p_to - p_from) / max_tip_step_m)))
    return p_from + np.outer(np.arange(1, n + 1) / n, p_to - p_from)
