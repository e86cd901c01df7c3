"""Tracing a part nobody described: the start comes from the operator or the table search, and
the true outline only measures (issue 12).

Full traces run on the `ideal` profile; the search's and the runner's logic run on the plain
fake workstation (milliseconds).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Polygon, box

from fakes import FakeWorkstation
from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, forward
from forcetrace.arm.parking import BACK_OFF_M
from forcetrace.cli import main
from forcetrace.contour import TraceStatus
from forcetrace.evaluation import metrics as evaluation
from forcetrace.jobs.session import trace_and_store
from forcetrace.shapes import WORKSPACE_HALF_M, random_shape
from forcetrace.sim.faults import FaultLog, FaultPlan, FaultyArm, FaultySensor
from forcetrace.store import Library
from forcetrace.tracing.config import PAPER_CONFIG
from forcetrace.tracing.search import NOTHING_FOUND, DEFAULT_PATTERN, search_table

SRC = Path(__file__).resolve().parents[1] / "src"
ORIGIN = np.array([0.30, 0.0])
SAFE = np.asarray(PAPER_CONFIG.safe_p_base_m)
MOVERS = ("forcetrace.tracing.paper", "forcetrace.tracing.loop", "forcetrace.tracing.paper",
          "forcetrace.tracing.strategies", "forcetrace.tracing.recovery", "forcetrace.tracing.runner",
          "forcetrace.jobs.session", "forcetrace.tracing.search", "forcetrace.tracing.approach", "forcetrace.improved.algorithm",
          "forcetrace.improved.algorithm",
          "forcetrace.shell.motion", "forcetrace.shell.commands", "forcetrace.channel.channel",
          "forcetrace.shell.context", "forcetrace.safety", "forcetrace.hardware.hardware_workstation")
"""Everything that moves the arm, or decides where it goes."""


def strict(text: str):
    """json.loads that refuses NaN and infinities (RFC 8259)."""
    def refuse(name):
        raise ValueError(f"not strict JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def fake_ws(outline_base: Polygon) -> FakeWorkstation:
    ws = FakeWorkstation(outline_base, k_n_per_m=5000.0)
    ws.table_origin_m, ws.probe_radius_m, ws.nominal_geometry = ORIGIN, 0.003, DEFAULT_GEOMETRY
    return ws


# --- the truth only measures -------------------------------------------------------------------

def test_nothing_that_moves_the_arm_imports_evaluation():
    """The import graph: loading every module that moves the arm never loads `evaluation`."""
    code = ("import sys\n" + "".join(f"import {m}\n" for m in MOVERS)
            + "print(sorted(m for m in sys.modules if m in ('forcetrace.evaluation.metrics', "
              "'forcetrace.plot.data', 'forcetrace.improved.calibration') or 'truth' in m or 'metrics' in m))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"}).stdout
    loaded = eval(out)  # a printed list of names
    assert "forcetrace.evaluation.metrics" not in loaded and not [m for m in loaded if "truth" in m], loaded


def test_the_runner_session_search_and_tracer_run_with_no_truth_at_all(tmp_path, monkeypatch):
    """Poison every way into a true outline: a run that read one would raise."""
    def poisoned(*args, **kwargs):
        raise AssertionError("a true outline was read during the run")
    for name in ("probe_centre_path", "contour_metrics", "truth_metrics", "score_outcome",
                 "point_errors_m", "signed_errors_m", "largest_gap_m"):
        monkeypatch.setattr(evaluation, name, poisoned)
    monkeypatch.setattr(evaluation.Truth, "outline_base", property(poisoned))
    part = shapely.affinity.rotate(box(0.31, -0.03, 0.35, 0.0), 25, origin=(0.33, -0.015))
    ws = fake_ws(part)
    with Library.open(tmp_path / "lib.db") as library:
        outcome = trace_and_store(ws, library, approach=None, config=PAPER_CONFIG, profile="fake",
                                  algorithm="paper", probe=None, seed=0)
        record = library.trace(outcome.trace_id)
    assert outcome.result.contour.status is TraceStatus.COMPLETE, outcome.result.message
    assert outcome.metrics["start"]["from"] == "search"
    assert record.outline_table_m == [] and record.outline_base() is None  # no truth stored
    assert record.shape == "unknown" and "rms_error_mm" not in record.metrics


def test_shell_trace_from_where_the_arm_is_reports_no_accuracy_without_a_truth(tmp_path, capsys):
    from forcetrace.shell import ShellContext, commands

    ws = fake_ws(box(0.275, -0.025, 0.325, 0.025))
    ctx = ShellContext(ws=ws, shape=None, profile="fake", seed=0, db=str(tmp_path / "lib.db"))
    commands.move(ctx, "0.26 0.0 0.06")  # near the part, as the paper's operator does
    commands.trace(ctx, "1 0")
    out = capsys.readouterr().out
    assert "trace 1 of unknown: complete, closed yes" in out, out
    assert "rms" not in out


# --- the table search ----------------------------------------------------------------------------

def test_search_lanes_cover_the_table_closer_than_the_smallest_part():
    lanes = DEFAULT_PATTERN.lane_offsets_m()
    assert DEFAULT_PATTERN.half_width_m == WORKSPACE_HALF_M
    assert lanes[0] == 0.0 and np.isclose(np.max(np.abs(lanes)), WORKSPACE_HALF_M)
    assert np.max(np.diff(np.sort(lanes))) <= 0.010 + 1e-12


def test_search_of_an_empty_table_finds_nothing_and_ends_at_safe():
    ws = fake_ws(box(0.60, 0.30, 0.62, 0.32))  # nowhere near the force table
    result = search_table(ws.arm, ws.sensor, ws.clock, table_origin_m=ORIGIN, probe_radius_m=0.003, geometry=DEFAULT_GEOMETRY)
    assert result.approach is None and result.message == NOTHING_FOUND
    assert result.lanes == len(DEFAULT_PATTERN.lane_offsets_m())
    assert np.allclose(forward(ws.q, DEFAULT_GEOMETRY), SAFE, atol=1e-9)


def test_the_search_leaves_the_part_it_touched_as_every_park_does():
    """On contact the search backs off the part by parking's BACK_OFF_M along -F and lifts
    straight up to SAFE's height: the arm waits beside the part, unloaded."""
    ws = fake_ws(box(0.275, -0.025, 0.325, 0.025))
    result = search_table(ws.arm, ws.sensor, ws.clock, table_origin_m=ORIGIN, probe_radius_m=0.003, geometry=DEFAULT_GEOMETRY)
    assert result.approach is not None and result.lanes == 1
    backed = result.contact_xy_m - np.array([BACK_OFF_M, 0.0])  # the x face pushes back along -x
    assert np.allclose(forward(ws.q, DEFAULT_GEOMETRY), [*backed, SAFE[2]], atol=1e-9)
    assert np.hypot(*ws.force_base()[:2]) == 0.0


