"""`check_set_point` decides and words every set point exactly as before its plain-float fast
path: compared with a frozen copy of the numpy-only implementation (commit a24c2df, below) on
tracing poses, poses anywhere in the joint limits, short and long segments, malformed input, and
envelopes whose limits sit a few units in the last place from the pose's own values (where the
fast path must hand the decision to the exact check)."""

from __future__ import annotations

from dataclasses import replace
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, ArmGeometry, ToolPose, inverse, tool_pose
from forcetrace.errors import SafetyViolation
from forcetrace.safety.envelope import Envelope, check_set_point

ENVELOPE = Envelope.for_probe(0.003, geometry=DEFAULT_GEOMETRY)
LOWER, UPPER = np.array(DEFAULT_GEOMETRY.lower_rad), np.array(DEFAULT_GEOMETRY.upper_rad)


def outcome(check, envelope: Envelope, q, q_prev,
            geometry: ArmGeometry = DEFAULT_GEOMETRY) -> tuple[str, str] | None:
    """What a check does with one set point: None (accepted) or the exception's type and text
    (the SafetyViolation's message names the check and its limit)."""
    try:
        check(envelope, q, q_prev, geometry=geometry)
    except Exception as error:  # noqa: BLE001 - the same error either way, whatever it is
        return type(error).__name__, str(error)
    return None


def assert_same(envelope: Envelope, q, q_prev, geometry: ArmGeometry = DEFAULT_GEOMETRY) -> None:
    assert (outcome(check_set_point, envelope, q, q_prev, geometry)
            == outcome(frozen_check_set_point, envelope, q, q_prev, geometry))


# Tracing poses: the ball 0-40 mm above the table over the workspace, the wrist off by a little.
_TRACING = st.tuples(st.floats(0.12, 0.42), st.floats(-0.5, 0.5), st.floats(-0.002, 0.045),
                     st.lists(st.floats(-0.05, 0.05), min_size=5, max_size=5)).map(
    lambda a: inverse(np.array([a[0] * np.cos(a[1]), a[0] * np.sin(a[1]), a[2]]), DEFAULT_GEOMETRY) + np.array(a[3]))
_ANYWHERE = st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5).map(
    lambda u: LOWER - 0.02 + (UPPER - LOWER + 0.04) * np.array(u))
_POSE = st.one_of(_TRACING, _ANYWHERE)
_STEP = st.tuples(st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5),
                  st.sampled_from([0.0, 1e-4, 0.005, 0.0174, 0.05, 0.14, 0.2, 1.0])).map(
    lambda a: a[1] * np.array(a[0]))


@settings(max_examples=400)
@given(_POSE, st.one_of(st.none(), _STEP))
def test_the_same_decision_and_message_on_any_pose_and_segment(q, dq):
    q_prev = None if dq is None else q + dq
    assert_same(ENVELOPE, q, q_prev)


_FIELDS = ("r_min_m", "r_max_m", "z_max_m", "max_step_m", "turret_clearance_m", "table_margin_m",
           "elbow", "sweep")


def _at_the_limit(field: str, q: np.ndarray, q_prev: np.ndarray) -> tuple[str, float]:
    """The envelope field and the value at which `field`'s check of (q, q_prev) is exactly at
    its limit, from the numpy poses."""
    pose, start = tool_pose(q, DEFAULT_GEOMETRY), tool_pose(q_prev, DEFAULT_GEOMETRY)
    points = pose.probe_points_m()
    z = points[:, 2].copy()
    z[-1] -= ENVELOPE.probe_radius_m
    radius = float(np.hypot(pose.tip_m[0], pose.tip_m[1]))
    if field in ("r_min_m", "r_max_m"):
        return field, radius
    if field == "z_max_m":
        return field, float(pose.tip_m[2])
    if field == "max_step_m":
        return field, float(np.linalg.norm(pose.tip_m - start.tip_m))
    if field == "turret_clearance_m":
        return field, float(np.hypot(points[:, 0], points[:, 1]).min())
    if field == "elbow":
        return "table_margin_m", float(DEFAULT_GEOMETRY.l1 + DEFAULT_GEOMETRY.l2 * np.sin(q[1]))
    if field == "sweep":  # the ball centre's floor on the segment: the start's height
        return "probe_radius_m", float(start.tip_m[2]) - ENVELOPE.table_margin_m
    return "table_margin_m", float(z.min()) + 1e-9


