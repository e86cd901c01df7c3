"""`forcetrace analyze`: the paper's error kinds on a stored trace, against synthetic traces
whose shrink, bend, jaggedness and chatter are known."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from forcetrace.analysis.findings import analyse, moving_mean
from forcetrace.cli import main
from forcetrace.contour import Contour, ContourPoint, TraceStatus
from forcetrace.evaluation.metrics import probe_centre_path
from forcetrace.store import Library
from forcetrace.tracing.chatter import ChatterWatch, count_flips, flip_indices

PROBE_M = 0.0015
ORIGIN_M = (0.25, 0.0)
SIDE_M = 0.04
BAND_N = (1.39, 4.17)
COMPLIANCE_MM_PER_N = 0.15


def square_path(n: int) -> np.ndarray:
    """n points evenly round the true probe-centre path of a 40 mm square (the square offset by
    the probe radius: round corners), (n, 2) [m] in the table frame."""
    half = SIDE_M / 2
    path = probe_centre_path(Polygon([(-half, -half), (half, -half), (half, half), (-half, half)]), PROBE_M)
    s = np.linspace(0.0, path.length, n, endpoint=False)
    return shapely.get_coordinates(shapely.line_interpolate_point(path, s))


def synthetic(*, n: int = 800, shrink_x_m: float = 0.0, bend_m: float = 0.0, seed: int = 0,
              force_jitter_n: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Table-frame points (n, 2) [m] and |F| (n,) [N]: the square's path shrunk in x, its
    bottom side bowed in by bend_m (a half sine), each point pressed in by its force x compliance."""
    rng = np.random.default_rng(seed)
    xy = square_path(n)
    xy[:, 0] *= 1.0 - shrink_x_m / (SIDE_M + 2 * PROBE_M)
    half = SIDE_M / 2
    bottom = (xy[:, 1] < 0.0) & (np.abs(xy[:, 0]) < half)  # the bottom side, bowed inwards
    xy[bottom, 1] += bend_m * np.sin(np.pi * (xy[bottom, 0] + half) / SIDE_M)
    force = 3.4 + rng.normal(0.0, force_jitter_n, n)  # mid-band (2.78-4.17 N)
    tangent = np.roll(xy, -1, axis=0) - np.roll(xy, 1, axis=0)
    inward = np.column_stack([tangent[:, 1], -tangent[:, 0]]) / np.linalg.norm(tangent, axis=1)[:, None]
    inward *= np.sign(np.sum(inward * -xy, axis=1))[:, None]  # the path normal, towards the centre
    xy = xy + inward * ((force - force.mean()) * COMPLIANCE_MM_PER_N * 1e-3)[:, None]
    return xy, force


def contour_of(xy_table: np.ndarray, force: np.ndarray) -> Contour:
    contour = Contour(status=TraceStatus.COMPLETE)
    for i, (xy, f) in enumerate(zip(xy_table, force, strict=True)):
        p = np.array([xy[0] + ORIGIN_M[0], xy[1] + ORIGIN_M[1], 0.02])
        contour.append(ContourPoint(np.zeros(5), p, np.array([f, 0.0, 0.0]), 0.25 * i))
    return contour


def truth_base() -> Polygon:
    half = SIDE_M / 2
    return Polygon([(ORIGIN_M[0] + x, ORIGIN_M[1] + y) for x, y in
                    [(-half, -half), (half, -half), (half, half), (-half, half)]])


def test_flips_count_changes_between_below_and_past_the_band():
    force = [0.5, 2.0, 5.0, 3.0, 4.5, 0.2, 0.1, 2.0, 6.0]  # below, in, past, in, past, below, below, in, past
    assert count_flips(force, low_n=1.0, high_n=4.0) == 3
    assert flip_indices(force, low_n=1.0, high_n=4.0).tolist() == [2, 5, 8]
    assert count_flips([2.0, 3.0, 2.5], low_n=1.0, high_n=4.0) == 0  # inside the band: no chatter
    assert count_flips([], low_n=1.0, high_n=4.0) == 0


