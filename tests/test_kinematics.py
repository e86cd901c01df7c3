"""Float kinematics (paper eqs 11-14, 16-20, 29-31, 46, 60b, 67-69): round trips, wrist pose,
reach errors, vectorisation, controller units, and an independent homogeneous-transform check."""

from dataclasses import replace
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from forcetrace.arm import kinematics
from forcetrace.errors import Unreachable
from forcetrace.arm.kinematics import (
    DEFAULT_GEOMETRY,
    ArmGeometry,
    check_limits,
    correct,
    forward,
    inverse,
    wrist_error_rad,
)

ROUND_TRIP_M = 1e-9

# The tracing workspace of issue 2 [m].
xs = st.floats(0.22, 0.38)
ys = st.floats(-0.08, 0.08)
zs = st.floats(0.005, 0.04)
workspace_points = st.tuples(xs, ys, zs).map(np.array)
angles = st.floats(-3.0, 3.0)
joint_vectors = st.tuples(*[angles] * 5).map(np.array)


def _workspace_grid(n: int = 9) -> np.ndarray:
    x, y, z = np.meshgrid(
        np.linspace(0.22, 0.38, n), np.linspace(-0.08, 0.08, n), np.linspace(0.005, 0.04, n)
    )
    return np.stack([x, y, z], axis=-1)  # shape (n, n, n, 3)


@given(workspace_points)
def test_inverse_then_forward_returns_the_point(p):
    assert np.linalg.norm(forward(inverse(p, DEFAULT_GEOMETRY), DEFAULT_GEOMETRY) - p) <= ROUND_TRIP_M


def test_round_trip_on_a_grid_keeps_the_shape():
    p = _workspace_grid()
    q = inverse(p, DEFAULT_GEOMETRY)
    assert q.shape == (9, 9, 9, 5)
    assert np.max(np.linalg.norm(forward(q, DEFAULT_GEOMETRY) - p, axis=-1)) <= ROUND_TRIP_M


@given(workspace_points)
def test_wrist_constraints_hold(p):
    q = inverse(p, DEFAULT_GEOMETRY)
    assert abs(q[1] + q[2] + q[3]) <= 1e-12  # theta234 = 0 (eq 8)
    assert abs(q[0] + q[4]) <= 1e-12  # theta15 = 0 (eq 9)
    assert q[2] <= 0.0  # shoulder up, elbow down (S3 <= 0, eq 30)


@given(workspace_points)
def test_vectorised_equals_scalar(p):
    batch = np.stack([p, p * [1.0, -1.0, 1.0], p + [0.001, 0.0, 0.002]])
    q_batch = inverse(batch, DEFAULT_GEOMETRY)
    for point, q in zip(batch, q_batch):
        np.testing.assert_allclose(inverse(point, DEFAULT_GEOMETRY), q, rtol=0, atol=1e-14)
        np.testing.assert_allclose(inverse(point.tolist(), DEFAULT_GEOMETRY), q, rtol=0, atol=1e-14)


reach = DEFAULT_GEOMETRY.l2 + DEFAULT_GEOMETRY.l3


@given(st.floats(0, 2 * np.pi), st.floats(reach * 1.001, 5.0), st.floats(-0.5, 0.5))
def test_beyond_reach_raises_unreachable(azimuth, radius, z):
    # l4 = 0: K1 = radius > l2 + l3, so the wrist is out of reach whatever K2 is
    p = np.array([radius * np.cos(azimuth), radius * np.sin(azimuth), z])
    with pytest.raises(Unreachable, match="unreachable"):
        inverse(p, DEFAULT_GEOMETRY)


def test_too_close_to_the_shoulder_raises_unreachable():
    g = replace(DEFAULT_GEOMETRY, l1=0.25, l2=0.2, l3=0.24, l4=0.0, l5=0.1)  # l2 != l3: a hole around the shoulder
    near_shoulder = [0.02, 0.0, g.l1 - g.l5]  # C3 = (0.02^2 - l2^2 - l3^2) / (2 l2 l3) < -1
    with pytest.raises(Unreachable, match="too close"):
        inverse(near_shoulder, g)
    with pytest.raises(Unreachable, match="beyond"):
        inverse(np.stack([_workspace_grid(3).reshape(-1, 3)[0], [1.0, 0.0, 0.0]]), DEFAULT_GEOMETRY)


def test_non_finite_points_raise_unreachable():
    for bad in ([np.nan, 0.0, 0.0], [0.3, np.inf, 0.01]):
        with pytest.raises(Unreachable):
            inverse(bad, DEFAULT_GEOMETRY)


@settings(max_examples=200)
@given(hnp.arrays(float, (4, 3), elements=st.floats(-1.0, 1.0)))
def test_inverse_never_returns_nan(p):
    try:
        q = inverse(p, DEFAULT_GEOMETRY)
    except Unreachable:
        return
    assert np.all(np.isfinite(q))
    assert np.max(np.linalg.norm(forward(q, DEFAULT_GEOMETRY) - p, axis=-1)) <= ROUND_TRIP_M


