"""A recorded contour: what TRACE learns and RETRACE replays.

Each point holds the joint sensor angles (the truth the paper trusts: "the angular positions
stored are still correct"), the Cartesian point computed from them by *nominal* forward
kinematics (eqs 11-14, carries the parametric and compliance errors), the contact force and
the workstation time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np


class TraceStatus(StrEnum):
    """How a trace ended."""

    RUNNING = "running"  # still being recorded (or the process died while recording)
    COMPLETE = "complete"  # closed: re-entered the stopping circle (Figure 9)
    ABORTED = "aborted"  # stopped by the user (Ctrl-X) or a safe stop
    FAILED = "failed"  # could not go on (lost contact for good, jam, limit)


@dataclass(frozen=True)
class ContourPoint:
    """One recorded contact point.

    Attributes:
        q_rad: Joint sensor angles theta1..theta5, shape (5,), in [rad].
        p_base_m: Tip centre from nominal forward kinematics, shape (3,), in [m] in the base frame.
        f_base_n: Force of the probe on the object, shape (3,), in [N] in the base frame.
        t_s: Workstation time when the point was recorded [s].
    """

    q_rad: np.ndarray
    p_base_m: np.ndarray
    f_base_n: np.ndarray
    t_s: float


@dataclass
class Contour:
    """An ordered list of contact points and the status of the trace that made them."""

    points: list[ContourPoint] = field(default_factory=list)
    status: TraceStatus = TraceStatus.RUNNING

    def __len__(self) -> int:
        return len(self.points)

    def append(self, point: ContourPoint) -> None:
        """Add a point at the end."""
        self.points.append(point)

    @property
    def q_rad(self) -> np.ndarray:
        """Joint angles, shape (n, 5), in [rad]."""
        return _stack([p.q_rad for p in self.points], 5)

    @property
    def p_base_m(self) -> np.ndarray:
        """Tip centres, shape (n, 3), in [m] in the base frame."""
        return _stack([p.p_base_m for p in self.points], 3)

    @property
    def f_base_n(self) -> np.ndarray:
        """Contact forces, shape (n, 3), in [N] in the base frame."""
        return _stack([p.f_base_n for p in self.points], 3)

    @property
    def t_s(self) -> np.ndarray:
        """Workstation times, shape (n,), in [s]."""
        return np.array([p.t_s for p in self.points], dtype=float)

    def perimeter_m(self) -> float:
        """Length of the recorded polyline in the xy plane [m] (open, not closed)."""
        xy = self.p_base_m[:, :2]
        return float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1))) if len(xy) > 1 else 0.0


def _stack(rows: list[np.ndarray], width: int) -> np.ndarray:
    return np.array(rows, dtype=float).reshape(len(rows), width)
