"""The `Workstation` protocol: what every workstation offers the code above it.

The MuJoCo simulator (`forcetrace.sim.Workstation`), the serial devices
(`forcetrace.hardware.hardware_workstation.HardwareWorkstation`), the wrappers that inject faults
(`forcetrace.sim.faults.FaultyWorkstation`), guard every set point
(`forcetrace.safety.guard.GuardedWorkstation`), and the tests' fake all conform to it, by
explicit attributes (no attribute forwarding). Code above this layer takes a `Workstation`
and never probes for attributes: the MuJoCo scene, where there is one, is ``scene``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry
from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor


class Scene(Protocol):
    """The simulated workstation's MuJoCo scene, for pictures, videos, the viewer and faults
    that move the table.

    Attributes:
        model: The mujoco.MjModel.
        data: The mujoco.MjData.
        table_origin_m: Force-table origin, (2,) [m] in the base frame.
    """

    @property
    def model(self) -> Any:
        """The mujoco.MjModel."""

    @property
    def data(self) -> Any:
        """The mujoco.MjData."""

    @property
    def table_origin_m(self) -> np.ndarray:
        """Force-table origin, (2,) [m] in the base frame."""


class Workstation(Protocol):
    """An open workstation: the devices a trace drives, and where the table and probe are.

    Attributes:
        arm: The position-controlled arm.
        sensor: The force table's sensor.
        clock: Workstation time.
        table_origin_m: Force-table origin, (2,) [m] in the base frame.
        probe_radius_m: Probe tip radius [m].
        nominal_geometry: The geometry the controller software uses (angles to units).
        scene: The MuJoCo scene if the workstation is simulated, else None.
    """

    @property
    def arm(self) -> Arm:
        """The position-controlled arm."""

    @property
    def sensor(self) -> ForceSensor:
        """The force table's sensor."""

    @property
    def clock(self) -> Clock:
        """Workstation time."""

    @property
    def table_origin_m(self) -> np.ndarray:
        """Force-table origin, (2,) [m] in the base frame."""

    @property
    def probe_radius_m(self) -> float:
        """Probe tip radius [m]."""

    @property
    def nominal_geometry(self) -> ArmGeometry:
        """The nominal geometry."""

    @property
    def scene(self) -> Scene | None:
        """The MuJoCo scene, or None off the simulator."""


@dataclass(frozen=True)
class Devices:
    """A `Workstation` made of given devices, without a scene: for code that holds an arm, a
    sensor and a clock (tests, the shims `runner.run_trace` and `improved.run.run_improved`).

    Attributes:
        arm, sensor, clock: The devices.
        probe_radius_m: Probe tip radius [m].
        nominal_geometry: The nominal geometry.
        table_origin_m: Force-table origin, (2,) [m] in the base frame.
        scene: Always None.
    """

    arm: Arm
    sensor: ForceSensor
    clock: Clock
    probe_radius_m: float
    nominal_geometry: ArmGeometry
    table_origin_m: np.ndarray = field(default_factory=lambda: np.zeros(2))
    scene: Scene | None = None
