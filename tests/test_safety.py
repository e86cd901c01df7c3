"""The safety envelope, the guarded arm and the force watchdog (forcetrace.safety).

Property tests: whatever the shape, the start or the forces the sensor reports, no set point the
tracer generates leaves the envelope (re-checked here independently of the guard), and the
tracer never needs the guard to refuse one on a reachable object.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely import affinity
from shapely.geometry import box

from fakes import FakeWorkstation
from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, forward, inverse, tool_pose
from forcetrace.contour import TraceStatus
from forcetrace.errors import SafetyViolation
from forcetrace.hardware.interfaces import Arm, ForceReading, ForceSensor
from fakes import operator_start
from forcetrace.safety import Envelope, GuardedArm, guarded
from forcetrace.safety.envelope import SWEEP_SAMPLE_RAD, check_set_point
from forcetrace.shapes import random_shape
from forcetrace.tracing.config import PAPER_CONFIG
from forcetrace.tracing.paper import trace
from forcetrace.units import ozf_to_newtons

ENVELOPE = Envelope.for_probe(0.003, geometry=DEFAULT_GEOMETRY)
Q_SAFE = inverse(np.array(PAPER_CONFIG.safe_p_base_m), DEFAULT_GEOMETRY)


class RecordingArm(Arm):
    """An arm that only records what reaches it (no physics)."""

    def __init__(self, q0=Q_SAFE):
        self.q, self.received = np.array(q0, dtype=float), []

    def move(self, q):
        self.q = np.asarray(q, dtype=float).copy()
        self.received.append(self.q)

    def joints(self):
        return self.q.copy()

    def reset(self):
        pass


def assert_inside(envelope: Envelope, q_path: list[np.ndarray], q_start: np.ndarray) -> None:
    """Every set point inside the envelope, recomputed from the limits (not via the guard)."""
    q = np.array(q_path)
    p = forward(q, DEFAULT_GEOMETRY)
    g = DEFAULT_GEOMETRY
    tol = envelope.joint_tolerance_rad
    assert np.all(q >= np.array(g.lower_rad) - tol) and np.all(q <= np.array(g.upper_rad) + tol)
    assert np.all(p[:, 2] - envelope.probe_radius_m >= envelope.table_margin_m - 1e-9)
    radius = np.hypot(p[:, 0], p[:, 1])
    assert np.all((radius >= envelope.r_min_m) & (radius <= envelope.r_max_m))
    assert np.all(p[:, 2] <= envelope.z_max_m)
    steps = np.linalg.norm(np.diff(np.vstack([forward(q_start, g), p]), axis=0), axis=1)
    assert steps.max() <= envelope.max_step_m + 1e-12


# --- the checks, one by one ------------------------------------------------------------------

@pytest.mark.parametrize("target, check", [
    ((0.30, 0.0, 0.006), "table clearance"),     # ball bottom 3 mm above the table
    ((0.09, 0.0, 0.09), "workspace radius"),     # too close to the waist axis
    ((0.20, 0.0, 0.35), "workspace height"),
])
def test_a_point_outside_is_refused_naming_the_check_and_nothing_is_sent(target, check):
    inner = RecordingArm()
    arm = GuardedArm(inner, ENVELOPE, geometry=DEFAULT_GEOMETRY)
    q = inverse(np.array(target), DEFAULT_GEOMETRY)
    with pytest.raises(SafetyViolation) as error:
        arm.move(q)
    assert error.value.check == check and error.value.limit and "limit" in str(error.value)
    assert inner.received == [] and arm.refused == 1


def test_joint_limit_is_refused():
    inner = RecordingArm()
    q = Q_SAFE.copy()
    q[3] = np.radians(140.0)  # wrist pitch limit 135 deg
    with pytest.raises(SafetyViolation, match="joint limit.*theta4"):
        GuardedArm(inner, ENVELOPE, geometry=DEFAULT_GEOMETRY).move(q)
    assert inner.received == []


def test_a_long_step_is_refused_but_the_same_move_in_short_steps_passes():
    inner = RecordingArm()
    arm = GuardedArm(inner, ENVELOPE, geometry=DEFAULT_GEOMETRY)
    far = inverse(np.array([0.33, 0.06, 0.09]), DEFAULT_GEOMETRY)  # 127 mm from SAFE
    with pytest.raises(SafetyViolation, match="step length"):
        arm.move(far)
    for p in np.linspace(PAPER_CONFIG.safe_p_base_m, (0.33, 0.06, 0.09), 6)[1:]:
        arm.move(inverse(p, DEFAULT_GEOMETRY))
    assert len(inner.received) == 5 and np.allclose(inner.received[-1], far)


def test_a_joint_move_that_sweeps_through_the_table_is_refused():
    """Two points 12 mm above the table whose joint-space segment dips below the clearance."""
    inner = RecordingArm(inverse(np.array([0.40, -0.02, 0.012]), DEFAULT_GEOMETRY))
    arm = GuardedArm(inner, Envelope.for_probe(0.003, geometry=DEFAULT_GEOMETRY, max_step_m=0.3), geometry=DEFAULT_GEOMETRY)
    with pytest.raises(SafetyViolation, match="sweeps the ball down"):
        arm.move(inverse(np.array([0.15, 0.02, 0.012]), DEFAULT_GEOMETRY))
    assert inner.received == []


def test_rising_out_of_the_clearance_is_allowed():
    inner = RecordingArm(inverse(np.array([0.30, 0.0, 0.004]), DEFAULT_GEOMETRY))
    arm = GuardedArm(inner, ENVELOPE, geometry=DEFAULT_GEOMETRY)
    arm.move(inverse(np.array([0.30, 0.0, 0.02]), DEFAULT_GEOMETRY))
    assert len(inner.received) == 1


def test_guarded_does_not_wrap_twice():
    arm = GuardedArm(RecordingArm(), ENVELOPE, geometry=DEFAULT_GEOMETRY)
    assert guarded(arm, ENVELOPE, geometry=DEFAULT_GEOMETRY) is arm


# --- property: the tracer's commands stay inside ---------------------------------------------

@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), dx=st.floats(-0.05, 0.05), dy=st.floats(-0.1, 0.1),
       angle=st.floats(0, 360))
def test_no_command_of_a_trace_leaves_the_envelope(seed, dx, dy, angle):
    shape = random_shape(np.random.default_rng(seed), kind="blob")
    outline = affinity.rotate(shape.placed((0.30 + dx, dy)), angle, origin="centroid")
    approach = operator_start(outline, 0.003)
    ws = FakeWorkstation(outline, k_n_per_m=5000.0)
    q_start = ws.q.copy()
    arm = GuardedArm(ws.arm, ENVELOPE, geometry=DEFAULT_GEOMETRY, record=True)
    result = trace(arm, ws.sensor, ws.clock, start_xy_m=approach.start_xy_m,
                   approach_dir_xy=approach.direction_xy, geometry=DEFAULT_GEOMETRY)
    assert arm.refused == 0, result.message
    assert_inside(ENVELOPE, arm.sent, q_start)
    assert result.events["jam"] == 0


class ScriptedSensor(ForceSensor):
    """Reports a given sequence of horizontal forces (base frame [N]), then repeats the last."""

    def __init__(self, forces_n):
        self.forces, self.i = [np.array([fx, fy, 0.0]) for fx, fy in forces_n], 0

    def initialise(self):
        pass

    def bias(self):
        pass

    def read(self):
        f = self.forces[min(self.i, len(self.forces) - 1)]
        self.i += 1
        f_sensor = self.R_base_sensor.T @ f
        counts = np.rint(f_sensor / (0.01 * ozf_to_newtons(1.0))).astype(np.int16)
        return ForceReading(np.array([*f_sensor, 0, 0, 0.01 * self.i]), np.array([*counts, 0, 0, self.i], np.int16), 0.0)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(-15.0, 15.0), st.floats(-15.0, 15.0)), min_size=1, max_size=300))
def test_random_force_sequences_never_send_a_command_outside(forces_n):
    inner = RecordingArm(np.zeros(5))
    arm = GuardedArm(inner, ENVELOPE, geometry=DEFAULT_GEOMETRY)
    config = PAPER_CONFIG.__class__(max_points=300)
    result = trace(arm, ScriptedSensor(forces_n), FakeWorkstation(box(0, 0, 1e-3, 1e-3)).clock,
                   start_xy_m=(0.26, 0.0), approach_dir_xy=(1.0, 0.0), config=config, geometry=DEFAULT_GEOMETRY)
    assert result.contour.status in (TraceStatus.COMPLETE, TraceStatus.FAILED, TraceStatus.ABORTED)
    assert_inside(ENVELOPE, inner.received, np.zeros(5))


# --- the force watchdog -----------------------------------------------------------------------

def test_watchdog_backs_off_and_stops_safely_on_a_sustained_overload():
    """The fake object pushes back 40 N/mm: past the band, the watchdog (27 oz) trips."""
    outline = affinity.translate(box(-0.025, -0.025, 0.025, 0.025), 0.30, 0.0)
    ws = FakeWorkstation(outline, k_n_per_m=40000.0, f_jam_max_n=100.0)
    approach = operator_start(outline, 0.003)
    config = PAPER_CONFIG.__class__(max_reapproaches=0)
    arm = GuardedArm(ws.arm, ENVELOPE, geometry=DEFAULT_GEOMETRY)
    result = trace(arm, ws.sensor, ws.clock, start_xy_m=approach.start_xy_m,
                   approach_dir_xy=approach.direction_xy, config=config, geometry=DEFAULT_GEOMETRY)
    assert result.events["watchdog"] >= 1
    assert result.stopped_safely and result.contour.status is TraceStatus.ABORTED
    assert "watchdog" in result.message
    assert np.hypot(*ws.force_base()[:2]) == 0.0  # backed off the object
    assert forward(ws.q, DEFAULT_GEOMETRY)[2] >= PAPER_CONFIG.safe_p_base_m[2] - 1e-6  # and lifted


@pytest.mark.parametrize("q_prev", [[np.nan, 0, 0, 0, 0], [0, 0, 0, np.inf, 0], [0.0] * 4])
def test_a_move_from_a_broken_start_is_refused_as_a_safety_violation(q_prev):
    # (NaN or inf used to escape as ValueError/OverflowError: a traceback instead of a stop)
    with pytest.raises(SafetyViolation, match="move's start needs five finite joint angles"):
        check_set_point(ENVELOPE, Q_SAFE, np.array(q_prev, dtype=float), geometry=DEFAULT_GEOMETRY)


_NEAR_SAFE = st.lists(st.floats(-0.6, 0.6), min_size=5, max_size=5).map(lambda d: Q_SAFE + np.array(d))


@settings(max_examples=150, deadline=None)
@given(_NEAR_SAFE, st.lists(st.floats(-0.15, 0.15), min_size=5, max_size=5), st.sampled_from([0.01, 1.0]))
def test_an_accepted_move_keeps_the_probe_clear_pose_by_pose(q, dq, scale):
    """Brute force, one tool_pose per joint vector: what the check accepts keeps the whole probe
    over the table margin and off the turret at the set point, and the ball no lower than the
    envelope (or the move's start) at every sample of the segment (short and long moves)."""
    q_prev = q + scale * np.array(dq)
    try:
        check_set_point(ENVELOPE, q, q_prev, geometry=DEFAULT_GEOMETRY)
    except SafetyViolation:
        return
    n = max(int(np.ceil(np.max(np.abs(q - q_prev)) / SWEEP_SAMPLE_RAD)), 1)
    floor_m = min(ENVELOPE.z_min_m, float(tool_pose(q_prev, DEFAULT_GEOMETRY).tip_m[2]))
    for k in range(1, n + 1):
        pose = tool_pose(q_prev + k / n * (q - q_prev), DEFAULT_GEOMETRY)
        assert pose.tip_m[2] >= floor_m - 1e-9, (k, n)
    points = tool_pose(q, DEFAULT_GEOMETRY).probe_points_m()
    assert points[-1, 2] - ENVELOPE.probe_radius_m >= ENVELOPE.table_margin_m - 1e-9
    assert points[:-1, 2].min() >= ENVELOPE.table_margin_m - 1e-9
    assert np.hypot(points[:, 0], points[:, 1]).min() >= ENVELOPE.turret_clearance_m
    assert np.linalg.norm(tool_pose(q, DEFAULT_GEOMETRY).tip_m - tool_pose(q_prev, DEFAULT_GEOMETRY).tip_m) <= ENVELOPE.max_step_m
