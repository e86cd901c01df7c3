"""The compiled MuJoCo model and data, with the addresses the controller and sensor need."""

from __future__ import annotations

import operator

import mujoco
import numpy as np

from forcetrace.errors import SimulationError
from forcetrace.sim.spec import ARM_JOINTS, MOTOR_JOINTS, PROBE_SLIDES


class Plant:
    """MuJoCo model + data of the workstation and named views into them.

    Args:
        model: The compiled workstation model (see `Plant.from_spec`); the plant makes its own
            MjData for it.
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.motor_qpos = np.array([m.joint(n).qposadr[0] for n in MOTOR_JOINTS])
        self.motor_dof = np.array([m.joint(n).dofadr[0] for n in MOTOR_JOINTS])
        self.spring_qpos = np.array([m.joint(n).qposadr[0] for n in ARM_JOINTS])
        self.spring_dof = np.array([m.joint(n).dofadr[0] for n in ARM_JOINTS])
        slides = [n for n in PROBE_SLIDES if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) >= 0]
        self.probe_dof = np.array([m.joint(n).dofadr[0] for n in slides], dtype=int)
        self.actuators = np.array([m.actuator(n).id for n in ARM_JOINTS])
        self.torque_limit_nm = m.actuator_forcerange[self.actuators, 1].copy()
        self.tip_site = m.site("probe_tip").id
        self.force_adr = m.sensor("table_force").adr[0]
        self.torque_adr = m.sensor("table_torque").adr[0]
        # Views into MjData's buffers, made once for the servo loop (`motor_rad_list`,
        # `set_ctrl`, `at_rest`, `step`), which runs every control period.
        self._motor_view = _as_view(self.data.qpos, self.motor_qpos)
        self._ctrl_view = _as_view(self.data.ctrl, self.actuators)
        self._qvel = self.data.qvel
        self._badqacc = self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC]
        self._rest_limits: tuple[float, float, list[float]] = (float("nan"), float("nan"), [])

    @classmethod
    def from_spec(cls, spec: mujoco.MjSpec) -> Plant:
        """The plant of a compiled `forcetrace.sim.spec.workstation_spec` (compiled here)."""
        return cls(spec.compile())

    @property
    def time_s(self) -> float:
        """Physics time [s]."""
        return float(self.data.time)

    def motor_rad(self) -> np.ndarray:
        """Motor angles (true equation angles), shape (5,), in [rad]."""
        return self.data.qpos[self.motor_qpos].copy()

    def motor_rad_list(self) -> list[float]:
        """Motor angles (true equation angles) as 5 Python floats [rad] (cheapest to read)."""
        return self._motor_view.tolist()

    def set_ctrl(self, ctrl_rad: list[float] | np.ndarray) -> None:
        """Set the five servo set points [rad] (true equation angles) without stepping."""
        self._ctrl_view[:] = ctrl_rad

    def set_motor_rad(self, q_rad: np.ndarray) -> None:
        """Place the arm at rest with motor angles q_rad (5,) [rad], springs unwound, servos there."""
        self.data.qpos[:] = 0.0
        self.data.qvel[:] = 0.0
        self.data.qpos[self.motor_qpos] = q_rad
        self.data.ctrl[self.actuators] = q_rad
        mujoco.mj_forward(self.model, self.data)

    def step(self, ctrl_rad: list[float] | np.ndarray, n_steps: int) -> float:
        """Hold the servo set points ctrl_rad (5,) [rad] for n_steps physics steps; return the
        physics time after them [s]."""
        self._ctrl_view[:] = ctrl_rad
        mujoco.mj_step(self.model, self.data, n_steps)
        if self._badqacc.number:
            raise SimulationError(
                f"the MuJoCo simulation went unstable at t = {self.time_s:.3f} s (bad acceleration); "
                "the profile's stiffness, masses or time step do not fit together")
        return self.data.time

    def at_rest(self, speed_rad_s: float, speed_m_s: float) -> bool:
        """True if every hinge is slower than speed_rad_s and every probe slide than speed_m_s."""
        if self._rest_limits[:2] != (speed_rad_s, speed_m_s):
            per_dof = np.full(self.model.nv, speed_rad_s)
            per_dof[self.probe_dof] = speed_m_s
            self._rest_limits = (speed_rad_s, speed_m_s, per_dof.tolist())
        return all(map(operator.lt, map(abs, self._qvel.tolist()), self._rest_limits[2]))

    def tip_m(self) -> np.ndarray:
        """True probe-ball centre, shape (3,), in [m] in the base frame (current positions)."""
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self.tip_site].copy()

    def tip_lagging_m(self) -> np.ndarray:
        """Probe-ball centre as of the last step's start, (3,) [m] (no recomputation: cheap)."""
        return self.data.site_xpos[self.tip_site].copy()

    def table_load(self) -> np.ndarray:
        """Load on the force table in the sensor frame: Fx, Fy, Fz [N], Tx, Ty, Tz [N m], (6,).

        MuJoCo's force/torque sensor reports what the parent (the world) exerts on the table;
        the load on the table (what a sensor under it carries) is its negative.
        """
        s, force, torque = self.data.sensordata, self.force_adr, self.torque_adr
        if torque == force + 3:  # the model declares them in a row: one slice
            return -s[force:force + 6]
        return -np.concatenate([s[force:force + 3], s[torque:torque + 3]])


class _IndexedView:
    """``array[indices]`` read and written in place, for indices that are not a slice."""

    def __init__(self, array: np.ndarray, indices: np.ndarray) -> None:
        self._array, self._indices = array, indices

    def tolist(self) -> list[float]:
        return self._array[self._indices].tolist()

    def __setitem__(self, key: slice, values) -> None:
        self._array[self._indices] = values


def _as_view(array: np.ndarray, indices: np.ndarray):
    """A view of ``array[indices]`` that reads and writes MuJoCo's buffer in place: a numpy
    slice when the indices are evenly spaced (always so today), else an `_IndexedView`."""
    steps = np.diff(indices)
    if len(indices) > 0 and (len(steps) == 0 or (steps[0] > 0 and np.all(steps == steps[0]))):
        stride = int(steps[0]) if len(steps) else 1
        return array[int(indices[0]):int(indices[-1]) + 1:stride]
    return _IndexedView(array, indices)
