"""`GuardedArm`: an `Arm` that checks every set point against the safety envelope first.

Everything that moves the arm for a trace (the tracer, its recoveries, the runner, the shell's
stepped moves) goes through one of these, so nothing bypasses the envelope. A refused set point
raises SafetyViolation and nothing is sent.
"""

from __future__ import annotations

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry, forward
from forcetrace.hardware.interfaces import Arm
from forcetrace.hardware.workstation import Workstation
from forcetrace.safety.envelope import DEFAULT_ENVELOPE, Envelope, check_set_point


class GuardedArm(Arm):
    """Checks each set point (joint limits, table clearance, workspace, step) before sending it.

    Args:
        arm: The arm that receives the accepted set points.
        envelope: The limits (default: `Envelope.for_probe` of a 3 mm ball on this arm).
        geometry: Nominal geometry (forward kinematics and joint limits).

    Attributes:
        sent: Set points sent, (k, 5) list of arrays [rad], when ``record`` is True (tests).
        refused: Number of set points refused.
    """

    def __init__(self, arm: Arm, envelope: Envelope | None = None, *,
                 geometry: ArmGeometry, record: bool = False) -> None:
        envelope = envelope or Envelope.for_probe(DEFAULT_ENVELOPE.probe_radius_m, geometry=geometry)
        self.inner, self.envelope, self.geometry = arm, envelope, geometry
        self.record = record
        self.sent: list[np.ndarray] = []
        self.refused = 0
        self._q_prev: np.ndarray | None = None

    def move(self, q: np.ndarray) -> None:
        """Check q (5,) [rad] from the previous set point, then send it.

        Raises:
            SafetyViolation: q leaves the envelope (nothing sent).
            ControllerLocked: from the inner arm.
        """
        q = np.asarray(q, dtype=float).reshape(-1)
        q_prev = self._q_prev if self._q_prev is not None else self.inner.joints()
        try:
            check_set_point(self.envelope, q, q_prev, geometry=self.geometry)
        except Exception:
            self.refused += 1
            raise
        self._q_prev = None  # unknown until the move returns: it may lock up half-way
        if self.record:
            self.sent.append(q.copy())
        self.inner.move(q)
        self._q_prev = q.copy()

    def check_path(self, q_path: np.ndarray) -> None:
        """Check set points (k, 5) [rad], in order from where the arm is, without sending any.

        Raises:
            SafetyViolation: the first set point of the path that leaves the envelope.
        """
        q_prev = self._q_prev if self._q_prev is not None else self.inner.joints()
        for q in np.atleast_2d(np.asarray(q_path, dtype=float)):
            check_set_point(self.envelope, q, q_prev, geometry=self.geometry)
            q_prev = q

    def joints(self) -> np.ndarray:
        """The inner arm's joint sensors, (5,) [rad]."""
        return self.inner.joints()

    def reset(self) -> None:
        """Clear the inner arm's lock-up; the next check starts from the joint reading."""
        self.inner.reset()
        self._q_prev = None

    def tip_m(self) -> np.ndarray | None:
        """Nominal tip of the last accepted set point, (3,) [m], or None."""
        return None if self._q_prev is None else forward(self._q_prev, self.geometry)


def find_guard(arm: Arm | None) -> GuardedArm | None:
    """The GuardedArm in `arm`'s chain of wrapped arms (``.inner``), or None."""
    link: object = arm
    while link is not None:
        if isinstance(link, GuardedArm):
            return link
        link = getattr(link, "inner", None)  # wrappers name the arm they wrap ``inner``
    return None


def guarded(arm: Arm, envelope: Envelope, *, geometry: ArmGeometry) -> Arm:
    """`arm` behind a GuardedArm, unless it (or the arm it wraps) already is one."""
    return arm if find_guard(arm) is not None else GuardedArm(arm, envelope, geometry=geometry)


def check_path(arm: Arm, q_path: np.ndarray) -> None:
    """Check a whole path (k, 5) [rad] against `arm`'s guard before the first set point is sent
    (nothing to check if the arm is not guarded). Raises SafetyViolation."""
    guard = find_guard(arm)
    if guard is not None:
        guard.check_path(q_path)


class GuardedWorkstation:
    """A `Workstation` whose ``arm`` is guarded; everything else is the original's.

    Args:
        ws: The workstation.
        envelope: The limits (default: for ws's probe radius).
    """

    def __init__(self, ws: Workstation, envelope: Envelope | None = None) -> None:
        self.inner = ws
        envelope = envelope or Envelope.for_probe(ws.probe_radius_m, geometry=ws.nominal_geometry)
        self.arm: Arm = guarded(ws.arm, envelope, geometry=ws.nominal_geometry)
        self.sensor, self.clock = ws.sensor, ws.clock
        self.table_origin_m, self.probe_radius_m = ws.table_origin_m, ws.probe_radius_m
        self.nominal_geometry, self.scene = ws.nominal_geometry, ws.scene
