"""The simulated workstation: arm, controller, force table and sensor in MuJoCo, as one object.

Example:
    >>> from forcetrace.shapes import load_shape
    >>> with Workstation.from_profile("paper", shape=load_shape("square"), seed=3) as ws:
    ...     ws.sensor.initialise(); ws.sensor.bias()
    ...     ws.arm.move(q_rad)
    ...     reading = ws.sensor.read()
"""

from __future__ import annotations

from typing import TypeVar

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from forcetrace.errors import UsageError

from forcetrace.arm.kinematics import ArmGeometry
from forcetrace.arms import ArmDescription, default_arm
from forcetrace.shapes import Shape
from forcetrace.sim.clock import SimClock
from forcetrace.sim.controller import SimArm
from forcetrace.sim.parametric import true_transmission
from forcetrace.sim.plant import Plant
from forcetrace.sim.profile import Profile
from forcetrace.sim.sensor import SimForceSensor
from forcetrace.sim.spec import workstation_spec

DEFAULT_TABLE_ORIGIN_M = (0.30, 0.0)
"""Force table origin in the base frame [m]: in front of the arm, centre of the tracing workspace."""


class Workstation:
    """The MuJoCo workstation behind the Arm, ForceSensor and Clock interfaces.

    Build it with `from_profile` and use it as a context manager: the model is compiled on
    enter. The arm starts at rest at the software zero (all equation angles 0 as the nominal
    geometry maps them), the sensor uninitialised.
    """

    def __init__(self, profile: Profile, *, shape: Shape | None, seed: int, nominal: ArmGeometry,
                 table_origin_m: ArrayLike) -> None:
        self.profile = profile
        self.shape = shape
        self.seed = int(seed)
        self.nominal_geometry = nominal
        self.transmission = true_transmission(nominal, profile, self.seed)
        self.true_geometry = self.transmission.geometry
        self.table_origin_m = np.asarray(table_origin_m, dtype=float).reshape(2)
        self.table_top_z_m = 0.0
        self.probe_radius_m = profile.probe_radius_m
        self._plant: Plant | None = None
        self._arm: SimArm | None = None
        self._sensor: SimForceSensor | None = None
        self._clock: SimClock | None = None

    @classmethod
    def from_profile(cls, profile: str | Profile = "ideal", *, shape: Shape | None, seed: int = 0,
                     probe: str | None = None, arm: ArmDescription | None = None,
                     table_origin_m: ArrayLike = DEFAULT_TABLE_ORIGIN_M) -> Workstation:
        """A workstation with a named (or given) profile; nothing is built until entered.

        Args:
            profile: A name from PROFILE_NAMES or a Profile.
            shape: The object on the force table (outline in the table frame); None for an
                empty table.
            seed: Seeds the parametric errors and the sensor noise.
            probe: "compliant" or "stiff"; None keeps the profile's.
            arm: The arm (`forcetrace.arms`): its geometry is the nominal one the controller
                software uses, the simulated arm differs from it by the profile's errors; None:
                the registry's default arm (`forcetrace.arms.default_arm`).
            table_origin_m: Table frame origin in the base frame, (2,), in [m].

        Raises:
            UsageError: unknown profile or probe name.
        """
        if isinstance(profile, str):
            profile = Profile.named(profile)
        nominal = (arm if arm is not None else default_arm()).geometry
        return cls(profile.with_probe(probe), shape=shape, seed=seed, nominal=nominal,
                   table_origin_m=table_origin_m)

    def spec(self) -> mujoco.MjSpec:
        """A fresh `mujoco.MjSpec` of this workstation (true geometry, the shape on the table)."""
        if self.shape is None:  # an empty force table (e.g. to replay an imported contour)
            return workstation_spec(self.profile, self.true_geometry, [], height_m=0.0,
                                    table_origin_m=self.table_origin_m, object_mass_kg=0.0,
                                    name=f"forcetrace-{self.profile.name}-empty-table")
        mass = self.shape.outline.area * self.shape.height_m * self.profile.object_density_kg_m3
        return workstation_spec(self.profile, self.true_geometry, self.shape.convex_pieces(),
                                height_m=self.shape.height_m, table_origin_m=self.table_origin_m,
                                object_mass_kg=mass,
                                name=f"forcetrace-{self.profile.name}-{self.shape.name}")

    def mjcf(self) -> str:
        """The MJCF document of this workstation: `spec` as MuJoCo writes it (reloads bit for bit)."""
        return self.spec().to_xml()

    def __enter__(self) -> Workstation:
        plant = self._plant = Plant.from_spec(self.spec())
        zero_units = self.nominal_geometry.to_controller(np.zeros(5))
        plant.set_motor_rad(self.transmission.output_rad(zero_units))
        clock = self._clock = SimClock()
        self._arm = SimArm(plant, self.profile, nominal=self.nominal_geometry,
                           true=self.transmission, clock=clock)
        rng = np.random.default_rng([self.seed, 0x4654])  # the sensor's own stream ("FT")
        self._sensor = SimForceSensor(plant.table_load, self.profile, rng, clock)
        return self

    def __exit__(self, *exc: object) -> None:
        self._plant = self._arm = self._sensor = None

    @property
    def plant(self) -> Plant:
        """The MuJoCo plant (model, data, tip and table readings)."""
        return self._built()

    @property
    def arm(self) -> SimArm:
        """The simulated arm behind its controller."""
        self._built()
        return _opened(self._arm)

    @property
    def sensor(self) -> SimForceSensor:
        """The simulated force table's sensor."""
        self._built()
        return _opened(self._sensor)

    @property
    def clock(self) -> SimClock:
        """Simulated workstation time (exists once the workstation was opened)."""
        return _opened(self._clock)

    @property
    def scene(self) -> Workstation:
        """The MuJoCo scene (`forcetrace.hardware.workstation.Scene`): this workstation."""
        return self

    @property
    def model(self) -> mujoco.MjModel:
        """The mujoco.MjModel (for rendering and inspection)."""
        return self._built().model

    @property
    def data(self) -> mujoco.MjData:
        """The mujoco.MjData (for rendering and inspection)."""
        return self._built().data

    @property
    def jams(self) -> int:
        """Number of controller lock-ups so far."""
        return self.arm.jams

    @property
    def move_count(self) -> int:
        """Number of move commands the controller accepted so far."""
        return self.arm.move_count

    def tip_true_base_m(self) -> np.ndarray:
        """True probe-ball centre, shape (3,), in [m] in the base frame (for tests and metrics)."""
        return self._built().tip_m()

    def _built(self) -> Plant:
        return _opened(self._plant)


T = TypeVar("T")


def _opened(part: T | None) -> T:
    """A part of the workstation that exists once it is open.

    Raises:
        UsageError: the workstation is not open.
    """
    if part is None:
        raise UsageError("the workstation is not open: use `with Workstation.from_profile(...) as ws:`")
    return part
