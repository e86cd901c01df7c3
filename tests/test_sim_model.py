"""The MuJoCo workstation's arm in free space: kinematics, moves, paths, timing, model export."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, correct, forward, inverse
from forcetrace.cli import main
from forcetrace.errors import Unreachable, UsageError
from forcetrace.shapes import load_shape
from forcetrace.sim import PROFILE_NAMES, Profile, Workstation
from forcetrace.sim.spec import ARM_JOINTS

SQUARE = load_shape("square")


def _inv(p, geometry):
    return inverse(np.asarray([p], dtype=float), geometry)[0]


@pytest.fixture(scope="module")
def paper_ws():
    with Workstation.from_profile("paper", shape=SQUARE, seed=5) as ws:
        yield ws


@pytest.mark.parametrize("profile", PROFILE_NAMES)
def test_model_tip_matches_forward_kinematics_of_the_true_geometry(profile):
    rng = np.random.default_rng(1)
    with Workstation.from_profile(profile, shape=SQUARE, seed=3) as ws:
        for _ in range(20):
            p = [rng.uniform(0.2, 0.4), rng.uniform(-0.1, 0.1), rng.uniform(0.0, 0.12)]
            q = correct(_inv(p, ws.true_geometry) + [0, 0, 0, 0.0, 0])
            ws.plant.set_motor_rad(q)
            np.testing.assert_allclose(ws.tip_true_base_m(), forward(q, ws.true_geometry), atol=1e-6)


def test_paper_arm_differs_from_nominal_and_is_fixed_by_the_seed():
    a = Workstation.from_profile("paper", shape=SQUARE, seed=11).true_geometry
    b = Workstation.from_profile("paper", shape=SQUARE, seed=11).true_geometry
    c = Workstation.from_profile("paper", shape=SQUARE, seed=12).true_geometry
    nominal = Workstation.from_profile("ideal", shape=SQUARE, seed=11).true_geometry
    assert a == b and a != c
    assert nominal == Workstation.from_profile("ideal", shape=SQUARE).nominal_geometry
    assert 0 < abs(a.l2 - nominal.l2) < 0.003  # sigma 0.5 mm: within 6 sigma


def test_free_move_ends_at_rest_on_the_commanded_controller_units(paper_ws):
    ws = paper_ws
    q = _inv([0.26, 0.03, 0.08], ws.nominal_geometry)
    ws.arm.move(q)
    units = ws.nominal_geometry.to_controller(q)
    np.testing.assert_array_equal(ws.arm.joints(), ws.nominal_geometry.from_controller(units))
    true_q = ws.transmission.output_rad(units)  # the true gear ratios, zeros and eccentricity
    half_unit_rad = 0.5 / np.asarray(ws.true_geometry.units_per_rad)
    assert np.all(np.abs(ws.plant.motor_rad() - true_q) < half_unit_rad)
    assert np.max(np.abs(ws.data.qvel)) < ws.profile.settle_speed_rad_s


def test_parametric_error_puts_the_paper_tip_off_the_nominal_point_by_about_a_millimetre(paper_ws):
    ws = paper_ws
    p = np.array([0.30, 0.0, 0.06])
    ws.arm.move(_inv(p, ws.nominal_geometry))
    error_mm = 1000 * np.linalg.norm(ws.tip_true_base_m() - p)
    assert 0.05 < error_mm < 5.0


def test_tip_path_between_set_points_is_not_straight(paper_ws):
    ws = paper_ws
    ws.arm.record_path = True
    a, b = np.array([0.25, -0.06, 0.09]), np.array([0.36, 0.06, 0.09])
    ws.arm.move(_inv(a, ws.nominal_geometry))
    ws.arm.move(_inv(b, ws.nominal_geometry))
    path = ws.arm.last_path_m
    direction = (b - a) / np.linalg.norm(b - a)
    offsets = path - a - np.outer((path - a) @ direction, direction)
    assert np.max(np.linalg.norm(offsets, axis=1)) > 0.005  # > 5 mm off the straight segment


def _shoulder_step_time(ws, reach_m):
    """Workstation time of a move that steps only the shoulder by 2 deg, from (reach, -0.15, 0.1)."""
    q = _inv([reach_m, -0.15, 0.1], ws.nominal_geometry)
    ws.arm.move(q)
    stepped = q + np.radians([0, 2.0, 0, 0, 0])
    start = ws.clock.now()
    ws.arm.move(stepped)
    return ws.clock.now() - start


def test_shoulder_step_response_time_follows_the_configuration(paper_ws):
    near = _shoulder_step_time(paper_ws, 0.20)
    far = _shoulder_step_time(paper_ws, 0.40)
    assert far > 1.1 * near  # stretched arm: more inertia on the shoulder, slower step


def test_move_refuses_set_points_outside_the_joint_limits(paper_ws):
    q = paper_ws.arm.joints()
    with pytest.raises(Unreachable):
        paper_ws.arm.move(q + np.radians([0, 0, 0, 200, 0]))


def test_unknown_profile_and_probe_name_the_valid_ones():
    with pytest.raises(UsageError, match="ideal, paper"):
        Profile.named("fast")
    with pytest.raises(UsageError, match="compliant, stiff"):
        Workstation.from_profile("ideal", shape=SQUARE, probe="soft")


def test_model_command_writes_a_file_mujoco_opens_with_five_hinges_and_a_force_sensor(tmp_path):
    path = tmp_path / "ws.xml"
    assert main(["model", "--mjcf", str(path), "--shape", "l-notch", "--profile", "paper", "--seed", "2"]) == 0
    model = mujoco.MjModel.from_xml_path(str(path))
    for name in ARM_JOINTS:
        assert model.joint(name).type == mujoco.mjtJoint.mjJNT_HINGE
    sensor_types = {int(model.sensor(i).type[0]) for i in range(model.nsensor)}
    assert mujoco.mjtSensor.mjSENS_FORCE in sensor_types and mujoco.mjtSensor.mjSENS_TORQUE in sensor_types
    assert model.sensor("table_force").objtype[0] == mujoco.mjtObj.mjOBJ_SITE


def _arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Every array of a compiled model: sizes, parameters, addresses, names, mesh data."""
    return {name: value for name in dir(model)
            if not name.startswith("_") and isinstance(value := getattr(model, name), np.ndarray)}