def test_the_watch_counts_as_the_batch_does_and_judges_the_papers_criterion():
    rng = np.random.default_rng(5)
    force = rng.uniform(0.0, 6.0, 300)
    watch = ChatterWatch(low_n=2.0, high_n=4.0, motion_resolution_m=6e-5)
    seen = [i for i, f in enumerate(force) if watch.see(float(f))]
    assert seen == flip_indices(force, low_n=2.0, high_n=4.0).tolist() and watch.flips == len(seen)
    assert watch.chatters and "section 4 (iii)" in watch.sentence()  # jumps of ~3 N > the 2 N band
    calm = ChatterWatch(low_n=2.0, high_n=4.0, motion_resolution_m=6e-5)
    for f in (1.9, 4.1, 1.95, 4.05):  # flips of 2.1-2.2 N: barely more than the band
        calm.see(f)
    assert calm.flips == 3 and calm.chatters
    assert not ChatterWatch(low_n=2.0, high_n=4.0, motion_resolution_m=6e-5).chatters


def test_a_long_step_into_a_corner_is_no_chatter_a_band_correction_across_the_band_is():
    """F_min = K dx_min (eq 76): a flip made by a 0.8 mm step counts what 0.06 mm of it would have
    made; the same flip made by a 0.06 mm band correction counts whole."""
    corner = ChatterWatch(low_n=2.0, high_n=4.0, motion_resolution_m=6e-5)
    band = ChatterWatch(low_n=2.0, high_n=4.0, motion_resolution_m=6e-5)
    for i, f in enumerate((1.9, 4.8, 1.9, 4.8)):
        corner.see(f, (0.3 + 0.0008 * i, 0.0))
        band.see(f, (0.3 + 0.00006 * (i % 2), 0.0))
    assert corner.flips == band.flips == 3
    assert corner.f_min_n == pytest.approx(2.9 * 0.06 / 0.8) and not corner.chatters
    assert band.f_min_n == pytest.approx(2.9) and band.chatters


def test_moving_mean_keeps_a_constant_and_wraps_on_a_closed_path():
    s = np.arange(100, dtype=float)
    assert np.allclose(moving_mean(s, np.full(100, 3.0), window=10.0, closed=True), 3.0)
    step = np.where(s < 50, 0.0, 1.0)
    wrapped = moving_mean(s, step, window=10.0, closed=True)
    assert 0.3 < wrapped[0] < 0.7  # the start averages with the end of the path
    assert moving_mean(s, step, window=10.0, closed=False)[0] == 0.0


def test_a_bent_side_is_broad_distortion_a_rigid_fit_keeps():
    straight, _ = analyse(contour_of(*synthetic()), truth_base(), probe_radius_m=PROBE_M, band_n=BAND_N)
    bent, deviation = analyse(contour_of(*synthetic(bend_m=3e-4)), truth_base(), probe_radius_m=PROBE_M,
                              band_n=BAND_N)
    assert deviation is not None
    assert bent.broad_distortion_max_mm > 0.15  # most of the 0.3 mm bow survives the fit
    assert bent.broad_distortion_rms_mm > 3 * straight.broad_distortion_rms_mm


def test_shrink_in_x_is_reported_in_x():
    findings, _ = analyse(contour_of(*synthetic(shrink_x_m=1e-3, force_jitter_n=0.05)), truth_base(), probe_radius_m=PROBE_M,
                          band_n=BAND_N)
    assert findings.x_extent_error_mm == pytest.approx(-1.0, abs=0.15)
    assert abs(findings.y_extent_error_mm) < 0.15
    assert findings.x_to_y_shrink > 5


def test_jaggedness_is_explained_by_force_variation_times_the_measured_compliance():
    findings, _ = analyse(contour_of(*synthetic()), truth_base(), probe_radius_m=PROBE_M, band_n=BAND_N)
    assert findings.compliance_source == "deviation vs force"
    assert findings.compliance_mm_per_n == pytest.approx(COMPLIANCE_MM_PER_N, rel=0.1)
    assert findings.force_threshold_jaggedness_mm == pytest.approx(findings.jaggedness_rms_mm, rel=0.15)


