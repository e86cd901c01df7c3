"""The robot controller: step-input, independent joint position control over the serial line.

The paper's NNK controller accepts joint set points only, treats each as a step input to every
joint independently, and accepts the next one only when the motion has come to zero velocity and
the position error is zero; pushed past its torque limits it stalls and "locks up" until reset.

Set points arrive as equation angles, are converted to integer controller units with the NOMINAL
geometry (the quantisation of one unit is the controller's resolution) and reach the motors as
TRUE angles through the true geometry: the difference is the arm's parametric error. Each joint's
servo is a torque-limited PD position servo (MuJoCo `position` actuator) with an integral term
run here at the control period; its step response decays with 2 I / damping, so it follows the
joint's effective inertia and changes with the arm's configuration.
"""

from __future__ import annotations

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry, check_limits
from forcetrace.errors import ControllerLocked
from forcetrace.hardware.interfaces import Arm
from forcetrace.sim.clock import SimClock
from forcetrace.sim.parametric import Transmission
from forcetrace.sim.plant import Plant
from forcetrace.sim.profile import Profile

LOCKED_MESSAGE = ("the arm's controller is locked up (its drives saturated against something) and "
                  "answers nothing until it is reset (shell: RESET; trace and retrace reset it "
                  "themselves)")


class SimArm(Arm):
    """The Arm interface over the MuJoCo plant.

    Args:
        plant: The compiled workstation.
        profile: Servo gains, timing, thresholds.
        nominal: Geometry the controller software converts with.
        true: Gear trains of the simulated arm (its true geometry and gear eccentricity).
        clock: Workstation time (serial latency and motion time are added here).
    """

    def __init__(self, plant: Plant, profile: Profile, *, nominal: ArmGeometry, true: Transmission,
                 clock: SimClock) -> None:
        self._plant, self._p, self._clock = plant, profile, clock
        self.nominal, self.true = nominal, true
        self._steps = max(1, round(profile.control_period_s / profile.timestep_s))
        kp = np.asarray(profile.servo_kp_nm_per_rad)
        self._integral_max_rad = plant.torque_limit_nm / kp
        self._half_unit_rad = 0.5 / np.asarray(true.geometry.units_per_rad)
        self._v_max_rad_s = plant.torque_limit_nm / np.asarray(profile.back_emf_nms_per_rad)
        self._integral_rad = np.zeros(5)
        self._integral_gain = profile.control_period_s / profile.servo_integral_time_s
        self._target_rad = plant.motor_rad()
        self.locked = False
        self.jams = 0
        self.move_count = 0
        self.stall: dict | None = None
        """Why the last lock-up happened: per-joint position error [units] and top speed."""
        self.record_path = False
        """Keep `last_path_m` of every move (off by default: it costs a copy per period)."""
        self.last_path_m = np.empty((0, 3))
        """With `record_path`: true probe-centre positions during the last move, one per control
        period, (n, 3) [m]; otherwise empty."""

    def move(self, q: np.ndarray) -> None:
        """Send set points (equation angles (5,) [rad]); block until at rest at them.

        Raises:
            ControllerLocked: the controller is locked, or a joint stalled (jam) and it locked now.
            Unreachable: a set point outside the nominal joint limits (the controller refuses it).
        """
        self._check_unlocked()
        q = np.asarray(q, dtype=float).reshape(5)
        check_limits(q, self.nominal)
        self._clock.serial(sum(self._p.move_bytes), self._p.serial_bytes_per_s)
        units = self.nominal.to_controller(q)
        self.move_count += 1
        self._drive(self.true.output_rad(units))

    def joints(self) -> np.ndarray:
        """Read the joint sensors: motor angles as the controller reports them, (5,) [rad].

        The encoders count true controller units; the reading converts them back with the
        nominal geometry, quantised to one unit.

        Raises:
            ControllerLocked: the controller is locked up.
        """
        self._check_unlocked()
        self._clock.serial(sum(self._p.joints_bytes), self._p.serial_bytes_per_s)
        return self.nominal.from_controller(self._encoder_units())

    def reset(self) -> None:
        """Clear a lock-up: the set points become the current motor angles (the arm stays put)."""
        self._clock.serial(sum(self._p.move_bytes), self._p.serial_bytes_per_s)
        self._target_rad = self.true.output_rad(self._encoder_units())
        self.locked = False

    def _encoder_units(self) -> np.ndarray:
        """Motor angles in true controller units, rounded (the encoder count)."""
        return np.rint(self.true.encoder_units(self._plant.motor_rad())).astype(np.int64)

    def _check_unlocked(self) -> None:
        if self.locked:
            raise ControllerLocked(LOCKED_MESSAGE)

    def _drive(self, target_rad: np.ndarray) -> None:
        """Step the physics until every motor is at target_rad and all is at rest, or lock up.

        The loop runs once per control period on plain Python floats (five joints: cheaper
        than numpy calls), with the same IEEE operations in the same order as the array form
        ``ctrl = target + integral`` and `_Servo.update`, so the motion is bit for bit the same.
        """
        plant, p, steps = self._plant, self._p, self._steps
        travel_s = np.max(np.abs(target_rad - self._target_rad) / self._v_max_rad_s)
        self._target_rad = target_rad
        start = plant.time_s
        deadline = start + p.motion_timeout_s + travel_s
        settle_rad_s, settle_m_s = p.settle_speed_rad_s, p.settle_speed_m_s
        target = target_rad.tolist()
        integral = self._integral_rad.tolist()
        servo = _Servo(target, integral, self._integral_gain, self._integral_max_rad.tolist(),
                       self._half_unit_rad.tolist())
        path: list[np.ndarray] | None = [] if self.record_path else None
        step, motor_rad_list, at_rest, ctrl = plant.step, plant.motor_rad_list, plant.at_rest, servo.ctrl_rad
        try:
            while True:
                now_s = step(ctrl, steps)
                if path is not None:
                    path.append(plant.tip_lagging_m())
                if servo.update(motor_rad_list()) and at_rest(settle_rad_s, settle_m_s):
                    break
                if now_s >= deadline:
                    self._lock_up(target_rad)
                    break
        finally:
            self._integral_rad[:] = integral
        self.last_path_m = np.array(path) if path is not None else np.empty((0, 3))
        self._clock.advance(plant.time_s - start)
        self._check_unlocked()

    def _lock_up(self, target_rad: np.ndarray) -> None:
        """Mark the controller locked; remember why (per-joint error [units], fastest hinge)."""
        self.locked = True
        self.jams += 1
        error_units = (target_rad - self._plant.motor_rad()) * np.asarray(self.true.geometry.units_per_rad)
        self.stall = {"error_units": np.round(error_units, 2),
                      "max_speed": float(np.max(np.abs(self._plant.data.qvel)))}