def test_joint_limit_is_unreachable_and_named():
    behind = [-0.3, 0.01, 0.02]  # waist at about 178 degrees, limit 150
    with pytest.raises(Unreachable, match="joint 1 \\(waist\\)"):
        inverse(behind, DEFAULT_GEOMETRY)


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1]])


def _trans(x, y, z):
    t = np.eye(4)
    t[:3, 3] = x, y, z
    return t


def chain(q, g: ArmGeometry) -> np.ndarray:
    """T_base_tool by homogeneous transforms built from Figure 2's geometry (not eqs 11-14).

    Waist about base z at the table, shoulder l1 up; shoulder, elbow and wrist pitch turn
    about the horizontal axis (theta > 0 lifts: rotation by -theta about y); wrist offset l4
    along the forearm's normal to the tool, tool axis l5 down; roll about the tool axis.
    """
    t1, t2, t3, t4, t5 = q
    return (
        _rot_z(t1) @ _trans(0, 0, g.l1) @ _rot_y(-t2) @ _trans(g.l2, 0, 0) @ _rot_y(-t3)
        @ _trans(g.l3, 0, 0) @ _rot_y(-t4) @ _trans(g.l4, 0, 0) @ _rot_z(t5) @ _trans(0, 0, -g.l5)
    )


offset_geometry = replace(DEFAULT_GEOMETRY, l1=0.25, l2=0.2, l3=0.24, l4=0.015, l5=0.1)


def _solved(solve, *args):
    """What a kinematics call gives: its result's bytes, or its error's type and message."""
    try:
        return np.asarray(solve(*args)).tobytes()
    except Unreachable as error:
        return f"Unreachable: {error}"


anywhere = st.tuples(*[st.floats(-0.8, 0.8)] * 3).map(np.array)
"""Points around the arm, many out of reach or beyond a joint limit [m]."""


@pytest.mark.parametrize("geometry", [DEFAULT_GEOMETRY, offset_geometry], ids=["default", "l4"])
@given(p=st.one_of(workspace_points, anywhere))
def test_one_point_is_solved_like_a_batch_to_the_last_bit(geometry, p):
    # one point runs on plain floats, a batch on numpy arrays: a trace commands single points,
    # so a difference in the last bit would change traces; refusals say the same
    batch = np.stack([p, p])
    assert _solved(inverse, p, geometry) == _solved(lambda b: inverse(b, geometry)[0], batch)


@pytest.mark.parametrize("geometry", [DEFAULT_GEOMETRY, offset_geometry], ids=["default", "l4"])
@given(q=st.tuples(*[st.floats(-4.0, 4.0)] * 5).map(np.array))
def test_one_joint_vector_is_like_a_batch_to_the_last_bit(geometry, q):
    batch = np.stack([q, q])
    assert _solved(forward, q, geometry) == _solved(lambda b: forward(b, geometry)[0], batch)
    assert _solved(check_limits, q, geometry) == _solved(check_limits, batch, geometry)


def _outcome(solve, *args):
    """Like `_solved`, any error by its type and message (a ZeroDivisionError is a difference)."""
    try:
        return np.asarray(solve(*args)).tobytes()
    except Exception as error:  # noqa: BLE001 - whatever either raises must be the same
        return f"{type(error).__name__}: {error}"


_ODD_GEOMETRIES = {
    "links whose product underflows": replace(DEFAULT_GEOMETRY, l2=1e-200, l3=1e-200),
    "links just long enough": replace(DEFAULT_GEOMETRY, l2=1e-160, l3=1e-160),
}
"""Geometries the float code cannot divide by (2 l2 l3 underflows to 0) or nearly; a zero link,
or limits numpy would broadcast, are refused when the geometry is made (test_arm_geometry.py)."""


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("geometry", list(_ODD_GEOMETRIES.values()), ids=list(_ODD_GEOMETRIES))
@pytest.mark.parametrize("p", [[0.3, 0.0, 0.12], [0.2, 0.1, 0.3], [0.0, 0.0, 0.35], [0.1, -0.25, 0.11]])
def test_one_point_is_solved_like_a_batch_on_degenerate_geometries(geometry, p):
    # links too short to divide by: the single-point path must not raise its own error
    # (ZeroDivisionError)
    # (the reference: the batch code on this one point, as `inverse` and `check_limits` ran it)
    p = np.array(p)
    assert _outcome(inverse, p, geometry) == _outcome(lambda b: inverse(b, geometry)[0], p[None])
    q = np.array([1.2, 0.3, -0.4, 0.1, -1.3])
    assert _outcome(check_limits, q, geometry) == _outcome(kinematics._check_limits, forward(q, geometry), q, geometry)