def test_the_labs_analysis_exercise_measures_what_analyze_measures():
    from forcetrace.lab.analysis import figures
    from forcetrace.units import newtons_to_ozf

    xy, force = synthetic(shrink_x_m=1e-3, bend_m=3e-4)
    contour = contour_of(xy, force)
    findings, deviation = analyse(contour, truth_base(), probe_radius_m=PROBE_M, band_n=BAND_N)
    lab = figures(contour.p_base_m[:, :2], newtons_to_ozf(force), truth_base(), probe_radius_m=PROBE_M,
                  retrace_time_s=None, trace_time_s=1.0)
    assert deviation is not None
    assert lab["x_shrink_mm"] == pytest.approx(-findings.x_extent_error_mm, abs=1e-9)
    assert lab["y_shrink_mm"] == pytest.approx(-findings.y_extent_error_mm, abs=1e-9)
    assert lab["jaggedness_mm"] == pytest.approx(findings.jaggedness_rms_mm, rel=1e-9)
    assert lab["edge_distortion_mm"] == pytest.approx(float(np.ptp(deviation.broad_mm)), rel=1e-9)
    assert lab["edge_distortion_mm"] > 0.15  # the 0.3 mm bow, as analyze sees it


def test_without_a_truth_every_truth_figure_is_none():
    findings, deviation = analyse(contour_of(*synthetic()), None, probe_radius_m=PROBE_M, band_n=BAND_N,
                                  stiffness_n_per_mm=8.0)
    assert deviation is None
    assert findings.x_extent_error_mm is None and findings.broad_distortion_rms_mm is None
    assert findings.compliance_mm_per_n == pytest.approx(0.125) and findings.force_variation_rms_n > 0


def stored(db, xy_table: np.ndarray, force: np.ndarray, *, sim_time_s: float, algorithm: str = "paper") -> int:
    with Library.open(db) as library:
        half = SIDE_M / 2
        trace_id = library.begin_trace(
            shape="square", outline_table_m=[[-half, -half], [half, -half], [half, half], [-half, half]],
            table_origin_m=ORIGIN_M, probe_radius_m=PROBE_M, profile="paper", algorithm=algorithm,
            parameters={"f_contact_min_n": BAND_N[0], "f_jam_n": BAND_N[1], "probe": "stiff"})
        for point in contour_of(xy_table, force).points:
            library.add_point(trace_id, point)
        library.finish_trace(trace_id, TraceStatus.COMPLETE, {"sim_time_s": sim_time_s})
    return trace_id


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_analyze_json_reports_each_kind_and_the_retrace_ratio(tmp_path, capsys):
    db = tmp_path / "lib.db"
    xy, force = synthetic(shrink_x_m=1e-3, force_jitter_n=0.05)
    force[::40] = 0.5  # contact lost now and then,
    force[20::40] = 6.0  # pressed past the band in between: 2 flips per 40 points
    trace_id = stored(db, xy, force, sim_time_s=200.0)
    other = stored(db, xy, force, sim_time_s=300.0, algorithm="improved")
    with Library.open(db) as library:
        library.add_event(trace_id, "retrace", t_s=100.0, detail=json.dumps({"sim_time_s": 100.0, "completed": True}))
    code, out, _ = run(capsys, "analyze", trace_id, "--db", db, "--json", "--against", other,
                       "-o", tmp_path / "a.png")
    report = json.loads(out.strip().splitlines()[-1])
    assert code == 0
    assert report["chatter_flips"] == 2 * len(xy) // 40 - 1
    assert report["retrace_time_ratio"] == pytest.approx(0.5)
    assert report["against_time_ratio"] == pytest.approx(1.5) and report["against_algorithm"] == "improved"
    assert report["x_extent_error_mm"] == pytest.approx(-1.0, abs=0.15)
    assert (tmp_path / "a.png").stat().st_size > 10_000


def test_analyze_without_truth_prints_null_not_nan(tmp_path, capsys):
    db = tmp_path / "lib.db"
    trace_id = stored(db, *synthetic(), sim_time_s=200.0)
    code, out, _ = run(capsys, "analyze", trace_id, "--db", db, "--json", "--truth", "none")
    line = out.strip().splitlines()[-1]
    report = json.loads(line, parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
    assert code == 0 and report["truth"] is None and report["broad_distortion_rms_mm"] is None
    assert report["retrace_time_ratio"] is None


@pytest.mark.parametrize("argv, message", [
    (["analyze", "x"], "whole number"),
    (["analyze", "99"], "no trace 99"),
    (["analyze", "1", "--against", "-3"], "from 1"),
    (["analyze", "1", "--truth-place", "0,0,0"], "--truth"),
])
def test_analyze_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, message):
    db = tmp_path / "lib.db"
    stored(db, *synthetic(n=80), sim_time_s=20.0)
    code, _, err = run(capsys, *argv, "--db", db)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
