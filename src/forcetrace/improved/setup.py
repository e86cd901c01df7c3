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
    """Set points along the straight joint-space path from q_from to q_to whose nominal tip
    chords are each as long as max_tip_step_m allows (the last one shorter): few set points
    where the tip moves slowly at the path's start (equal joint steps there would move it a few
    millimetres each, 11 set points from the software zero to SAFE against 7).

    Args:
        q_from, q_to: Joint angles, (5,) [rad].
        geometry: Nominal geometry (the envelope measures chords with it).
        max_tip_step_m: Longest tip chord of one step [m].
        max_steps: Most set points (then the path ends at q_to with a longer last chord).

    Returns:
        Set points, shape (k, 5), ending at q_to.
    """
    q_from, q_to = np.asarray(q_from, float), np.asarray(q_to, float)

    def tip(u: float) -> np.ndarray:
        return forward(q_from + u * (q_to - q_from), geometry)

    points: list[np.ndarray] = []
    u = 0.0
    while u < 1.0 and len(points) < max_steps - 1:
        here = tip(u)
        if np.linalg.norm(tip(1.0) - here) <= max_tip_step_m:
            break
        lo, hi = u, 1.0  # the farthest u' whose chord from u fits (chords grow with u' here)
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if np.linalg.norm(tip(mid) - here) <= max_tip_step_m else (lo, mid)
        if lo <= u:
            break
        u = lo
        points.append(q_from + u * (q_to - q_from))
    points.append(q_to)
    return np.array(points)


def long_line_path(p_from: np.ndarray, p_to: np.ndarray, *,
                   max_tip_step_m: float = MAX_TIP_STEP_M) -> np.ndarray:
    """Equal steps along the line p_from -> p_to ((3,) [m]), each at most max_tip_step_m long:
    the points, shape (k, 3) [m], ending at p_to."""
    p_from, p_to = np.asarray(p_from, float), np.asarray(p_to, float)
    n = max(1, int(np.ceil(np.linalg.norm(p_to - p_from) / max_tip_step_m)))
    return p_from + np.outer(np.arange(1, n + 1) / n, p_to - p_from)
