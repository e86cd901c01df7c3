"""Watching the force on every motion, and stopping safely when a motion must end early.

Used by every motion that is not the tracer's own force-controlled loop (which has its
watchdog in `forcetrace.safety.monitor` and its park in the tracer): retrace, the shell's
MOVE/SAFE/ZERO/CORRECT, the ways on to and off a contour.

    * `ForceWatch`: after each set point, |F| (all three axes: a probe pressing down on a part's
      top pushes in z) above the limit raises `ForceLimit`. Before the sensor is initialised it
      cannot watch and says so (``armed``).
    * `stop_safely`: a jam is never a dead end. Reset the controller, back off along -F and
      lift (`forcetrace.parking.park_path`), each set point through the guarded arm, and report
      in words what happened and where the arm is.
    * `is_parked`: the honest check behind ``stopped_safely``: the controller answers, the probe
      is at the lift height and (if the sensor can say) nothing presses on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forcetrace.errors import ControllerLocked, ForceLimit, ForcetraceError, SensorNotInitialised
from forcetrace.hardware.interfaces import Arm, ForceSensor
from forcetrace.kinematics import ArmGeometry, inverse, tool_pose
from forcetrace.parking import park_path
from forcetrace.safety.monitor import DEFAULT_WATCHDOG_N
from forcetrace.units import newtons_to_ozf, ozf_to_newtons

UNLOADED_N = float(ozf_to_newtons(2.5))
"""|F| below which the probe counts as not pressing on anything [N] (2.5 oz: half of
F_contact_min, above the paper profile's noise)."""

LIFT_TOLERANCE_M = 0.001
"""How far below the lift height a parked probe may be [m]."""


def _oz(f_n: float) -> str:
    return f"{float(newtons_to_ozf(f_n)):.1f} oz"


def force_base_n(sensor: ForceSensor) -> np.ndarray | None:
    """The force of the probe on the object, (3,) [N] in the base frame, or None if the sensor
    cannot say (not initialised, or failing)."""
    try:
        return np.asarray(sensor.R_base_sensor @ sensor.read().force, dtype=float)
    except ForcetraceError:
        return None


class ForceWatch:
    """Checks the force after each set point of a motion.

    Args:
        sensor: The force table's sensor (initialised and biased, or the watch is not armed).
        limit_n: Largest |F| (3-D) a motion may meet [N] (default: the watchdog's 27 oz).

    Attributes:
        peak_n: Largest |F| seen [N].
    """

    def __init__(self, sensor: ForceSensor, *, limit_n: float = DEFAULT_WATCHDOG_N) -> None:
        self.sensor, self.limit_n = sensor, float(limit_n)
        self.peak_n = 0.0

    @property
    def armed(self) -> bool:
        """True if the sensor can be read (initialised)."""
        try:
            self.sensor.read()
        except SensorNotInitialised:
            return False
        return True

    def __call__(self) -> None:
        """Read once; raise ForceLimit if |F| is over the limit (nothing if unarmed)."""
        f = force_base_n(self.sensor)
        if f is None:
            return
        magnitude = float(np.linalg.norm(f))
        self.peak_n = max(self.peak_n, magnitude)
        if magnitude > self.limit_n:
            raise ForceLimit(f"the probe met {_oz(magnitude)} (it pressed on something)",
                             f_base_n=f, limit=f"<= {_oz(self.limit_n)}")


@dataclass(frozen=True)
class StopReport:
    """What `stop_safely` did.

    Attributes:
        parked: The arm ended unlocked, backed off and lifted (`is_parked`).
        force_n: |F| found before backing off [N] (0 if the sensor could not say).
        tip_m: Where the probe ended, (3,) [m] in the base frame (None if unreadable).
        text: One sentence a person can act on.
    """

    parked: bool
    force_n: float
    tip_m: np.ndarray | None
    text: str


def stop_safely(arm: Arm, sensor: ForceSensor, geometry: ArmGeometry, *, lift_z_m: float,
                f_hint_n: np.ndarray | None = None) -> StopReport:
    """Reset the controller, back off along -F, lift to lift_z_m; never raises for a motion.

    Args:
        arm: The (guarded) arm.
        sensor: The force sensor (may be uninitialised: then `f_hint_n` gives the direction).
        geometry: Nominal geometry.
        lift_z_m: Height to lift the probe centre to [m].
        f_hint_n: The force that stopped the motion, (3,) [N] base frame, if known.
    """
    try:
        arm.reset()
        q = arm.joints()
    except ForcetraceError as error:
        return StopReport(False, 0.0, None, f"the arm does not answer after a reset ({error}); "
                          "check its power and cable, then run SAFE")
    f = force_base_n(sensor)
    f = f if f is not None else f_hint_n
    force = 0.0 if f is None else float(np.linalg.norm(f))
    touching = f is not None and float(np.hypot(f[0], f[1])) > UNLOADED_N
    here = tool_pose(q, geometry).tip_m
    path = park_path(here, f if touching else None, lift_z_m=lift_z_m)
    path = path[np.linalg.norm(path - here, axis=1) > 1e-6]  # under load it cannot settle in place
    try:
        for p in path:
            arm.move(inverse(p, geometry))
    except ForcetraceError as error:
        try:
            arm.reset()
        except ForcetraceError:
            pass
        tip = _tip(arm, geometry)
        return StopReport(False, force, tip, f"could not back off and lift ({error}); the arm is "
                          f"reset and stands at {_mm(tip)}: move it clear by hand or with MOVE")
    parked = is_parked(arm, sensor, geometry, lift_z_m=lift_z_m)
    tip = _tip(arm, geometry)
    text = (f"the controller was reset, the probe {'backed off 3 mm and ' if touching else ''}"
            f"lifted to {_mm(tip)}")
    return StopReport(parked, force, tip, text)


def is_parked(arm: Arm, sensor: ForceSensor, geometry: ArmGeometry, *, lift_z_m: float) -> bool:
    """True if the controller answers, the probe is at lift_z_m (within LIFT_TOLERANCE_M) and,
    if the sensor can be read, less than UNLOADED_N presses on it."""
    tip = _tip(arm, geometry)
    if tip is None or tip[2] < lift_z_m - LIFT_TOLERANCE_M:
        return False
    f = force_base_n(sensor)
    return f is None or float(np.linalg.norm(f)) < UNLOADED_N


def _tip(arm: Arm, geometry: ArmGeometry) -> np.ndarray | None:
    try:
        return tool_pose(arm.joints(), geometry).tip_m
    except (ControllerLocked, ForcetraceError):
        return None


def _mm(p: np.ndarray | None) -> str:
    if p is None:
        return "an unknown position"
    return "x " + ", y ".join(f"{1e3 * v:.1f}" for v in p[:2]) + f", z {1e3 * p[2]:.1f} mm"
