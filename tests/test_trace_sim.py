"""TRACE and RETRACE on the MuJoCo workstation: the issue's acceptance figures and the paper's findings.

Each test runs whole traces (seconds each); the results are cached per (shape, profile, probe,
seed) within a test process so that several tests can look at one run.
"""

import dataclasses
from functools import lru_cache

import numpy as np
import pytest

from forcetrace.channel import MotionChannel
from forcetrace.contour import TraceStatus
from forcetrace.tracing.replay import retrace
from fakes import operator_start, scored
from forcetrace.jobs.session import retrace_waypoints
from forcetrace.shapes import load_shape, named_shapes, random_shape
from forcetrace.sim import Workstation
from forcetrace.tracing.config import PAPER_CONFIG
from forcetrace.tracing.runner import run_trace

pytestmark = pytest.mark.slow


@lru_cache(maxsize=None)
def traced(shape_spec, profile, *, probe=None, seed=0, hidden_seed=None, config=PAPER_CONFIG):
    shape = (random_shape(np.random.default_rng(hidden_seed)) if hidden_seed is not None
             else load_shape(shape_spec))
    with Workstation.from_profile(profile, shape=shape, seed=seed, probe=probe) as ws:
        outline = shape.placed(ws.table_origin_m)
        approach = operator_start(outline, ws.probe_radius_m)
        outcome = scored(run_trace(ws.arm, ws.sensor, ws.clock, probe_radius_m=ws.probe_radius_m,
                                   approach=approach, config=config, geometry=ws.nominal_geometry),
                         outline, ws.probe_radius_m)
        replay = None
        if len(outcome.result.contour):  # the trace left the arm lifted clear: go back in short steps
            paths = retrace_waypoints(outcome.result.contour, config.safe_p_base_m,
                                      ws.nominal_geometry, ws.arm.joints())
            replay = retrace(MotionChannel.of(ws), ws.clock, outcome.result.contour, **paths)
    return outcome, replay


def assert_acceptable(metrics, *, rms_mm, max_force_oz=None):
    assert metrics["closed"], metrics["message"]
    assert metrics["jams"] == 0 and metrics["unrecovered_losses"] == 0
    if max_force_oz is not None:
        assert metrics["max_force_oz"] < max_force_oz
    assert metrics["rms_error_mm"] <= rms_mm
    assert metrics["largest_gap_mm"] <= 3.0


@pytest.mark.parametrize("shape", named_shapes())
def test_every_named_shape_closes_under_the_paper_profile(shape):
    outcome, _ = traced(shape, "paper")
    assert_acceptable(outcome.metrics, rms_mm=1.5, max_force_oz=20.0)


@pytest.mark.parametrize("hidden_seed", [101, 202])
def test_shapes_nobody_has_seen_close_under_the_paper_profile(hidden_seed):
    outcome, _ = traced(None, "paper", hidden_seed=hidden_seed)
    assert_acceptable(outcome.metrics, rms_mm=1.5, max_force_oz=20.0)


@pytest.mark.parametrize("shape", ["square", "l-notch", "star"])
def test_ideal_profile_is_accurate(shape):
    # accurate to the uncompensated shrink F/K only: 0.4-0.5 mm at 10-15 oz on the ideal
    # profile's 8 N/mm probe (the stiffness the paper's fixed steps allow, eqs 76-77; it was
    # under 0.3 mm with the former 20 N/mm probe, whose steps went past the watchdog on
    # concave parts), and within the force bound everywhere
    outcome, _ = traced(shape, "ideal")
    assert_acceptable(outcome.metrics, rms_mm=0.6, max_force_oz=22.0)


def test_outline_shrinks_more_in_x_than_in_y_under_paper():
    outcome, _ = traced("square", "paper")
    m = outcome.metrics
    assert m["x_extent_error_mm"] < 0 and m["y_extent_error_mm"] < 0
    assert m["x_extent_error_mm"] < m["y_extent_error_mm"]


def test_a_stiff_probe_chatters_or_goes_unstable():
    """Paper, section 4 (iii): a hard probe "resulted in instability or chattering" (eqs 76-77).

    Both probes approach in 0.1 mm steps (at 0.6 mm the stiff one jams on first contact: one
    step past the wall is about 20 N). The compliant probe closes holding the band; the stiff
    one either jams before closing (instability) or holds the band far less often (chatter).
    """
    fine = dataclasses.replace(PAPER_CONFIG, approach_step_m=0.0001)
    compliant, _ = traced("circle", "paper", config=fine)
    stiff, _ = traced("circle", "paper", probe="stiff", config=fine)
    assert compliant.metrics["closed"] and compliant.metrics["jams"] == 0
    assert compliant.metrics["band_fraction"] > 0.95
    # unstable: it jams, or the force watchdog (forcetrace.safety) stops it before it can
    unstable = (stiff.metrics["jams"] > 0 or stiff.metrics["stopped_safely"]) and not stiff.metrics["closed"]
    chatters = stiff.metrics["reading_band_fraction"] < 0.5 * compliant.metrics["reading_band_fraction"]
    assert unstable or chatters
    assert stiff.metrics["max_force_oz"] > 1.5 * compliant.metrics["max_force_oz"]


def test_retrace_takes_at_most_six_tenths_of_the_trace_time():
    outcome, replay = traced("square", "paper")
    assert replay.completed and replay.moves == len(outcome.result.contour)
    assert replay.sim_time_s <= 0.6 * outcome.result.sim_time_s
