"""The MuJoCo workstation in contact: stiffness (eq 77), drive compliance, chatter, jamming, seams."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import shapely
from shapely.geometry import Point

from forcetrace.errors import ControllerLocked
from forcetrace.shapes import load_shape
from forcetrace.sim import Workstation
from forcetrace.sim.profile import PAPER
from forcetrace.sim.compliance import stiffness_along_n_per_m, tip_compliance_m_per_n
from forcetrace.sim.wallpush import find_contact, go_near, point_q, push
from forcetrace.units import ozf_to_newtons

SQUARE = load_shape("square")  # 50 mm, centred on the table origin (0.30, 0): faces x 0.275, y -0.025
X_WALL = np.array([0.270, 0.0, 0.02])  # 2 mm short of touching the x = 0.275 face with r = 3 mm
Y_WALL = np.array([0.30, -0.030, 0.02])  # 2 mm short of the y = -0.025 face
BAND_OZ = 7.5


def _open(profile, probe=None, shape=SQUARE):
    ws = Workstation.from_profile(profile, shape=shape, probe=probe, seed=2).__enter__()
    ws.sensor.initialise()
    ws.sensor.bias()
    return ws


@pytest.fixture(scope="module")
def ideal():
    return _open("ideal")


@pytest.fixture(scope="module")
def paper():
    return _open("paper")


@pytest.fixture(scope="module")
def paper_stiff():
    return _open("paper", "stiff")


def _contact(ws, start, direction):
    go_near(ws, start, -np.asarray(direction, dtype=float))
    return find_contact(ws, start, direction, step_m=2e-5)


@pytest.fixture(scope="module")
def paper_without_play():
    """The paper profile without its gear backlash: eq 77 models the springs, not the play."""
    return _open(dataclasses.replace(PAPER, backlash_rad=(0.0,) * 5))


@pytest.mark.parametrize("profile", ["ideal", "paper_without_play"])
def test_wall_force_follows_the_effective_stiffness_of_eq_77(profile, request):
    ws = request.getfixturevalue(profile)
    contact = _contact(ws, X_WALL, [1, 0, 0])
    predicted = stiffness_along_n_per_m(tip_compliance_m_per_n(ws.plant, ws.profile), [1, 0, 0])
    measured = push(ws, contact, [1, 0, 0], np.arange(0.0, 3.1e-4, 5e-5)).stiffness_n_per_m()
    assert measured == pytest.approx(predicted, rel=0.10)


def test_ideal_total_compliant_deflection_at_12_oz_is_under_half_a_millimetre(ideal):
    # the ideal profile's probe is the paper's 8 N/mm spring (the stiffness the paper's fixed
    # steps allow, eqs 76-77): with the stiff drives about 7.1-7.7 N/mm, 0.43-0.47 mm at 12 oz
    # (it was a fifth of a millimetre with the former 20 N/mm probe)
    contact = _contact(ideal, X_WALL, [1, 0, 0])
    k = push(ideal, contact, [1, 0, 0], np.arange(0.0, 3.1e-4, 5e-5)).stiffness_n_per_m()
    assert 0.40e-3 <= ozf_to_newtons(12.0) / k <= 0.50e-3


def _compliance_along(ws, start, direction, distances):
    """Hidden deflection per newton [m/N] along a push (commanded minus true ball centre)."""
    contact = _contact(ws, start, direction)
    samples = push(ws, contact, direction, distances)
    return np.polyfit(samples.force_n, samples.deflection_m, 1)[0], samples.force_n


def test_radial_deflection_is_at_least_twice_the_tangential_under_the_same_force(paper_stiff):
    # the arm alone (stiff probe): about 0.21 mm/N radially (shoulder, elbow, wrist pitch), 0.02
    # tangentially (the waist): pushed 1 mm radially, 0.15 mm tangentially, each past 2 N
    radial, f_x = _compliance_along(paper_stiff, X_WALL, [1, 0, 0], np.arange(0.0, 1.01e-3, 2.5e-4))
    tangential, f_y = _compliance_along(paper_stiff, Y_WALL, [0, 1, 0], [0.0, 5e-5, 1e-4, 1.5e-4])
    assert f_x.max() > 2.0 and f_y.max() > 2.0  # both pushes loaded the arm
    assert radial >= 2.0 * tangential > 0.0


def _force_change_of_a_tenth_mm_step(ws, start=X_WALL, direction=(1, 0, 0)):
    contact = _contact(ws, start, list(direction))
    samples = push(ws, contact, list(direction), [0.0, 5e-5, 1.5e-4])  # from a light preload
    return samples.force_n[2] - samples.force_n[1]


def test_a_tenth_mm_step_changes_the_force_by_less_than_the_band_with_the_compliant_probe(paper):
    assert 0.0 < _force_change_of_a_tenth_mm_step(paper) < ozf_to_newtons(BAND_OZ)
    assert 0.0 < _force_change_of_a_tenth_mm_step(paper, Y_WALL, (0, 1, 0)) < ozf_to_newtons(BAND_OZ)


def test_a_tenth_mm_step_changes_the_force_by_more_than_the_band_with_the_stiff_probe(paper_stiff):
    # across the arm the stiff probe meets the waist drive alone (about 50 N/mm: 5 N per 0.1 mm)
    assert _force_change_of_a_tenth_mm_step(paper_stiff, Y_WALL, (0, 1, 0)) > ozf_to_newtons(BAND_OZ)


def test_pushing_past_f_jam_max_locks_the_controller_until_reset():
    ws = _open("ideal")
    contact = _contact(ws, X_WALL, [1, 0, 0])
    jams = ws.jams
    with pytest.raises(ControllerLocked, match="reset"):
        ws.arm.move(point_q(ws, contact + [0.0015, 0, 0]))  # 1.5 mm: 26 N asked, 8.3 N can be had
    assert ws.jams == jams + 1
    force = ws.sensor.R_base_sensor @ ws.sensor.read().force
    assert force[0] == pytest.approx(ws.profile.jam_force_n, rel=0.15)
    with pytest.raises(ControllerLocked):
        ws.arm.joints()
    with pytest.raises(ControllerLocked):
        ws.arm.move(point_q(ws, contact - [0.002, 0, 0]))
    ws.arm.reset()
    stalled = ws.arm.joints()
    ws.arm.move(stalled)  # the set points are where it stalled: it stays (no new jam)
    ws.arm.move(point_q(ws, contact - [0.002, 0, 0]))
    assert ws.jams == jams + 1
    assert abs(ws.sensor.read().force[1]) < 0.2


def test_probe_slides_into_and_out_of_the_l_notch_inner_corner_on_the_offset_wall():
    shape = load_shape("l-notch")  # notch: x > 0, y > 0 of the table frame; inner corner at origin
    ws = _open("ideal", shape=shape)
    offset = shape.placed(ws.table_origin_m).buffer(ws.probe_radius_m, quad_segs=64).exterior
    r, press = ws.probe_radius_m, 2e-4
    go_near(ws, [0.318, r - press, 0.02], [0, 1, 0])  # in the notch, onto the y = 0 wall
    ws.arm.record_path = True
    path = [[x, r - press] for x in np.arange(0.318, 0.3 + r - press, -5e-4)]
    path += [[0.3 + r - press, y] for y in np.arange(r - press, 0.018, 5e-4)]
    distances, forces = [], []
    for xy in path:
        ws.arm.move(point_q(ws, [*xy, 0.02]))
        forces.append(np.linalg.norm(ws.sensor.read().force[:2]))
        tips = np.vstack([ws.arm.last_path_m, ws.tip_true_base_m()])[:, :2]
        distances.append(shapely.distance(shapely.points(tips), offset).max())
    forces = np.array(forces)
    assert max(distances) < 5e-5  # the ball centre never leaves the offset wall by 0.05 mm
    assert forces.min() > 1.0  # contact all the way
    assert forces.max() < 2.5 * np.median(forces)  # no spikes at the corner or the seam
    assert Point(ws.tip_true_base_m()[:2]).distance(offset) < 5e-5
