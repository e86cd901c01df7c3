"""The paper's tracing algorithm on the plain reference workstation (tests/fakes.py).

These check the algorithm's logic in milliseconds; the MuJoCo workstation is tested in
test_trace_sim.py.
"""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from shapely import affinity
from shapely.geometry import Polygon, box

from fakes import FakeWorkstation
from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, forward
from forcetrace.channel import MotionChannel
from forcetrace.contour import TraceStatus
from forcetrace.evaluation.metrics import contour_metrics
from forcetrace.hardware.interfaces import ForceSensor
from forcetrace.tracing.config import PAPER_CONFIG
from forcetrace.tracing.replay import retrace
from forcetrace.tracing.runner import band_fraction
from forcetrace.tracing.paper import (
    bisect_towards,
    paper_step_sensor_frame,
    right_angle_step,
    trace,
)

SQUARE = affinity.translate(box(-0.025, -0.025, 0.025, 0.025), 0.30, 0.0)
L_NOTCH = affinity.translate(
    Polygon([(-0.025, -0.025), (0.025, -0.025), (0.025, 0.0), (0.0, 0.0), (0.0, 0.025), (-0.025, 0.025)]),
    0.30, 0.0)
START, DIRECTION = (0.30 - 0.036, 0.001), (1.0, 0.0)
forces = st.tuples(st.floats(-50, 50), st.floats(-50, 50)).filter(lambda f: np.hypot(*f) > 1e-3)


@given(forces)
def test_step_is_at_right_angles_to_the_force_and_dr_long(f_xy):
    step = right_angle_step(np.array(f_xy), 0.0005)
    assert abs(np.dot(step, f_xy)) < 1e-12 * np.hypot(*f_xy)
    assert np.isclose(np.linalg.norm(step), 0.0005, rtol=1e-12)
    assert step[0] * f_xy[1] - step[1] * f_xy[0] > 0  # force (object) on the left: the probe goes "to the right"


@given(forces)
def test_printed_eqs_72_73_in_the_swapped_sensor_frame_are_the_same_move(f_xy):
    f_base = np.array([*f_xy, 0.0])
    f_sensor = ForceSensor.R_base_sensor.T @ f_base
    assert np.allclose(paper_step_sensor_frame(f_sensor, 1.0), right_angle_step(f_base, 1.0), atol=1e-12)


def test_bisection_halves_the_angle():
    d = bisect_towards(np.array([1.0, 0.0]), np.array([0.0, 1.0]))
    assert np.allclose(d, [np.sqrt(0.5), np.sqrt(0.5)], atol=1e-12)
    assert np.isclose(np.degrees(np.arctan2(*bisect_towards(d, np.array([0.0, 1.0]))[::-1])), 67.5)


@pytest.mark.parametrize("outline", [SQUARE, L_NOTCH], ids=["square", "l-notch"])
def test_closes_round_convex_and_concave_outlines(outline):
    ws = FakeWorkstation(outline, k_n_per_m=5000.0)
    recorded = []
    result = trace(ws.arm, ws.sensor, ws.clock, start_xy_m=START, approach_dir_xy=DIRECTION,
                   on_point=recorded.append, geometry=DEFAULT_GEOMETRY)
    assert result.contour.status is TraceStatus.COMPLETE, result.message
    assert len(recorded) == len(result.contour)
    assert result.events["unrecovered_loss"] == 0 and result.events["jam"] == 0
    # the arm is not left pressing on the part: backed off and lifted to SAFE's height
    assert np.hypot(*ws.force_base()[:2]) == 0.0
    assert forward(ws.q, DEFAULT_GEOMETRY)[2] == pytest.approx(PAPER_CONFIG.safe_p_base_m[2], abs=1e-6)
    m = contour_metrics(result.contour, outline_base=outline, probe_radius_m=0.003)
    # exact kinematics: the only error is the spring deflection F/K, 10-15 oz at 5 N/mm
    assert -0.85 < m.mean_signed_error_mm < -0.5
    assert m.largest_gap_mm < 1.0
    assert band_fraction(result.contour.f_base_n, f_low_n=PAPER_CONFIG.f_band_low_n,
                         f_high_n=PAPER_CONFIG.f_jam_n) > 0.9


def sent_set_points(ws: FakeWorkstation) -> list[np.ndarray]:
    """Every joint set point ws.arm is sent from now on, in order (the list grows as it moves)."""
    sent: list[np.ndarray] = []
    move = ws.arm.move

    def recording(q):
        sent.append(np.array(q, dtype=float))
        move(q)
    ws.arm.move = recording
    return sent