@pytest.mark.parametrize("geometry", [DEFAULT_GEOMETRY, offset_geometry], ids=["default", "l4"])
@given(q=joint_vectors)
def test_forward_matches_the_homogeneous_transform_chain(geometry, q):
    q = correct(q)
    t = chain(q, geometry)
    np.testing.assert_allclose(forward(q, geometry), t[:3, 3], rtol=0, atol=1e-12)


@given(workspace_points)
def test_inverse_gives_the_tracing_pose_in_the_chain(p):
    t = chain(inverse(p, DEFAULT_GEOMETRY), DEFAULT_GEOMETRY)
    np.testing.assert_allclose(t[:3, 3], p, rtol=0, atol=ROUND_TRIP_M)
    # approach vector down, roll plane parallel to y: the tool frame is the base frame's axes
    np.testing.assert_allclose(t[:3, :3], np.eye(3), rtol=0, atol=1e-12)


@pytest.mark.parametrize("geometry", [offset_geometry], ids=["l4"])
@given(workspace_points)
def test_round_trip_with_a_wrist_offset(geometry, p):
    assert np.linalg.norm(forward(inverse(p, geometry), geometry) - p) <= ROUND_TRIP_M


@given(joint_vectors)
def test_correct_puts_the_wrist_in_the_tracing_pose(q):
    fixed = correct(q)
    assert wrist_error_rad(fixed) <= 1e-15
    np.testing.assert_array_equal(fixed[:3], q[:3])
    np.testing.assert_array_equal(correct(fixed), fixed)  # idempotent
    np.testing.assert_array_equal(forward(fixed, DEFAULT_GEOMETRY), forward(q, DEFAULT_GEOMETRY))  # the tip does not move
    t = chain(fixed, DEFAULT_GEOMETRY)
    np.testing.assert_allclose(t[:3, :3], np.eye(3), rtol=0, atol=1e-12)


def test_correct_does_not_modify_its_input():
    q = np.array([0.1, 0.2, -0.3, 0.0, 0.0])
    correct(q)
    np.testing.assert_array_equal(q, [0.1, 0.2, -0.3, 0.0, 0.0])


def test_wrist_error_measures_the_pose():
    assert wrist_error_rad([0.1, 0.2, -0.3, 0.15, -0.05]) == pytest.approx(0.05, abs=1e-15)


HALF_UNIT_RAD = 0.5 * np.radians(0.01)  # controller units are 0.01 deg


@given(joint_vectors)
def test_controller_units_round_trip(q):
    g = DEFAULT_GEOMETRY
    units = g.to_controller(q)
    assert units.dtype.kind == "i"
    assert np.max(np.abs(g.from_controller(units) - q)) <= HALF_UNIT_RAD + 1e-12
    np.testing.assert_array_equal(g.to_controller(g.from_controller(units)), units)


def test_software_zero_maps_to_the_controller_zero_offsets():
    g = DEFAULT_GEOMETRY
    np.testing.assert_array_equal(g.to_controller(np.zeros(5)), g.zero_units)
    one_degree = g.to_controller(np.radians([1, 1, 1, 1, 1])) - np.asarray(g.zero_units)
    np.testing.assert_array_equal(one_degree, 100 * np.asarray(g.direction))


def test_wrong_shapes_are_refused():
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        inverse([0.3, 0.0], DEFAULT_GEOMETRY)
    with pytest.raises(ValueError, match=r"\(\.\.\., 5\)"):
        forward([0.0, 0.0, 0.0], DEFAULT_GEOMETRY)


@pytest.mark.parametrize("bad_index", [5, 700, 16383, 16384, 20000 - 1])
def test_large_batches_are_solved_and_checked_in_every_block(bad_index):
    rng = np.random.default_rng(bad_index)
    p = np.stack([rng.uniform(0.22, 0.38, 20000), rng.uniform(-0.08, 0.08, 20000),
                  rng.uniform(0.005, 0.04, 20000)], axis=-1)
    q = inverse(p, DEFAULT_GEOMETRY)  # more poses than one block of inverse
    assert np.max(np.linalg.norm(forward(q, DEFAULT_GEOMETRY) - p, axis=-1)) <= ROUND_TRIP_M
    np.testing.assert_allclose(q[bad_index], inverse(p[bad_index], DEFAULT_GEOMETRY), rtol=0, atol=1e-14)
    p[bad_index] = [-0.3, 0.01, 0.02]  # waist beyond its limit
    with pytest.raises(Unreachable, match=r"\(-0.3000, 0.0100, 0.0200\).*joint 1"):
        inverse(p, DEFAULT_GEOMETRY)
    p[bad_index] = [0.3, np.nan, 0.02]
    with pytest.raises(Unreachable, match="not finite"):
        inverse(p, DEFAULT_GEOMETRY)
