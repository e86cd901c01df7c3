"""Long joint moves broken into short set points: the host-side stand-in for the trajectory
generator the controller lacks (paper, MOVE: "no guarantee as to the path").

The controller drives each joint as a step; a long step saturates the drives and can sweep the
tip into the table or jam the arm. `SteppedArm` sends any move whose largest joint change
exceeds `max_step_rad` as a straight line in joint space of equal short steps. Tracing moves
(fractions of a millimetre) pass through unchanged.
"""

from __future__ import annotations

import numpy as np

from forcetrace.hardware.interfaces import Arm
from forcetrace.motion import MAX_JOINT_STEP_RAD as MAX_STEP_RAD
from forcetrace.motion import joint_path
from forcetrace.workstation import Workstation


class SteppedArm(Arm):
    """An `Arm` that subdivides long moves of another arm.

    Args:
        arm: The arm that receives the set points.
        max_step_rad: Largest change of any joint per set point [rad].
    """

    def __init__(self, arm: Arm, *, max_step_rad: float = MAX_STEP_RAD) -> None:
        self.inner, self.max_step_rad = arm, float(max_step_rad)

    def move(self, q: np.ndarray) -> None:
        """Move to q (5,) [rad] through equal joint-space steps of at most max_step_rad."""
        for q_step in joint_path(self.inner.joints(), q, max_step_rad=self.max_step_rad):
            self.inner.move(q_step)

    def joints(self) -> np.ndarray:
        """The inner arm's joint sensors, (5,) [rad]."""
        return self.inner.joints()

    def reset(self) -> None:
        """Clear the inner arm's lock-up."""
        self.inner.reset()


class SteppedWorkstation:
    """A `Workstation` seen through a `SteppedArm`; everything else is the original's.

    Args:
        ws: The workstation.
        max_step_rad: Largest change of any joint per set point [rad].
    """

    def __init__(self, ws: Workstation, *, max_step_rad: float = MAX_STEP_RAD) -> None:
        self.inner = ws
        self.arm: Arm = SteppedArm(ws.arm, max_step_rad=max_step_rad)
        self.sensor, self.clock = ws.sensor, ws.clock
        self.table_origin_m, self.probe_radius_m = ws.table_origin_m, ws.probe_radius_m
        self.nominal_geometry, self.scene = ws.nominal_geometry, ws.scene
