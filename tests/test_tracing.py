"""The one tracing loop: every motion, recoveries and the park included, goes through the
algorithm's kinematics (tests/fakes.py workstation, milliseconds)."""

from dataclasses import replace

import numpy as np
import pytest
from shapely import affinity
from shapely.geometry import box

from fakes import FakeWorkstation
from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, forward, inverse
from forcetrace.contour import TraceStatus
from forcetrace.errors import ControllerLocked
from forcetrace.hardware.interfaces import Arm
from forcetrace.tracing.loop import run_algorithm
from forcetrace.tracing.paper import paper_algorithm

SQUARE = affinity.translate(box(-0.02, -0.02, 0.02, 0.02), 0.30, 0.0)
START, DIRECTION = (0.30 - 0.031, 0.001), (1.0, 0.0)
OFFSET_M = np.array([0.0004, -0.0003, 0.0])  # a "calibration" that differs from the nominal arm


class ShiftedKinematics:
    """Commands inverse(p + OFFSET, DEFAULT_GEOMETRY) and measures forward(q, DEFAULT_GEOMETRY) - OFFSET; keeps every command."""

    def __init__(self) -> None:
        self.commanded: list[np.ndarray] = []

    def command(self, p_base_m: np.ndarray) -> np.ndarray:
        q = inverse(np.asarray(p_base_m, float) + OFFSET_M, DEFAULT_GEOMETRY)
        self.commanded.append(q)
        return q

    def measure(self, q_rad: np.ndarray) -> np.ndarray:
        return forward(q_rad, DEFAULT_GEOMETRY) - OFFSET_M


class LockingArm(Arm):
    """The fake arm, locking up (without moving) on the given move numbers; logs what it did."""

    def __init__(self, arm: Arm, lock_on: set[int]) -> None:
        self.inner, self.lock_on, self.log = arm, lock_on, []
        self.moves = 0

    def move(self, q):
        self.moves += 1
        if self.moves in self.lock_on:
            self.log.append(("locked", None))
            raise ControllerLocked("injected lock-up")
        self.log.append(("move", np.array(q, float)))
        self.inner.move(q)

    def joints(self):
        return self.inner.joints()

    def reset(self):
        self.log.append(("reset", None))
        self.inner.reset()


def test_recoveries_and_the_park_use_the_algorithms_kinematics():
    ws = FakeWorkstation(SQUARE)
    kinematics = ShiftedKinematics()
    algorithm = replace(paper_algorithm(geometry=DEFAULT_GEOMETRY), kinematics=kinematics)
    arm = LockingArm(ws.arm, lock_on={60, 200})
    initialised = []
    sensor_initialise = ws.sensor.initialise
    ws.sensor.initialise = lambda: (initialised.append(arm.moves), sensor_initialise())[1]
    result = run_algorithm(algorithm, arm, ws.sensor, ws.clock, start_xy_m=np.array(START),
                           approach_dir_xy=np.array(DIRECTION))
    assert result.contour.status is TraceStatus.COMPLETE, result.message
    assert result.events["fault:lockup"] == 2
    after_safe = [entry for entry in arm.log[initialised[0]:] if entry[0] == "move"]
    commanded = np.array(kinematics.commanded)
    for _, q in after_safe:  # every set point after the SAFE travel is one the kinematics made
        assert np.min(np.max(np.abs(commanded - q), axis=1)) == 0.0
    recovery = [arm.log[i + 1][1] for i, entry in enumerate(arm.log) if entry[0] == "reset"
                and arm.log[i + 1][0] == "move"]
    assert len(recovery) >= 2  # the move back to the last good point after each lock-up ...
    nominal = [inverse(forward(q, DEFAULT_GEOMETRY) - OFFSET_M, DEFAULT_GEOMETRY) for q in recovery]
    assert all(np.max(np.abs(q - n)) > 1e-4 for q, n in zip(recovery, nominal))  # ... not nominal
    # the park ends lifted to SAFE's height where the kinematics measures the probe
    assert np.isclose(kinematics.measure(ws.arm.joints())[2], algorithm.config.safe_p_base_m[2], atol=1e-9)


def test_an_improved_trace_is_one_trace_whose_stored_points_are_the_scored_ones(tmp_path):
    from functools import partial

    from shapely.geometry import Point

    from fakes import operator_start
    from forcetrace.evaluation.metrics import Truth, score_outcome
    from forcetrace.evaluation.metrics import contour_metrics
    from forcetrace.improved.algorithm import improved_algorithm
    from forcetrace.jobs.session import trace_and_store
    from forcetrace.store import Library

    outline = Point(0.30, 0.0).buffer(0.02, quad_segs=64)
    ws = FakeWorkstation(outline, k_n_per_m=5000.0)
    truth = Truth("disc", outline, (0.0, 0.0))
    with Library.open(tmp_path / "lib.db") as library:
        outcome = trace_and_store(ws, library, approach=operator_start(outline), algorithm=improved_algorithm(geometry=DEFAULT_GEOMETRY),
                                  profile="fake", probe=None, seed=0, shape="disc",
                                  measure=partial(score_outcome, truth=truth, probe_radius_m=0.003))
        stored = library.contour(outcome.trace_id)
        record = library.trace(outcome.trace_id)
    result = outcome.result
    assert result.recorded is not None and record.algorithm == "improved"
    assert np.array_equal(stored.p_base_m, result.contour.p_base_m)  # the compensated points ...
    assert np.array_equal(stored.q_rad, result.recorded.q_rad)  # ... with the joints as recorded
    rms = contour_metrics(stored, outline_base=outline, probe_radius_m=0.003).rms_error_mm
    assert rms == pytest.approx(outcome.metrics["rms_error_mm"], abs=1e-12)
    assert outcome.metrics["raw_rms_error_mm"] > 5 * rms  # the recorded points shrink by F / k
