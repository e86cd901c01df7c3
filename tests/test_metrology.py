"""Metrology on synthetic traces: reach of the ball, symmetry, datums, uncertainty, coverage,
the two-value profile and the decision rule (fast: no simulator)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from test_inspection import BRACKET_M, PROBE_M, on_path

from forcetrace.evaluation.alignment import AlignmentError, RigidTransform
from forcetrace.evaluation.inspection import Floors, Limits, inspect_points
from forcetrace.metrology.coverage import covered_share
from forcetrace.metrology.datums import edges, parse_datums
from forcetrace.metrology.reach import unreachable
from forcetrace.metrology.symmetry import rotational_order
from forcetrace.metrology.uncertainty import CONFORMS, DOES_NOT_CONFORM, NOT_DECIDABLE, decide

SQUARE_M = np.array([[-0.02, -0.02], [0.02, -0.02], [0.02, 0.02], [-0.02, 0.02]])
L_SHAPE_M = np.array([[0, 0], [0.04, 0], [0.04, 0.015], [0.015, 0.015], [0.015, 0.04], [0, 0.04]])
"""An L: one concave 90-degree corner at (15, 15) mm."""


def gear_m(teeth: int = 10) -> np.ndarray:
    """A gear: trapezoid teeth, tips at R 24 mm, roots at R 18 mm, symmetric under 360/teeth."""
    pitch = 360.0 / teeth
    points = []
    for k in range(teeth):
        for offset, radius in ((-0.3, 0.018), (-1 / 6, 0.024), (1 / 6, 0.024), (0.3, 0.018)):
            angle = math.radians(pitch * (k + offset))
            points.append([radius * math.cos(angle), radius * math.sin(angle)])
    return np.array(points)


# --- reach -----------------------------------------------------------------------------------

def test_a_sharp_concave_corner_is_not_inspected_over_one_ball_radius_each_side():
    reach = unreachable(L_SHAPE_M, PROBE_M)
    (stretch,) = reach.as_json()
    # the ball touches both edges r from the corner: 2 r of the outline unreached, to within
    # sqrt(2 r * 1 um) = 0.055 mm at each tangent point (the closing's inside margin)
    assert reach.length_m * 1e3 == pytest.approx(2 * PROBE_M * 1e3, abs=0.12)
    ends = {tuple(np.round(stretch["start_mm"], 1)), tuple(np.round(stretch["end_mm"], 1))}
    assert ends == {(16.4, 15.0), (15.0, 16.4)}  # 15 + 1.5 mm, less the margin
    assert len(reach.pockets) == 1 and reach.pockets[0].area > 0


@pytest.mark.parametrize("outline", [SQUARE_M, BRACKET_M[:2].tolist() + [[0.036, 0.026], [0.0, 0.026]],
                                     np.column_stack([0.02 * np.cos(np.linspace(0, 6.28, 90, endpoint=False)),
                                                      0.02 * np.sin(np.linspace(0, 6.28, 90, endpoint=False))])])
def test_a_convex_nominal_is_reached_everywhere(outline):
    reach = unreachable(np.asarray(outline, float), PROBE_M)
    assert reach.length_m == 0.0 and reach.as_json() == [] and reach.pockets == ()


def test_a_slot_narrower_than_the_ball_is_not_inspected_inside():
    width, depth = 0.002, 0.010  # a 2 mm slot, 10 mm deep; the ball is 3 mm across
    slot = np.array([[0, 0], [0.04, 0], [0.04, 0.03], [0.021, 0.03], [0.021, 0.03 - depth],
                     [0.021 - width, 0.03 - depth], [0.021 - width, 0.03], [0, 0.03]])
    reach = unreachable(slot, PROBE_M)
    # both walls and the bottom (2 x 10 + 2 mm); the ball still touches the slot's mouth
    (stretch,) = reach.as_json()
    assert reach.length_m * 1e3 == pytest.approx(22.0, abs=0.01)
    assert np.allclose(stretch["start_mm"], [21.0, 30.0], atol=0.01) and np.allclose(stretch["end_mm"], [19.0, 30.0],
                                                                                         atol=0.01)


def test_a_concave_fillet_as_large_as_the_ball_is_reached():
    rho = 1.05 * PROBE_M  # fillet radius just above the ball's
    centre = np.array([0.015 + rho, 0.015 + rho])
    theta = np.linspace(-np.pi / 2, -np.pi, 60)
    arc = centre + rho * np.column_stack([np.cos(theta), np.sin(theta)])
    filleted = np.vstack([[[0, 0], [0.04, 0], [0.04, 0.015]], arc, [[0.015, 0.04], [0, 0.04]]])
    reach = unreachable(filleted, PROBE_M)
    assert reach.length_m < 1e-4  # 0.1 mm: numerical slivers at most
    sharper = unreachable(np.vstack([[[0, 0], [0.04, 0], [0.04, 0.015]], centre + 0.5 * rho * np.column_stack(
        [np.cos(theta), np.sin(theta)]) - 0.5 * rho, [[0.015, 0.04], [0, 0.04]]]), PROBE_M)
    assert sharper.length_m > 1e-3  # a fillet of half the ball's radius is not reached


# --- symmetry --------------------------------------------------------------------------------

@pytest.mark.parametrize(("outline", "order"), [(SQUARE_M, 4), (L_SHAPE_M, 1), (BRACKET_M, 1),
                                                (gear_m(10), 10), (gear_m(7), 7)])
def test_rotational_order(outline, order):
    assert rotational_order(outline) == order


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_a_gear_at_37_degrees_reads_1_degree_for_every_trace(seed):
    gear = gear_m(10)
    rng = np.random.default_rng(seed)
    placed = RigidTransform(math.radians(37.0), 0.002, -0.001)
    start = int(rng.integers(0, 400))  # each trace starts somewhere else on the part
    points = np.roll(placed.apply(on_path(gear, 400)), start, axis=0) + rng.normal(0, 2e-5, (400, 2))
    result = inspect_points(points, gear, probe_radius_m=PROBE_M)
    assert result.transform.rotation_deg == pytest.approx(1.0, abs=0.1)
    assert result.profile_m < 2e-4  # the same fit, only named by its smallest rotation


# --- fixtured inspection ---------------------------------------------------------------------

def test_fit_none_reports_a_part_off_its_fixture_the_best_fit_does_not():
    fixture = RigidTransform(0.0, -0.015, -0.012)
    off = RigidTransform(fixture.rotation_rad, fixture.dx_m + 0.0005, fixture.dy_m)  # 0.5 mm off in x
    points = off.apply(on_path(BRACKET_M, 300))
    fixtured = inspect_points(points, BRACKET_M, probe_radius_m=PROBE_M, fit="none", placement=fixture)
    best = inspect_points(points, BRACKET_M, probe_radius_m=PROBE_M)
    assert fixtured.profile_m >= 1.0e-3 - 1e-6 and not fixtured.within_tolerance
    assert best.profile_m < 1e-5 and best.within_tolerance
    assert fixtured.transform == fixture  # not moved
    assert fixtured.as_json()["fit_name"].startswith("none")


def test_datum_alignment_follows_the_datum_edges_not_the_bump():
    fixture = RigidTransform(math.radians(-40.0), 0.010, 0.005)
    points = fixture.apply(on_path(BRACKET_M, 400))
    local = fixture.inverse_apply(points)
    # material added on the edge from (36, 8) to (14, 8): the best fit tilts towards it, the
    # datum alignment on E1 (bottom) and E7 (left) does not
    bump = (local[:, 1] > 0.008) & (local[:, 1] < 0.011) & (local[:, 0] > 0.016) & (local[:, 0] < 0.034)
    local[bump, 1] += 3e-4
    points = fixture.apply(local)
    datum = inspect_points(points, BRACKET_M, probe_radius_m=PROBE_M, fit="datum", datums="E1,E7")
    assert datum.transform.rotation_deg == pytest.approx(-40.0, abs=0.005)
    assert math.hypot(datum.transform.dx_m - 0.010, datum.transform.dy_m - 0.005) < 2e-6
    assert datum.two_value_m[0] == pytest.approx(3e-4, abs=5e-6) and datum.datums == ("E1", "E7")


def test_datums_are_named_edges_and_bad_names_list_them():
    names = [edge.name for edge in edges(BRACKET_M)]
    assert names == [f"E{k}" for k in range(1, 8)]
    assert np.allclose(edges(BRACKET_M)[0].start_m, [0, 0]) and np.allclose(edges(BRACKET_M)[0].end_m, [0.036, 0])
    with pytest.raises(AlignmentError, match=r"E1 \(0,0\)-\(36,0\) mm"):
        parse_datums("E1,E9", BRACKET_M)
    with pytest.raises(AlignmentError, match="parallel"):
        parse_datums("E1,E3", BRACKET_M)
    with pytest.raises(AlignmentError, match="two edge names"):
        parse_datums("bottom", BRACKET_M)


def test_flattened_arc_chords_are_not_edges():
    circle = 0.02 * np.column_stack([np.cos(np.linspace(0, 6.28, 200, endpoint=False)),
                                     np.sin(np.linspace(0, 6.28, 200, endpoint=False))])
    assert edges(circle) == []


# --- two values, uncertainty, decision ---------------------------------------------------------

def test_two_value_profile_against_unequal_limits():
    points = on_path(BRACKET_M, 300)
    points[10:20] *= 1.0  # leave as is
    result = inspect_points(points, BRACKET_M, probe_radius_m=PROBE_M - 1e-4,  # every point 0.1 mm out
                            limits=Limits(plus_m=0.15e-3, minus_m=0.05e-3))
    out, inward = result.two_value_m
    assert out == pytest.approx(1e-4, abs=3e-6) and inward < 3e-6
    assert result.within_tolerance  # 0.1 out <= +0.15; the centred zone of the same width (0.2) also holds
    strict = inspect_points(points, BRACKET_M, probe_radius_m=PROBE_M - 1e-4, fit="none",
                            placement=RigidTransform(), limits=Limits(plus_m=0.05e-3, minus_m=0.15e-3))
    assert not strict.within_tolerance and strict.as_json()["tolerance_mm"] == pytest.approx(0.2)


@given(out=st.floats(0, 1), inward=st.floats(0, 1), plus=st.floats(0.01, 1), minus=st.floats(0.01, 1),
       u=st.floats(0, 0.5))
def test_decision_rule_is_iso_14253(out, inward, plus, minus, u):
    decision = decide(out, inward, plus_m=plus, minus_m=minus, expanded_m=u)
    if out > plus + u or inward > minus + u:
        assert decision == DOES_NOT_CONFORM
    elif out <= plus - u and inward <= minus - u:
        assert decision == CONFORMS
    else:
        assert decision == NOT_DECIDABLE
    assert decide(out, inward, plus_m=plus, minus_m=minus, expanded_m=0.0) in (CONFORMS, DOES_NOT_CONFORM)


def test_uncertainty_combines_the_floors_and_the_bootstrap_and_is_seeded():
    rng_points = np.random.default_rng(4)
    points = on_path(BRACKET_M, 300) + rng_points.normal(0, 3e-5, (300, 2))
    floors = Floors(encoder_m=1e-5, force_noise_m=2e-5, calibration_m=None)
    a, b = (inspect_points(points, BRACKET_M, probe_radius_m=PROBE_M, rng=np.random.default_rng(7), floors=floors)
            for _ in range(2))
    assert a.uncertainty_m == b.uncertainty_m  # same seed, same U
    fit = a.budget.fit_m
    assert 0.0 < fit < 2e-5  # 0.03 mm noise over 300 points moves a fit by a few um
    assert a.uncertainty_m == pytest.approx(2 * math.sqrt(1e-10 + 4e-10 + fit**2))
    assert a.as_json()["uncertainty_terms_mm"]["calibration"] is None
    none = inspect_points(points, BRACKET_M, probe_radius_m=PROBE_M, fit="none", rng=np.random.default_rng(7),
                          floors=floors)
    assert none.budget.fit_m == 0.0  # a placement given is not a fit


def test_a_deviation_within_the_uncertainty_of_the_limit_is_not_decidable():
    points = on_path(BRACKET_M, 300, offset_m=PROBE_M + 0.24e-3)  # 0.24 mm out, limit 0.25
    result = inspect_points(points, BRACKET_M, probe_radius_m=PROBE_M, fit="none", rng=np.random.default_rng(0),
                            floors=Floors(encoder_m=1e-5, force_noise_m=1e-5))
    assert result.within_tolerance and result.decision == NOT_DECIDABLE
    assert result.verdict.startswith("not decidable")


def test_coverage_of_a_trace_that_stopped_part_way():
    path = on_path(BRACKET_M, 400)
    assert covered_share(path, path) == pytest.approx(1.0)
    share = covered_share(path[:150], path)
    assert 0.33 < share < 0.42  # 150 of 400 points, and a cover distance round each end
    result = inspect_points(path[:150], BRACKET_M, probe_radius_m=PROBE_M, trace_complete=False)
    assert not result.fully_covered and result.verdict == "within tolerance where inspected"