@settings(max_examples=400)
@given(_TRACING, _STEP, st.sampled_from(_FIELDS), st.integers(-3, 3), st.sampled_from([0.0, -1e-12, 1e-12]))
def test_the_same_decision_and_message_a_few_ulps_from_every_limit(q, dq, field, ulps, offset):
    q_prev = q + dq
    name, value = _at_the_limit(field, q, q_prev)
    value = value + offset
    for _ in range(abs(ulps)):
        value = float(np.nextafter(value, np.sign(ulps) * np.inf))
    assert_same(Envelope(**{**ENVELOPE.__dict__, name: value}), q, q_prev)


@pytest.mark.parametrize("q_prev", [
    None, [np.nan, 0, 0, 0, 0], [0, 0, 0, np.inf, 0], [0.0] * 4, [[0.0] * 5], [1e300, 0, 0, 0, 0],
    [0, 0, 0, 0, 0.5], [0, 0, -1e-300, 0, -np.inf]])
@pytest.mark.parametrize("q", [
    [0.0] * 5, [np.nan] + [0.0] * 4, [0, 0, 0, 0, np.inf], [0.0] * 6, [[0.0] * 5], [1e300] * 5,
    "safe", "tilted"])
def test_the_same_decision_and_message_on_malformed_or_extreme_input(q, q_prev):
    safe = inverse(np.array([0.264, 0.0, 0.09]), DEFAULT_GEOMETRY)
    q = safe if q == "safe" else safe + [0, 0, 0, 0.3, 1e3] if q == "tilted" else q
    if q_prev == [0, 0, 0, 0, 0.5]:  # the roll turned: a long sweep (58 samples), the ball still
        q_prev = np.asarray(q, dtype=float) + np.array(q_prev) if np.shape(q) == (5,) else q_prev
    frozen = outcome(frozen_check_set_point, ENVELOPE, q, q_prev)
    if frozen is not None and frozen[0] in ("ValueError", "MemoryError"):  # sized samples by 1e300
        assert outcome(check_set_point, ENVELOPE, q, q_prev)[0] == "SafetyViolation"
        return
    assert_same(ENVELOPE, q, q_prev)


@pytest.mark.parametrize("turn_rad", [1e9, 1e300, 7.0, 2 * np.pi + 1e-9])
def test_a_wild_start_of_a_move_is_refused_without_allocating_by_it(turn_rad):
    """A huge finite joint angle where a move starts (a corrupt reading) once made the check
    size its samples by it (854 GiB for 1e9 rad); now it is refused after a few kB."""
    import tracemalloc

    safe = inverse(np.array([0.264, 0.0, 0.09]), DEFAULT_GEOMETRY)
    tracemalloc.start()
    try:
        with pytest.raises(SafetyViolation, match="step length|segment"):
            check_set_point(ENVELOPE, safe, safe + np.array([turn_rad, 0, 0, 0, 0]), geometry=DEFAULT_GEOMETRY)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 1 << 20
    start = safe + np.array([0, 0, 0, 0, turn_rad])  # the roll: the same ball centre, no step
    if turn_rad < 10:
        with pytest.raises(SafetyViolation, match="segment: a move of .* more than any joint turns"):
            check_set_point(ENVELOPE, safe, start, geometry=DEFAULT_GEOMETRY)


# Geometries and envelopes other than the defaults: calibrated-like lengths and zeros, a wrist
# offset l4, limits wide enough for angles whose sums overflow; envelopes with any field anywhere.
_GEOMETRY = st.tuples(st.floats(-0.01, 0.01), st.floats(-0.01, 0.01), st.sampled_from([0.0, 0.01, -0.02]),
                      st.floats(0.08, 0.15)).map(
    lambda a: replace(DEFAULT_GEOMETRY, l2=0.22 + a[0], l3=0.22 + a[1], l4=a[2], l5=a[3]))
_LENGTHS = st.floats(-1.0, 1.0) | st.sampled_from([0.0, -0.0, np.inf, -np.inf, np.nan, 1e300])
_ENVELOPE = st.fixed_dictionaries({name: _LENGTHS for name in (
    "probe_radius_m", "table_margin_m", "r_min_m", "r_max_m", "z_max_m", "max_step_m", "turret_clearance_m")}).map(
    lambda fields: Envelope(**{**ENVELOPE.__dict__, **fields}))


@settings(max_examples=300)
@given(_POSE, st.one_of(st.none(), _STEP), _GEOMETRY, st.one_of(st.just(ENVELOPE), _ENVELOPE))
def test_the_same_decision_and_message_for_other_geometries_and_envelopes(q, dq, geometry, envelope):
    assert_same(envelope, q, None if dq is None else q + dq, geometry)