def test_a_search_that_grazes_a_part_sends_the_trace_toward_the_touched_surface():
    """The first lane (along +x at y = 0) passes 2.6 mm from the part's lower edge: the 3 mm ball
    grazes it, the force points across the lane (+y). A second pass along the lane could miss by
    the arm's play; the approach starts on the lane (swept clear) and heads for the touched point."""
    part = box(0.29, 0.0026, 0.33, 0.03)
    ws = fake_ws(part)
    result = search_table(ws.arm, ws.sensor, ws.clock, table_origin_m=ORIGIN, probe_radius_m=0.003, geometry=DEFAULT_GEOMETRY)
    approach = result.approach
    assert approach is not None and result.lanes == 1 and approach.start_xy_m[1] == pytest.approx(0.0)
    assert approach.direction_xy[1] > 0.3  # across the lane, toward the part
    ray = LineString([approach.start_xy_m, approach.start_xy_m + 0.02 * approach.direction_xy])
    assert ray.intersects(part.buffer(0.002))  # 1 mm deeper than the graze: no miss by play
    lane = LineString([approach.start_xy_m, approach.start_xy_m + np.array([0.05, 0.0])])
    assert not lane.intersects(part.buffer(0.002))
    head_on = fake_ws(box(0.29, -0.02, 0.33, 0.03))  # the same part met face first: along the lane
    met = search_table(head_on.arm, head_on.sensor, head_on.clock, table_origin_m=ORIGIN, probe_radius_m=0.003,
                       geometry=DEFAULT_GEOMETRY).approach
    assert met is not None and np.allclose(met.direction_xy, [1.0, 0.0])


def test_a_search_that_jams_on_the_part_backs_off_it_and_ends_at_safe():
    """A stiff probe: the search's first touch saturates the drives (lock-up). The stop resets
    the controller, reads the force it is now pressed with, backs off along it and goes to
    SAFE; it does not lift straight up along the wall into a second jam."""
    ws = FakeWorkstation(box(0.275, -0.025, 0.325, 0.025), k_n_per_m=1e6)  # 0.6 mm step: 600 N
    ws.table_origin_m, ws.probe_radius_m, ws.nominal_geometry = ORIGIN, 0.003, DEFAULT_GEOMETRY
    result = search_table(ws.arm, ws.sensor, ws.clock, table_origin_m=ORIGIN, probe_radius_m=0.003, geometry=DEFAULT_GEOMETRY)
    assert result.aborted and result.approach is None
    assert result.message.startswith("search stopped") and result.message.endswith("the arm is at SAFE")
    assert not ws.locked and np.allclose(forward(ws.q, DEFAULT_GEOMETRY), SAFE, atol=1e-9)
    assert np.hypot(*ws.force_base()[:2]) == 0.0