@pytest.mark.parametrize(("shape", "piece_type"), [("square", mujoco.mjtGeom.mjGEOM_BOX),
                                                   ("l-notch", mujoco.mjtGeom.mjGEOM_MESH)])
def test_the_written_mjcf_reloads_into_the_very_model_the_simulator_runs(tmp_path, shape, piece_type):
    """`forcetrace model` writes the MjSpec as built (full precision): every array of the file's
    model is bitwise the simulated one (MuJoCo's compiled form at 6 digits would move stiffness,
    masses and the mesh hulls), for a box piece and for mesh pieces, placed off-centre."""
    from forcetrace.shapes.placement import parse_placement
    from forcetrace.sim.part import load_placed_shape

    path = tmp_path / "ws.xml"
    argv = ["--shape", shape, "--profile", "paper", "--seed", "2", "--place", "0.01,-0.01,20"]
    assert main(["model", "--mjcf", str(path), *argv]) == 0
    written = mujoco.MjModel.from_xml_path(str(path))
    placed = load_placed_shape(shape, parse_placement("0.01,-0.01,20"), profile="paper", geometry=DEFAULT_GEOMETRY)
    with Workstation.from_profile("paper", shape=placed, seed=2) as ws:
        assert ws.model.geom("object_0").type[0] == piece_type
        simulated = _arrays(ws.model)
        options = [[getattr(m.opt, k) for k in ("timestep", "integrator", "cone", "noslip_iterations")]
                   for m in (ws.model, written)]
    assert options[0] == options[1]
    reloaded = _arrays(written)
    assert simulated.keys() == reloaded.keys()
    differ = [k for k, v in simulated.items()
              if v.dtype != reloaded[k].dtype or v.tobytes() != reloaded[k].tobytes()]
    assert differ == []


def test_backlash_makes_the_tip_depend_on_the_side_it_came_from():
    from dataclasses import replace

    play = replace(Profile.named("ideal"), backlash_rad=(0.0, 0.001, 0.001, 0.0, 0.0))
    with Workstation.from_profile(play, shape=SQUARE) as ws:
        target = _inv([0.30, -0.12, 0.08], ws.nominal_geometry)
        ends = []
        for side in (-0.02, 0.02):
            ws.arm.move(_inv([0.30 + side, -0.12, 0.08 + side], ws.nominal_geometry))
            ws.arm.move(target)
            ends.append(ws.tip_true_base_m())
        assert np.linalg.norm(ends[0] - ends[1]) > 2e-4  # 0.001 rad of play on two joints: ~0.8 mm
    with Workstation.from_profile("ideal", shape=SQUARE) as ws:
        assert "_play" not in ws.mjcf()  # off by default