class _Servo:
    """One control period's integral action on Python floats (the servo loop's hot path).

    The integral only runs while a joint is within its linear range (anti-windup) and is
    limited to what saturates the motor: per joint, ``integral += (linear * gain) * error``,
    clipped to +-integral_max, exactly as numpy computes it on (5,) arrays. The servo's input
    for the next period, `ctrl_rad` = target + integral, is updated in the same pass.

    Args:
        target_rad: Motor set points, 5 floats [rad].
        integral_rad: The integral term, 5 floats [rad], updated in place.
        gain: Control period / integral time [-].
        integral_max_rad: The integral's limit per joint [rad].
        half_unit_rad: Half a controller unit per joint [rad] ("at the set point").
    """

    def __init__(self, target_rad: list[float], integral_rad: list[float], gain: float,
                 integral_max_rad: list[float], half_unit_rad: list[float]) -> None:
        self._joints = list(zip(range(5), target_rad, integral_max_rad, half_unit_rad))
        self._integral, self._gain = integral_rad, gain
        self.ctrl_rad = [t + i for t, i in zip(target_rad, integral_rad)]
        """What the position servos hold next period: set point + integral, 5 floats [rad]."""

    def update(self, motor_rad: list[float]) -> bool:
        """Integrate one period at motor angles `motor_rad` [rad] (and update `ctrl_rad`); True
        when every motor is within half a unit of its set point."""
        integral, ctrl, gain, settled = self._integral, self.ctrl_rad, self._gain, True
        for (j, target, limit, half_unit), motor in zip(self._joints, motor_rad):
            error = target - motor
            size = abs(error)
            value = integral[j] + ((1.0 if size < limit else 0.0) * gain) * error
            value = -limit if value < -limit else (limit if value > limit else value)
            integral[j] = value
            ctrl[j] = target + value
            settled = settled and size < half_unit
        return settled
