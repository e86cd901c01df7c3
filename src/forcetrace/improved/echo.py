"""Joint readings without reading the joints when the move reply already says where they are.

The controller answers a move only when every joint has come to rest within half a count of its
set point ("will not accept a new set point until the position error is zero"), and its joint
read reports whole counts. After a move that came back done, the reading is therefore the set
point rounded to counts: reading the joints again costs a serial exchange (36 bytes at 960 bytes/s,
37.5 ms a point under `paper`) and says nothing new. `EchoArm` returns that echo instead, and
really reads when it matters: before any move has completed since a reset, when asked to verify
(on contact events and every `verify_every`-th reading), and for good once a verification found
the arm somewhere else than its set point (then the echo is not trusted again).
"""

from __future__ import annotations

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry
from forcetrace.hardware.interfaces import Arm


class EchoArm(Arm):
    """An Arm whose `reading` echoes the last completed set point (see module doc).

    Args:
        arm: The arm commands go to (a guarded arm: every set point still passes the envelope).
        geometry: The nominal geometry the controller converts with (counts per radian, zeros).
        verify_every: Really read every this many readings; 0 never (only when asked).
        tolerance_counts: Largest difference between a real reading and the echo, per joint,
            that still confirms it [counts].

    Attributes:
        reads: Real joint reads made.
        echoes: Readings answered from the set point.
        mismatches: Verifications that found the arm elsewhere.
    """

    def __init__(self, arm: Arm, geometry: ArmGeometry, *, verify_every: int = 25,
                 tolerance_counts: float = 1.0) -> None:
        self.inner, self.geometry = arm, geometry
        self.verify_every, self.tolerance_counts = verify_every, tolerance_counts
        self._echo: np.ndarray | None = None
        self._trusted = True
        self._since_verify = 0
        self.reads = self.echoes = self.mismatches = 0

    def move(self, q: np.ndarray) -> None:
        """Send q (5,) [rad]; when the reply says done, remember it rounded to counts."""
        self._echo = None
        self.inner.move(q)
        self._echo = self.geometry.from_controller(self.geometry.to_controller(np.asarray(q, float)))

    def joints(self) -> np.ndarray:
        """A real joint read, (5,) [rad]."""
        self.reads += 1
        return self.inner.joints()

    def reset(self) -> None:
        """Clear a lock-up; the arm is where it stalled, so the echo is forgotten."""
        self._echo = None
        self.inner.reset()

    def reading(self, *, verify: bool = False) -> np.ndarray:
        """The joint reading, (5,) [rad]: the echo of the last completed set point, or a real
        read (no echo yet, asked to verify, the verify_every-th reading, or the echo was once
        found wrong). A real read that differs from the echo by more than tolerance_counts on
        any joint counts a mismatch and stops trusting echoes."""
        self._since_verify += 1
        due = self.verify_every > 0 and self._since_verify >= self.verify_every
        if self._echo is None or not self._trusted or verify or due:
            q = self.joints()
            if self._echo is not None and self._trusted:
                self._since_verify = 0
                counts = self.geometry.to_controller(q) - self.geometry.to_controller(self._echo)
                if np.max(np.abs(counts)) > self.tolerance_counts:
                    self.mismatches += 1
                    self._trusted = False
            return q
        self.echoes += 1
        return self._echo.copy()

    def set_point(self) -> np.ndarray | None:
        """The last completed set point rounded to counts, (5,) [rad], or None (none since the
        last reset, or a move is under way or failed)."""
        return None if self._echo is None else self._echo.copy()

    @property
    def trusted(self) -> bool:
        """False once a verification found the arm away from its set point."""
        return self._trusted