@pytest.mark.parametrize("dq", [[0.0, 1e308, 1e308, 0.0, 0.0], [0.0, 0.0, 0.0, 1.7e308, 0.0],
                                [0.0, 1.7e308, 0.0, 1.7e308, 0.0]])
def test_angles_whose_sums_overflow_are_refused_as_before(dq):
    """With the widest finite joint limits, huge angles: the pose is NaN, refused as a SafetyViolation."""
    widest = float(np.finfo(float).max)
    geometry = replace(DEFAULT_GEOMETRY, lower_rad=(-widest,) * 5, upper_rad=(widest,) * 5)
    q = inverse(np.array([0.264, 0.0, 0.09]), DEFAULT_GEOMETRY) + np.array(dq)
    for q_prev in (None, q):
        assert_same(ENVELOPE, q, q_prev, geometry)


# Frozen copy of check_set_point at commit a24c2df (numpy only), the reference decisions.

SWEEP_SAMPLE_RAD = float(np.radians(0.5))


def frozen_check_set_point(envelope: Envelope, q_rad: np.ndarray, q_prev_rad: np.ndarray | None, *,
                    geometry: ArmGeometry = DEFAULT_GEOMETRY) -> None:
    """Raise SafetyViolation if the set point q, reached from q_prev, leaves the envelope.

    Args:
        envelope: The limits.
        q_rad: The set point to send, shape (5,), in [rad] (equation angles).
        q_prev_rad: The previous set point (or the joint reading), shape (5,), in [rad]; None
            skips the segment and step checks (anything but five finite angles is refused).
        geometry: Nominal geometry (tool pose from all five joints, joint limits).
    """
    q = np.asarray(q_rad, dtype=float)
    if q.shape != (5,) or not np.all(np.isfinite(q)):
        raise SafetyViolation("set point", f"need five finite joint angles, got {q!r}")
    _frozen_check_joints(envelope, q, geometry)
    if q_prev_rad is None:
        pose = tool_pose(q, geometry)
        _frozen_check_point(envelope, pose.tip_m)
        _frozen_check_probe(envelope, pose, None)
        _frozen_check_elbow(envelope, q, geometry)
        return
    q_prev = np.asarray(q_prev_rad, dtype=float)
    if q_prev.shape != (5,) or not np.all(np.isfinite(q_prev)):  # before sizing the samples by it
        raise SafetyViolation("set point", f"the move's start needs five finite joint angles, got {q_prev!r}")
    samples = _frozen_segment_samples(q_prev, q)
    # One pose computation for the set point, where it starts and the samples between.
    poses = tool_pose(np.vstack([q, q_prev, samples]), geometry)
    _frozen_check_point(envelope, poses.tip_m[0])
    _frozen_check_probe(envelope, poses.at(0), None)
    _frozen_check_elbow(envelope, q, geometry)
    _frozen_check_step(envelope, poses.tip_m[0], poses.tip_m[1])
    if len(samples):
        _frozen_check_sweep(envelope, poses.at(1), poses.at(slice(2, None)), samples, geometry)