@pytest.mark.parametrize("at_move", [3, 40, 120], ids=["to-safe", "descent", "lane"])
def test_a_lock_up_in_the_search_is_reset_and_the_search_goes_on(at_move):
    """A controller that locks up once with nothing pressed (on the way to SAFE, before the
    sensor is initialised; on the way down; along a lane) is reset and sent the set point
    again: the search finds the part exactly as without the fault and counts the lock-up."""
    part = box(0.275, -0.025, 0.325, 0.025)
    reference_ws = fake_ws(part)
    reference = search_table(reference_ws.arm, reference_ws.sensor, reference_ws.clock,
                             table_origin_m=ORIGIN, probe_radius_m=0.003, geometry=DEFAULT_GEOMETRY)
    ws, log = fake_ws(part), FaultLog()
    arm = FaultyArm(ws.arm, np.random.default_rng(0), log, plan=FaultPlan(lockups=1, window=(at_move, at_move + 1)))
    result = search_table(arm, ws.sensor, ws.clock, table_origin_m=ORIGIN, probe_radius_m=0.003, geometry=DEFAULT_GEOMETRY)
    assert log["lockup"] == 1
    assert result.faults == {"lockup": 1} and result.as_dict()["faults_detected"] == {"lockup": 1}
    assert result.approach is not None and np.array_equal(result.contact_xy_m, reference.contact_xy_m)
    assert result.moves == reference.moves
    assert np.hypot(*ws.force_base()[:2]) == 0.0


def test_a_spike_in_the_search_is_no_contact():
    """A one-reading spike of 30 oz along a lane in free air is re-read by the fault monitor and
    dropped: the search touches the part where it would have without it, and counts the spike."""
    part = box(0.275, -0.025, 0.325, 0.025)
    reference_ws = fake_ws(part)
    reference = search_table(reference_ws.arm, reference_ws.sensor, reference_ws.clock,
                             table_origin_m=ORIGIN, probe_radius_m=0.003, geometry=DEFAULT_GEOMETRY)
    ws, log = fake_ws(part), FaultLog()
    sensor = FaultySensor(ws.sensor, ("spike",), np.random.default_rng(1), log,
                          plan=FaultPlan(spikes=1, window=(2, 3)))
    result = search_table(ws.arm, sensor, ws.clock, table_origin_m=ORIGIN, probe_radius_m=0.003, geometry=DEFAULT_GEOMETRY)
    assert log["spike"] == 1 and result.faults == {"spike": 1}
    assert np.array_equal(result.contact_xy_m, reference.contact_xy_m)


def test_a_search_stopped_on_its_way_down_sends_no_lower_set_point_and_ends_at_safe():
    """The search asks the abort poll before every set point: stopped after the first set point
    of its descent from SAFE to the tracing height, it goes no lower, lifts and goes to SAFE."""
    ws = fake_ws(box(0.275, -0.025, 0.325, 0.025))
    down_m: list[float] = []  # heights of the set points sent after the sensor was biased at SAFE
    move = ws.arm.move

    def recording(q):
        if ws.sensor.ready:
            down_m.append(float(forward(q, DEFAULT_GEOMETRY)[2]))
        move(q)
    ws.arm.move = recording
    result = search_table(ws.arm, ws.sensor, ws.clock, table_origin_m=ORIGIN, probe_radius_m=0.003,
                          should_abort=lambda: any(z < SAFE[2] - 1e-9 for z in down_m), geometry=DEFAULT_GEOMETRY)
    assert result.aborted and result.approach is None and "aborted by the user" in result.message
    first_down = next(z for z in down_m if z < SAFE[2] - 1e-9)
    assert min(down_m) == first_down == pytest.approx(SAFE[2] - 0.005, abs=1e-6)  # one 5 mm step
    assert np.allclose(forward(ws.q, DEFAULT_GEOMETRY), SAFE, atol=1e-9)


# --- the command line ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def hidden(tmp_path_factory) -> tuple[Path, Polygon]:
    """A random part saved as a file, and its outline placed by PLACE in the base frame,
    computed here independently of forcetrace's placement code."""
    shape = random_shape(np.random.default_rng(4))
    path = tmp_path_factory.mktemp("hidden") / "part.json"
    path.write_text(json.dumps({"name": "hidden", "outline": shape.vertices_m.tolist()}))
    a = math.radians(PLACE[2])
    xy = shape.vertices_m @ np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
    return path, Polygon(xy + ORIGIN + np.array(PLACE[:2]))


