"""Where a trace starts and which way it approaches: from the operator, never from a truth.

The start is the probe centre's point at tracing height in [m] in the base frame: given by the
operator (`trace --start X,Y [--toward DX,DY]`, the shell's current position) or found by the
table search (`forcetrace.tracing.search`). The default direction is towards the force-table origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.errors import UsageError

MIN_DIRECTION = 1e-9
"""Shortest direction vector accepted (any unit) before it counts as no direction."""


@dataclass(frozen=True)
class Approach:
    """Where the approach starts and which way it goes.

    Attributes:
        start_xy_m: Start point of the probe centre, shape (2,), in [m] in the base frame.
        direction_xy: Unit approach direction, shape (2,), in the base frame.
        known_clear: True if the start is known to be clear of the part by more than one
            approach step (the table search's start, whole steps back from its contact); an
            operator's start may be on the part or touching it, so the trace's first approach
            step is a fine one (`forcetrace.tracing.loop.approach`).
    """

    start_xy_m: np.ndarray
    direction_xy: np.ndarray
    known_clear: bool = False


def approach_from(start_xy_m: ArrayLike, toward_xy: ArrayLike | None = None, *,
                  table_origin_m: ArrayLike) -> Approach:
    """The operator's approach: from start_xy_m along toward_xy (default: to the table origin).

    Args:
        start_xy_m: Start of the probe centre, (2,), [m] in the base frame.
        toward_xy: Approach direction, (2,), base frame, any length; None: towards the table
            origin.
        table_origin_m: Force-table origin, (2,) or (3,), [m] in the base frame.

    Raises:
        UsageError: a zero or non-finite direction (e.g. a start at the table origin).
    """
    start = np.asarray(start_xy_m, dtype=float).reshape(-1)[:2]
    if toward_xy is None:
        direction = np.asarray(table_origin_m, dtype=float).reshape(-1)[:2] - start
        what = "the start is at the table origin: give --toward DX,DY"
    else:
        direction = np.asarray(toward_xy, dtype=float).reshape(-1)[:2]
        what = "--toward must be a non-zero direction DX,DY"
    length = float(np.hypot(*direction)) if np.all(np.isfinite(direction)) else 0.0
    if not np.all(np.isfinite(start)) or length < MIN_DIRECTION:
        raise UsageError(f"no approach direction: {what}")
    return Approach(start_xy_m=start, direction_xy=direction / length)
