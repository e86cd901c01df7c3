"""The interfaces between the tracing logic and a workstation (simulated, emulated or real).

The tracer sees only these. Angles are the paper's equation angles in [rad] as the *nominal*
geometry maps them to controller units (see `forcetrace.arm.kinematics.ArmGeometry`); a real or
simulated arm whose true geometry differs from the nominal one shows that as parametric error.

Force frame: a `ForceSensor` reports the load the probe applies to the force table (the force on
the object, pointing into it), in the *sensor* frame. ``R_base_sensor`` rotates sensor-frame
vectors into the base frame. The workstation's default mounting has the sensor's x along base y,
its y along base x and its z down (mounted under the table): in that frame the paper's eqs 72-73
as printed are exactly the right-angle move (see `forcetrace.tracing.paper`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ForceReading:
    """One force/torque sample.

    Attributes:
        wrench: Fx, Fy, Fz [N] and Tx, Ty, Tz [N m], shape (6,), in the sensor frame, bias removed.
        counts: The raw counts the force controller sent, shape (6,), bias removed: int16 for
            the serial force controller and the simulator, int32 for a Net F/T.
        t_s: Workstation time of the sample [s].
    """

    wrench: np.ndarray
    counts: np.ndarray
    t_s: float

    @property
    def force(self) -> np.ndarray:
        """Fx, Fy, Fz, shape (3,), in [N] in the sensor frame."""
        return self.wrench[:3]


class Clock(ABC):
    """Workstation time: serial latency, motion time and sensor read time add up here."""

    @abstractmethod
    def now(self) -> float:
        """Workstation seconds elapsed since the workstation was opened [s]."""


class Arm(ABC):
    """A position-controlled arm behind a 'dumb slave' controller (paper, section 1)."""

    @abstractmethod
    def move(self, q: np.ndarray) -> None:
        """Send joint set points and block until the motion has come to zero velocity.

        Args:
            q: Set points theta1..theta5, shape (5,), in [rad] (equation angles).

        Raises:
            ControllerLocked: the actuators saturated (jam) and the controller locked up, now or
                earlier and not reset since.
        """

    @abstractmethod
    def joints(self) -> np.ndarray:
        """Read the joint sensors (motor side): theta1..theta5, shape (5,), in [rad].

        Raises:
            ControllerLocked: the controller is locked up.
        """

    @abstractmethod
    def reset(self) -> None:
        """Clear a lock-up; the arm stays where it stalled and accepts commands again."""


class ForceSensor(ABC):
    """The force table's 6-axis force/torque sensor and its controller."""

    R_base_sensor: np.ndarray = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    """Rotation from sensor frame to base frame, shape (3, 3) (default mounting, see module doc)."""

    resyncs: int = 0
    """Times the link to the force controller resynchronised after garbage or a bad checksum
    (0 for a sensor without such a link)."""

    missing_frames: int = 0
    """Frames asked for again because none came (0 for a sensor without such a link)."""

    @abstractmethod
    def initialise(self) -> None:
        """Initialise the force controller (the paper's "OP", "FT") so it starts sending data."""

    def reinitialise(self) -> None:
        """Initialise the force controller again mid-trace (a sensor that repeats itself),
        keeping the bias: readings stay relative to the load `bias` sampled, since the probe may
        be pressing on the part now and the table cannot be biased again. The default is
        `initialise`, for a sensor whose initialising leaves its bias alone (the simulator's, the
        Net F/T's); a driver whose controller forgets its bias (the serial one) overrides it.

        Raises:
            What `initialise` raises.
        """
        self.initialise()

    @abstractmethod
    def bias(self) -> None:
        """Sample the current load (the table's weight) and subtract it from later readings.

        Raises:
            SensorNotInitialised: called before `initialise`.
        """

    def clear_bias(self) -> None:
        """Forget the bias: later readings include the table's weight again, as after the force
        controller was re-initialised (the emulator's ``FT``). Optional.

        Raises:
            NotImplementedError: this sensor cannot (the default).
        """
        raise NotImplementedError(f"{type(self).__name__} cannot clear its bias")

    @abstractmethod
    def read(self) -> ForceReading:
        """One sample of the load on the table, bias removed.

        Raises:
            SensorNotInitialised: called before `initialise`.
        """