PLACE = (0.014, -0.021, 35.0)


def independent_rms_mm(db: Path, trace_id: int, outline_base: Polygon, radius_m: float) -> float:
    with Library.open(db, readonly=True) as library:
        p_xy = library.contour(trace_id).p_base_m[:, :2]
    path = LineString(outline_base.buffer(radius_m, quad_segs=256).exterior.coords)
    d = np.array([path.distance(shapely.Point(p)) for p in p_xy])
    return float(np.sqrt(np.mean(d**2)) * 1e3)


def run_trace_cli(capsys, *args: str) -> tuple[int, dict]:
    code = main(["trace", "--json", *args])
    return code, strict(capsys.readouterr().out.strip().splitlines()[-1])


@pytest.mark.slow
def test_a_hidden_placed_part_is_found_by_the_search_and_traced_to_closure(tmp_path, capsys, hidden):
    path, outline = hidden
    db = tmp_path / "lib.db"
    code, report = run_trace_cli(capsys, "--shape", str(path), "--place", ",".join(map(str, PLACE)),
                                 "--db", str(db))
    assert code == 0 and report["closed"] and report["jams"] == 0, report["message"]
    assert report["start"]["from"] == "search" and report["truth"] == "hidden"
    # the paper's algorithm does not compensate: the shrink F/K is 0.4-0.5 mm at 10-15 oz on the
    # ideal profile's 8 N/mm probe (the stiffness the paper's steps allow, eqs 76-77)
    assert report["rms_error_mm"] <= 0.6 and report["largest_gap_mm"] <= 3.0
    # the reported rms is the distance to the placed outline, measured independently (0.005 mm)
    rms = independent_rms_mm(db, report["trace_id"], outline, report["probe_radius_m"])
    assert report["rms_error_mm"] == pytest.approx(rms, abs=0.005)


@pytest.mark.slow
def test_from_an_operator_start_without_a_truth_every_metric_is_null(tmp_path, capsys, hidden):
    path, outline = hidden
    x_min, y_mid = outline.bounds[0], outline.centroid.y
    db = tmp_path / "lib.db"
    code, report = run_trace_cli(capsys, "--shape", str(path), "--place", ",".join(map(str, PLACE)),
                                 "--start", f"{x_min - 0.01},{y_mid}", "--toward", "1,0",
                                 "--truth", "none", "--db", str(db), "--plot", str(tmp_path / "p.png"))
    assert code == 0 and report["closed"], report["message"]
    assert report["start"] == {"from": "operator", "start_xy_m": [x_min - 0.01, y_mid], "toward": [1.0, 0.0]}
    assert report["truth"] is None
    assert all(report[k] is None for k in evaluation.TRUTH_FIELDS)
    with Library.open(db, readonly=True) as library:
        assert library.trace(report["trace_id"]).outline_table_m == []
    assert independent_rms_mm(db, report["trace_id"], outline, report["probe_radius_m"]) <= 0.6
    assert (tmp_path / "p.png").stat().st_size > 0


def test_a_start_pointing_away_is_exit_1_strict_json_no_points_arm_safe(tmp_path, capsys):
    from forcetrace.tracing.approach import approach_from
    from forcetrace.tracing.runner import run_trace

    code, report = run_trace_cli(capsys, "--shape", "square", "--start", "0.24,0", "--toward=-1,0",
                                 "--db", str(tmp_path / "lib.db"))
    assert code == 1 and report["points"] == 0 and not report["closed"]
    assert "no contact" in report["message"]
    ws = fake_ws(box(0.275, -0.025, 0.325, 0.025))
    outcome = run_trace(ws.arm, ws.sensor, ws.clock, probe_radius_m=0.003,
                        approach=approach_from((0.24, 0.0), (-1.0, 0.0), table_origin_m=ORIGIN), geometry=DEFAULT_GEOMETRY)
    assert len(outcome.result.contour) == 0
    assert np.hypot(*ws.force_base()[:2]) == 0.0 and forward(ws.q, DEFAULT_GEOMETRY)[2] >= SAFE[2] - 1e-9  # lifted


def test_shape_over_serial_is_exit_2_with_the_exact_message(tmp_path, capsys):
    code = main(["trace", "--shape", "square", "--robot", "serial:/dev/null", "--db", str(tmp_path / "l.db")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err == ["forcetrace: error: the object on a real table is not named; use "
                                 "--truth to measure against a known outline"]
    assert not (tmp_path / "l.db").exists()
