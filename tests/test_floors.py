"""The workstation's floors (`forcetrace.sim.floors`): derived from the profile, consistent with
the simulator's own compliance and with the improved algorithm's concave-corner bound."""

from __future__ import annotations

import numpy as np
import pytest

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, inverse
from forcetrace.improved.adaptive import concave_bound_m
from forcetrace.shapes import load_shape
from forcetrace.sim import Workstation
from forcetrace.sim.compliance import tip_compliance_m_per_n
from forcetrace.sim.floors import REFERENCE_POSE_M, compliance_mm_per_n, floors, setup_moves
from forcetrace.sim.profile import PAPER
from forcetrace.units import ozf_to_newtons


def test_floor_compliance_is_the_simulated_arms_within_two_percent():
    with Workstation.from_profile("paper", shape=load_shape("square"), seed=0) as ws:
        ws.plant.set_motor_rad(inverse(np.array(REFERENCE_POSE_M), DEFAULT_GEOMETRY))
        c = tip_compliance_m_per_n(ws.plant, ws.profile) * 1e3
    radial, tangential = compliance_mm_per_n(PAPER, DEFAULT_GEOMETRY)
    assert radial == pytest.approx(c[0, 0], rel=0.02)
    assert tangential == pytest.approx(c[1, 1], rel=0.02)


def test_floors_follow_the_profile():
    f = floors(PAPER, DEFAULT_GEOMETRY, move_step_s=0.2, move_setup_s=0.5, setup_moves=10)
    # force noise 0.25 oz through ~0.26 mm/N (the paper arm, radially, in series with the probe): about 0.02 mm
    assert 0.014 < f.accuracy_mm < 0.022 and f.accuracy_bound_mm > f.accuracy_mm
    k_t = 1e3 / f.c_tangential_mm_per_n  # N/m
    s = concave_bound_m(np.array([ozf_to_newtons(10.0), 0.0]), np.array([0.0, 1.0]),
                        np.diag([k_t, k_t]), float(ozf_to_newtons(19.5)))
    assert f.corner_step_mm == pytest.approx(s * 1e3, rel=1e-9)
    assert f.per_mm_s == pytest.approx((0.2 + PAPER.sensor_read_s) / f.corner_step_mm)
    assert f.time_s(100.0) == pytest.approx(f.fixed_s + 100.0 * f.per_mm_s)
    slower = floors(PAPER, DEFAULT_GEOMETRY, move_step_s=0.3, move_setup_s=0.5, setup_moves=10)
    assert slower.time_s(100.0) > f.time_s(100.0)


def test_setup_needs_few_envelope_length_moves():
    n = setup_moves(DEFAULT_GEOMETRY, safe_m=(0.22, 0.0, 0.09), start_m=(0.264, 0.0, 0.02))
    assert 6 <= n <= 14  # 0.25 m to SAFE, 44 mm over, 70 mm down, 40 mm a set point
