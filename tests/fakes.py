"""A plain reference workstation for fast tracer tests: exact kinematics, a linear contact spring.

Not the simulator (that is forcetrace.sim, MuJoCo): this is the simplest model in which the
paper's algorithm must already work, so tracer logic is tested in milliseconds.
"""

from __future__ import annotations

import numpy as np
from shapely.ops import nearest_points
from shapely.geometry import Point, Polygon

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, forward
from forcetrace.errors import ControllerLocked, SensorNotInitialised
from forcetrace.hardware.interfaces import Arm, Clock, ForceReading, ForceSensor


class FakeClock(Clock):
    def __init__(self):
        self.t_s = 0.0

    def now(self) -> float:
        return self.t_s


class FakeWorkstation:
    """Probe centre at forward(q, DEFAULT_GEOMETRY); a prism of height_m pushes back with k_n_per_m * penetration."""

    def __init__(self, outline_base: Polygon, *, probe_radius_m=0.003, k_n_per_m=5000.0,
                 f_jam_max_n=12.5, move_time_s=0.2, height_m=0.04):
        self.offset = outline_base.buffer(probe_radius_m, quad_segs=64)
        self.k, self.f_jam_max_n, self.move_time_s = k_n_per_m, f_jam_max_n, move_time_s
        self.height_m = height_m
        self.clock = FakeClock()
        self.arm = _FakeArm(self)
        self.sensor = _FakeSensor(self)
        self.q = np.zeros(5)
        self.locked = False
        self.table_origin_m = np.zeros(2)
        self.probe_radius_m = float(probe_radius_m)
        self.nominal_geometry = DEFAULT_GEOMETRY
        self.scene = None  # no MuJoCo scene (forcetrace.hardware.workstation.Workstation)

    def force_base(self) -> np.ndarray:
        """Force of the probe on the object, (3,) [N] in the base frame."""
        tip = forward(self.q, DEFAULT_GEOMETRY)
        p = tip[:2]
        if tip[2] > self.height_m or not self.offset.contains(Point(p)):
            return np.zeros(3)
        nearest = np.array(nearest_points(self.offset.exterior, Point(p))[0].coords[0])
        depth = np.linalg.norm(p - nearest)
        direction = (p - nearest) / depth if depth > 0 else np.zeros(2)
        return np.array([*(self.k * depth * direction), 0.0])


class _FakeArm(Arm):
    def __init__(self, ws):
        self.ws = ws

    def move(self, q):
        if self.ws.locked:
            raise ControllerLocked("locked")
        self.ws.q = np.asarray(q, dtype=float).copy()
        self.ws.clock.t_s += self.ws.move_time_s
        if np.hypot(*self.ws.force_base()[:2]) > self.ws.f_jam_max_n:
            self.ws.locked = True
            raise ControllerLocked("jammed")

    def joints(self):
        if self.ws.locked:
            raise ControllerLocked("locked")
        return self.ws.q.copy()

    def reset(self):
        self.ws.locked = False


class _FakeSensor(ForceSensor):
    def __init__(self, ws):
        self.ws, self.ready = ws, False

    def initialise(self):
        self.ready = True

    def bias(self):
        if not self.ready:
            raise SensorNotInitialised("initialise first")

    def read(self):
        if not self.ready:
            raise SensorNotInitialised("initialise first")
        self.ws.clock.t_s += 0.002
        f_sensor = self.R_base_sensor.T @ self.ws.force_base()
        counts = np.rint(f_sensor / 0.278013851 * 100).astype(np.int16)
        return ForceReading(np.array([*f_sensor, 0, 0, 0]), np.array([*counts, 0, 0, 0], np.int16),
                            self.ws.clock.t_s)


def operator_start(outline_base: Polygon, probe_radius_m: float = 0.003, *, clearance_m: float = 0.008):
    """Where a test, as the operator who placed the part, puts the probe: clearance_m outside the
    part's -x side at its centroid y, approaching along +x. Nothing in forcetrace does this (the
    tracer and the runner never see an outline); tests know where they put the part."""
    from forcetrace.tracing.approach import Approach

    start = np.array([outline_base.bounds[0] - probe_radius_m - clearance_m, outline_base.centroid.y])
    return Approach(start_xy_m=start, direction_xy=np.array([1.0, 0.0]))


def scored(outcome, outline_base: Polygon, probe_radius_m: float, name: str = "test"):
    """The outcome with `forcetrace.evaluation.metrics`'s figures against outline_base (base frame)."""
    from shapely import affinity

    from forcetrace.evaluation.metrics import Truth, score_outcome

    truth = Truth(name, affinity.translate(outline_base, 0.0, 0.0), (0.0, 0.0))
    score_outcome(outcome, truth, probe_radius_m=probe_radius_m)
    return outcome
