"""The trace measures the effective stiffness of arm and probe and applies the paper's chatter
test (section 4 (iii), eqs 76-77): K x the smallest move against the band's width."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json

import numpy as np
import pytest

from fakes import operator_start
from forcetrace.cli import main
from forcetrace.shapes import load_shape
from forcetrace.sim import Workstation
from forcetrace.tracing.approach import Approach
from forcetrace.tracing.config import PAPER_CONFIG
from forcetrace.tracing.runner import run_trace
from forcetrace.tracing.stiffness import StiffnessGauge, chatter_predicted
from forcetrace.units import ozf_to_newtons


def _press(gauge: StiffnessGauge, k_n_per_m: float, depths_m, *, rng=None, noise_n=0.0,
           normal=(1.0, 0.0), wall_m=0.0) -> None:
    """Readings of a linear spring wall at x = wall_m along `normal`, set points at depths."""
    n = np.asarray(normal) / np.hypot(*normal)
    for depth in depths_m:
        f = k_n_per_m * max(depth - wall_m, 0.0) * n
        if rng is not None:
            f = f + rng.normal(0.0, noise_n, 2)
        gauge.observe(depth * n, np.array([*f, 0.0]))


def test_band_moves_along_the_force_measure_the_stiffness_through_noise():
    rng = np.random.default_rng(1)
    gauge = StiffnessGauge(PAPER_CONFIG)
    depths = 0.0005 + 0.00006 * np.array([0, 1, 2, 1, 0, 1, 0, -1, 0, 1, 2, 1])
    _press(gauge, 7000.0, depths, rng=rng, noise_n=0.07)  # the paper profile's noise per axis
    assert gauge.stiffness_n_per_m == pytest.approx(7000.0, rel=0.15)
    assert not gauge.is_lower_bound and chatter_predicted(gauge.stiffness_n_per_m, PAPER_CONFIG) is False


def test_the_step_into_contact_is_a_lower_bound_and_tangential_moves_are_no_sample():
    gauge = StiffnessGauge(PAPER_CONFIG)
    _press(gauge, 50000.0, [0.0, 0.0006 - 0.0001], wall_m=0.0004)  # 0.6 mm step, 0.1 mm into it
    assert gauge.is_lower_bound and gauge.stiffness_n_per_m == pytest.approx(50000.0 * 0.0001 / 0.0005)
    sliding = StiffnessGauge(PAPER_CONFIG)
    for i in range(6):  # along a wall (normal x), the force wandering: no stiffness from that
        sliding.observe(np.array([0.0005, 0.0004 * i]), np.array([3.0 + 0.3 * (i % 2), 0.0, 0.0]))
    assert sliding.stiffness_n_per_m is None


def test_only_the_first_contact_bounds_the_stiffness():
    """A contact regained after a loss by a step along the face (into a corner: the penetration
    grows by more than the move's normal component) gives no bound; the first contact's bound
    stands, and a regained contact by a move along the normal still raises it."""
    gauge = StiffnessGauge(PAPER_CONFIG)
    _press(gauge, 30000.0, [0.0, 0.0005], wall_m=0.0004)  # first contact: 3 N over 0.5 mm
    first = gauge.stiffness_n_per_m
    gauge.observe(np.array([0.0004, 0.001]), np.array([0.05, 0.0, 0.0]))  # lost at a corner
    gauge.observe(np.array([0.0005, 0.0014]), np.array([2.5, 0.0, 0.0]))  # along the face
    assert first == pytest.approx(6000.0) and gauge.stiffness_n_per_m == pytest.approx(first)
    gauge.observe(np.array([0.0004, 0.0014]), np.array([0.05, 0.0, 0.0]))  # lost again
    gauge.observe(np.array([0.0005, 0.0014]), np.array([2.0, 0.0, 0.0]))  # straight back in
    assert gauge.stiffness_n_per_m == pytest.approx(19500.0)


def test_chatter_is_predicted_when_the_smallest_move_changes_the_force_by_more_than_the_band():
    band_n = PAPER_CONFIG.f_jam_n - PAPER_CONFIG.f_band_low_n
    assert band_n == pytest.approx(float(ozf_to_newtons(5.0)))
    edge = band_n / PAPER_CONFIG.band_step_m  # about 23 N/mm with the 0.06 mm band step
    assert chatter_predicted(0.99 * edge, PAPER_CONFIG) is False
    assert chatter_predicted(1.01 * edge, PAPER_CONFIG) is True
    assert chatter_predicted(None, PAPER_CONFIG) is None


@pytest.mark.slow
def test_a_stiff_probe_across_the_arm_chatters_and_the_trace_says_so():
    fine = dataclasses.replace(PAPER_CONFIG, approach_step_m=0.0001)  # as the paper's lab did
    shape = load_shape("circle")
    with Workstation.from_profile("paper", shape=shape, seed=0, probe="stiff") as ws:
        # across the arm (+y), where the stiff probe on the paper's arm is stiff: radially its
        # three compliant drives leave it about 4.7 N/mm, under the 23 N/mm edge
        outline = shape.placed(ws.table_origin_m)
        approach = Approach(start_xy_m=np.array([outline.centroid.x, outline.bounds[1] - 0.011]),
                            direction_xy=np.array([0.0, 1.0]))
        m = run_trace(ws.arm, ws.sensor, ws.clock, probe_radius_m=ws.probe_radius_m, approach=approach,
                      config=fine, geometry=ws.nominal_geometry).metrics
    assert m["chatter_predicted"] is True and m["chatter_flips"] >= 10
    assert m["stiffness_n_per_mm"] > 23.0  # the stiff probe across the paper's arm: about 32-50 N/mm
    if m["closed"]:  # it may close, chattering all the way round (the paper's Figure 15)
        assert "the force chattered" in m["message"] and "narrower than stiffness x motion" in m["message"]
    else:
        assert "the force chatters (paper, eqs 76-77)" in m["message"] and "compliant" in m["message"]


@pytest.mark.slow
def test_trace_json_reports_the_measured_stiffness_and_no_chatter_with_the_compliant_probe(tmp_path):
    disc = tmp_path / "disc.json"
    disc.write_text(json.dumps({"name": "disc", "circle": {"radius": 0.006}}))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["trace", "--shape", str(disc), "--db", str(tmp_path / "t.db"), "--json", "--quiet"])
    report = json.loads(out.getvalue().strip().splitlines()[-1])
    assert code == 0 and report["closed"]
    # the ideal profile: the 8 N/mm probe in series with the drive trains, about 7.7 N/mm
    assert 6.0 < report["stiffness_n_per_mm"] < 9.5 and report["chatter_predicted"] is False
    assert "chatter" not in report["message"]


def test_a_step_into_an_oblique_face_still_bounds_the_stiffness():
    gauge = StiffnessGauge(PAPER_CONFIG)
    n = np.array([np.cos(1.2), np.sin(1.2)])  # the face's normal 69 deg from the approach (x)
    for x_m in (0.0, 0.0006):
        depth = max(float(np.array([x_m, 0.0]) @ n) - 0.0001, 0.0)
        gauge.observe(np.array([x_m, 0.0]), np.array([*(20000.0 * depth * n), 0.0]))
    assert gauge.is_lower_bound and 5000.0 < gauge.stiffness_n_per_m <= 20000.0