def _frozen_segment_samples(q_prev: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Joint-space samples strictly between q_prev and q, SWEEP_SAMPLE_RAD apart at most,
    shape (k, 5) [rad] (k = 0 for a segment shorter than two sample spacings)."""
    n = int(np.ceil(np.max(np.abs(q - q_prev)) / SWEEP_SAMPLE_RAD))
    if n < 2:
        return np.empty((0, 5))
    return q_prev + np.outer(np.arange(1, n) / n, q - q_prev)


def _frozen_check_joints(envelope: Envelope, q: np.ndarray, g: ArmGeometry) -> None:
    tol = envelope.joint_tolerance_rad
    low, high = np.asarray(g.lower_rad) - tol, np.asarray(g.upper_rad) + tol
    bad = np.flatnonzero((q < low) | (q > high))
    if bad.size:
        i = int(bad[0])
        raise SafetyViolation("joint limit", f"theta{i + 1} = {np.degrees(q[i]):.2f} deg",
                              limit=f"{np.degrees(g.lower_rad[i]):.1f}..{np.degrees(g.upper_rad[i]):.1f} deg")


def _frozen_check_point(envelope: Envelope, p: np.ndarray) -> None:
    """Table clearance, workspace radius and height of the ball centre p (3,) [m]."""
    if p[2] < envelope.z_min_m - 1e-9:
        raise SafetyViolation("table clearance", f"ball bottom {1e3 * (p[2] - envelope.probe_radius_m):.1f} mm "
                              f"above the table at {_frozen_mm(p)}", limit=f">= {1e3 * envelope.table_margin_m:.1f} mm")
    radius = float(np.hypot(p[0], p[1]))
    if not envelope.r_min_m <= radius <= envelope.r_max_m:
        raise SafetyViolation("workspace radius", f"{1e3 * radius:.1f} mm from the waist axis at {_frozen_mm(p)}",
                              limit=f"{1e3 * envelope.r_min_m:.0f}..{1e3 * envelope.r_max_m:.0f} mm")
    if p[2] > envelope.z_max_m:
        raise SafetyViolation("workspace height", f"ball centre at z = {1e3 * p[2]:.1f} mm",
                              limit=f"<= {1e3 * envelope.z_max_m:.0f} mm")


def _frozen_check_probe(envelope: Envelope, pose: ToolPose, floor_m: np.ndarray | None) -> None:
    """Every point of the probe (wrist to ball, poses of any leading shape) clear of the table
    (or of `floor_m`, where a segment starts lower) and of the turret."""
    points = pose.probe_points_m()
    z = points[..., 2].copy()
    z[..., -1] -= envelope.probe_radius_m  # the ball's lowest point
    floor = np.asarray(envelope.table_margin_m if floor_m is None
                       else np.minimum(envelope.table_margin_m, floor_m))
    low = z < (floor[..., None] if floor.ndim else floor) - 1e-9
    if np.any(low):
        where = np.unravel_index(int(np.argmax(low)), low.shape)
        raise SafetyViolation("table clearance", f"the probe reaches z = {1e3 * z[where]:.1f} mm "
                              f"at {_frozen_mm(points[where])} (tool pose from all five joints)",
                              limit=f">= {1e3 * envelope.table_margin_m:.1f} mm")
    radius = np.hypot(points[..., 0], points[..., 1])
    if radius.min() < envelope.turret_clearance_m:
        p = points[np.unravel_index(int(np.argmin(radius)), radius.shape)]
        raise SafetyViolation("turret clearance", f"the probe passes {1e3 * radius.min():.1f} mm from "
                              f"the waist axis at {_frozen_mm(p)} (tool pose from all five joints)",
                              limit=f">= {1e3 * envelope.turret_clearance_m:.0f} mm")


def _frozen_check_elbow(envelope: Envelope, q: np.ndarray, g: ArmGeometry) -> None:
    z_elbow = g.l1 + g.l2 * np.sin(q[..., 1])
    if np.min(z_elbow) < envelope.table_margin_m:
        raise SafetyViolation("table clearance", f"elbow at z = {1e3 * np.min(z_elbow):.1f} mm",
                              limit=f">= {1e3 * envelope.table_margin_m:.1f} mm")


def _frozen_check_step(envelope: Envelope, p: np.ndarray, p_prev: np.ndarray) -> None:
    step = float(np.linalg.norm(p - p_prev))
    if step > envelope.max_step_m:
        raise SafetyViolation("step length", f"{1e3 * step:.1f} mm from {_frozen_mm(p_prev)} to {_frozen_mm(p)}; "
                              "break long moves into short set points",
                              limit=f"<= {1e3 * envelope.max_step_m:.1f} mm")


def _frozen_check_sweep(envelope: Envelope, start: ToolPose, pose: ToolPose, samples: np.ndarray,
                 g: ArmGeometry) -> None:
    """Samples of the joint-space segment (poses `pose` of `samples`, from the pose `start`)
    must keep the whole probe off the table (or not lower than where the segment starts) and
    off the turret, and the elbow up."""
    start_z = start.probe_points_m()[..., 2].copy()
    start_z[..., -1] -= envelope.probe_radius_m
    tip_z = pose.tip_m[:, 2]
    floor = min(envelope.z_min_m, float(start.tip_m[2]))
    if tip_z.min() < floor - 1e-9:
        raise SafetyViolation("table clearance", f"the move from {_frozen_mm(start.tip_m)} sweeps the ball "
                              f"down to z = {1e3 * tip_z.min():.1f} mm", limit=f">= {1e3 * envelope.z_min_m:.1f} mm centre")
    _frozen_check_probe(envelope, pose, np.full(len(samples), float(start_z.min())))
    _frozen_check_elbow(envelope, samples, g)


def _frozen_mm(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{1e3 * v:.1f}" for v in p) + ") mm"