def test_an_abort_between_two_set_points_of_one_point_is_honoured_before_the_next():
    """A stop asked for when a corner's step has lost contact sends none of the bisection's
    set points that would regain it: the trace is aborted with the points recorded so far, then
    backed off and lifted (only those parking set points follow, none of them lower)."""
    sharp = dict(probe_radius_m=0.0001, k_n_per_m=5000.0)  # sharp corners lose contact
    plain = FakeWorkstation(SQUARE, **sharp)
    sent = sent_set_points(plain)
    at_loss, at_record = [], []
    trace(plain.arm, plain.sensor, plain.clock, start_xy_m=START, approach_dir_xy=DIRECTION,
          on_point=lambda point: at_record.append(len(sent)),
          on_event=lambda kind, t_s, detail: kind == "loss" and at_loss.append(len(sent)), geometry=DEFAULT_GEOMETRY)
    points_before = sum(n <= at_loss[0] for n in at_record)
    assert at_record[points_before] - at_loss[0] >= 2  # that point takes more set points

    ws = FakeWorkstation(SQUARE, **sharp)
    sent = sent_set_points(ws)
    asked: list[int] = []
    result = trace(ws.arm, ws.sensor, ws.clock, start_xy_m=START, approach_dir_xy=DIRECTION,
                   on_event=lambda kind, t_s, detail: kind == "loss" and asked.append(len(sent)),
                   should_abort=lambda: bool(asked), geometry=DEFAULT_GEOMETRY)
    assert asked == at_loss[:1]  # the same trace up to the request
    assert result.contour.status is TraceStatus.ABORTED and "aborted" in result.message
    assert len(result.contour) == points_before  # every point recorded before the stop kept
    assert result.moves == asked[0]  # the tracer sent nothing after it (the park is not counted)
    z_m = np.array([forward(q, DEFAULT_GEOMETRY)[2] for q in sent[asked[0] - 1:]])
    assert np.all(np.diff(z_m) >= -1e-9)  # then only the park: off the object, then up
    assert z_m[-1] == pytest.approx(PAPER_CONFIG.safe_p_base_m[2], abs=1e-6)
    assert np.hypot(*ws.force_base()[:2]) == 0.0


def test_no_object_in_the_way_fails_with_a_message():
    ws = FakeWorkstation(SQUARE)
    result = trace(ws.arm, ws.sensor, ws.clock, start_xy_m=START, approach_dir_xy=(-1.0, 0.0), geometry=DEFAULT_GEOMETRY)
    assert result.contour.status is TraceStatus.FAILED
    assert "no contact" in result.message


def test_a_jam_stops_the_trace_and_is_counted():
    ws = FakeWorkstation(SQUARE, f_jam_max_n=1.5)  # jams as soon as it touches
    result = trace(ws.arm, ws.sensor, ws.clock, start_xy_m=START, approach_dir_xy=DIRECTION, geometry=DEFAULT_GEOMETRY)
    assert result.contour.status is TraceStatus.FAILED
    assert result.events["jam"] == 1 and "locked" in result.message
    assert not ws.locked and np.hypot(*ws.force_base()[:2]) < 1.5  # reset and backed off


def test_sharp_corners_lose_contact_and_recover_by_bisection():
    ws = FakeWorkstation(SQUARE, probe_radius_m=0.0001, k_n_per_m=5000.0)
    result = trace(ws.arm, ws.sensor, ws.clock, start_xy_m=START, approach_dir_xy=DIRECTION, geometry=DEFAULT_GEOMETRY)
    assert result.contour.status is TraceStatus.COMPLETE, result.message
    assert result.events["loss"] >= 2  # sharp corners cost contact (not every one: it depends on where a step lands)
    assert result.events["recovery"] == result.events["loss"]


def test_retrace_replays_the_joint_angles_in_less_time():
    ws = FakeWorkstation(SQUARE)
    result = trace(ws.arm, ws.sensor, ws.clock, start_xy_m=START, approach_dir_xy=DIRECTION, geometry=DEFAULT_GEOMETRY)
    replay = retrace(MotionChannel.of(ws), ws.clock, result.contour)
    assert replay.completed and replay.moves == len(result.contour)
    assert np.allclose(ws.q, result.contour.q_rad[-1])
    assert replay.sim_time_s < result.sim_time_s  # no sensor reads, no band corrections
