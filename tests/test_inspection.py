"""Inspection against a nominal drawing: best fit, deviations, verdict, pictures, exit codes."""

from __future__ import annotations

import csv
import json
import math

import ezdxf
import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.affinity import rotate, translate
from shapely.geometry import LinearRing, Polygon

from forcetrace.cli import main
from forcetrace.contour import ContourPoint, TraceStatus
from forcetrace.evaluation.alignment import RigidTransform, RingDistance, fit_ring, offset_ring, signed_distances
from forcetrace.store import Library

PROBE_M = 0.0015
BRACKET_MM = [(0, 0), (36, 0), (36, 8), (14, 8), (14, 22), (6, 26), (0, 22)]
"""An asymmetric part (no rotation maps it onto itself), corner at the drawing origin [mm]."""
BRACKET_M = np.array(BRACKET_MM, dtype=float) / 1e3


def on_path(outline_m: np.ndarray, n: int, *, offset_m: float = PROBE_M) -> np.ndarray:
    """n points evenly along the outline offset outwards by offset_m, (n, 2) [m]."""
    ring = LinearRing(offset_ring(outline_m, offset_m))
    along = np.linspace(0.0, ring.length, n, endpoint=False)
    return shapely.get_coordinates(shapely.line_interpolate_point(ring, along))


def sum_squares(points, target, transform) -> float:
    return float(np.sum(signed_distances(points, target, transform) ** 2))


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(angle_deg=st.floats(-179.0, 179.0), dx_mm=st.floats(-20.0, 20.0), dy_mm=st.floats(-20.0, 20.0),
       seed=st.integers(0, 2**16))
def test_fit_recovers_a_rigid_transform_and_no_nearby_one_fits_better(angle_deg, dx_mm, dy_mm, seed):
    true = RigidTransform(math.radians(angle_deg), dx_mm / 1e3, dy_mm / 1e3)
    noise = np.random.default_rng(seed).normal(0.0, 2e-5, (150, 2))  # 0.02 mm measurement noise
    points = true.apply(on_path(BRACKET_M, 150)) + noise
    fit = fit_ring(points, BRACKET_M, offset_m=PROBE_M)
    got = fit.transform
    assert abs((got.rotation_deg - angle_deg + 180) % 360 - 180) < 0.05  # degrees
    assert math.hypot(got.dx_m - true.dx_m, got.dy_m - true.dy_m) < 2e-5  # 0.02 mm
    assert fit.rms_m < 3e-5
    target = RingDistance(offset_ring(BRACKET_M, PROBE_M))
    own = sum_squares(points, target, got)
    for d_rot, d_x, d_y in [(1e-5, 0, 0), (-1e-5, 0, 0), (0, 1e-6, 0), (0, -1e-6, 0), (0, 0, 1e-6),
                            (0, 0, -1e-6), (1e-5, 1e-6, -1e-6), (-1e-5, -1e-6, 1e-6)]:
        nearby = RigidTransform(got.rotation_rad + d_rot, got.dx_m + d_x, got.dy_m + d_y)
        assert sum_squares(points, target, nearby) >= own * (1 - 1e-9)


def test_minimax_fit_has_no_better_neighbour_and_a_smaller_largest_deviation():
    true = RigidTransform(math.radians(-61.0), 0.004, 0.011)
    rng = np.random.default_rng(5)
    points = true.apply(on_path(BRACKET_M, 150)) + rng.normal(0.0, 5e-5, (150, 2))
    least, minimax = (fit_ring(points, BRACKET_M, offset_m=PROBE_M, method=m)
                      for m in ("least-squares", "minimax"))
    assert minimax.max_abs_m <= least.max_abs_m
    target = RingDistance(offset_ring(BRACKET_M, PROBE_M))
    t = minimax.transform
    for d_rot, d_x, d_y in [(2e-5, 0, 0), (-2e-5, 0, 0), (0, 1e-6, 0), (0, -1e-6, 0), (0, 0, 1e-6),
                            (0, 0, -1e-6)]:
        nearby = RigidTransform(t.rotation_rad + d_rot, t.dx_m + d_x, t.dy_m + d_y)
        worst = float(np.max(np.abs(signed_distances(points, target, nearby))))
        assert worst >= minimax.max_abs_m - 1e-10  # 0.1 nm


def test_symmetric_part_gives_one_of_its_equivalent_fits():
    square = np.array([[-0.02, -0.02], [0.02, -0.02], [0.02, 0.02], [-0.02, 0.02]])
    points = RigidTransform(math.radians(93.0), 0.003, -0.002).apply(on_path(square, 120))
    fit = fit_ring(points, square, offset_m=PROBE_M)
    assert fit.max_abs_m < 1e-7
    assert abs(fit.transform.rotation_deg - 3.0) < 1e-3  # 93 = 3 + 90: the smallest rotation


# --- the command ---------------------------------------------------------------------------

ORIGIN_M = (0.30, 0.0)
PLACED = RigidTransform(math.radians(27.0), -0.012, -0.009)
"""Where the synthetic part lies on the table: drawing -> table frame."""


def write_dxf(path, outline_mm) -> str:
    doc = ezdxf.new("R2010", units=4)
    doc.modelspace().add_lwpolyline(outline_mm, close=True, dxfattribs={"layer": "PART"})
    doc.saveas(path)
    return str(path)


def stored_trace(db, *, bump_m: float = 0.0, noise_m: float = 2e-5) -> int:
    """A trace of the placed bracket: points on its probe path, one stretch pushed out by bump_m."""
    table = PLACED.apply(on_path(BRACKET_M, 240))
    rng = np.random.default_rng(3)
    centre = table.mean(axis=0)
    radial = (table - centre) / np.linalg.norm(table - centre, axis=1)[:, None]
    table = table + rng.normal(0.0, noise_m, table.shape)
    table[40:60] += bump_m * radial[40:60]
    with Library.open(db) as library:
        trace_id = library.begin_trace(shape="bracket", outline_table_m=PLACED.apply(BRACKET_M).tolist(),
                                       table_origin_m=ORIGIN_M, probe_radius_m=PROBE_M, profile="ideal",
                                       algorithm="paper", parameters={})
        for i, xy in enumerate(table):
            p = np.array([xy[0] + ORIGIN_M[0], xy[1] + ORIGIN_M[1], 0.02])
            library.add_point(trace_id, ContourPoint(np.zeros(5), p, np.array([1.0, 0, 0]), 0.1 * i))
        library.finish_trace(trace_id, TraceStatus.COMPLETE, {})
    return trace_id


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_inspect_json_matches_an_independent_computation(tmp_path, capsys):
    db, drawing = tmp_path / "lib.db", write_dxf(tmp_path / "bracket.dxf", BRACKET_MM)
    trace_id = stored_trace(db, bump_m=4e-4)
    code, out, _ = run(capsys, "inspect", trace_id, "--nominal", drawing, "--db", db, "--json",
                       "--tolerance", "0.5")
    report = json.loads(out)
    assert code == 1 and report["within_tolerance"] is False  # the 0.4 mm bump is outside +-0.25
    assert {"dx_mm", "dy_mm", "rotation_deg", "rms_deviation_mm", "max_deviation_mm",
            "min_deviation_mm", "profile_mm", "tolerance_mm", "within_tolerance", "points",
            "fit"} <= report.keys()
    assert report["points"] == 240 and report["fit"] == "least-squares"
    assert abs(report["rotation_deg"] - 27.0) < 0.2  # the bump pulls the least-squares fit a little
    assert math.hypot(report["dx_mm"] + 12.0, report["dy_mm"] + 9.0) < 0.15
    # independently: the exported CSV points, the drawing placed by shapely with the reported
    # transform, offset by the probe radius, distances and insideness by shapely
    assert run(capsys, "parts", "export", trace_id, "--db", db, "--csv", tmp_path / "t.csv")[0] == 0
    with open(tmp_path / "t.csv") as handle:
        rows = list(csv.DictReader(handle))
    xy = np.array([[float(r["x_m"]) - ORIGIN_M[0], float(r["y_m"]) - ORIGIN_M[1]] for r in rows])
    placed = translate(rotate(Polygon(BRACKET_M), report["rotation_deg"], origin=(0, 0)),
                       report["dx_mm"] / 1e3, report["dy_mm"] / 1e3)
    zone = placed.buffer(PROBE_M, quad_segs=64)
    points = shapely.points(xy)
    d_mm = np.where(shapely.contains(zone, points), -1.0, 1.0) * shapely.distance(points, zone.exterior) * 1e3
    assert report["rms_deviation_mm"] == pytest.approx(np.sqrt(np.mean(d_mm**2)), abs=1e-4)
    assert report["max_deviation_mm"] == pytest.approx(d_mm.max(), abs=1e-4)
    assert report["min_deviation_mm"] == pytest.approx(d_mm.min(), abs=1e-4)
    assert report["profile_mm"] == pytest.approx(2 * np.abs(d_mm).max(), abs=2e-4)
    assert 0.35 < report["max_deviation_mm"] < 0.45


def test_within_tolerance_exits_0_and_pictures_are_written(tmp_path, capsys):
    db, drawing = tmp_path / "lib.db", write_dxf(tmp_path / "bracket.dxf", BRACKET_MM)
    trace_id = stored_trace(db)
    code, out, err = run(capsys, "inspect", trace_id, "--nominal", drawing, "--db", db, "--json",
                         "-o", tmp_path / "map.png")
    report = json.loads(out)
    assert code == 0 and report["within_tolerance"] is True
    assert abs(report["rotation_deg"] - 27.0) < 0.01
    assert math.hypot(report["dx_mm"] + 12.0, report["dy_mm"] + 9.0) < 0.01
    assert (tmp_path / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "map.png" in err
    code, out, _ = run(capsys, "inspect", trace_id, "--nominal", drawing, "--db", db,
                       "--fit", "minimax", "-o", tmp_path / "report.pdf")
    pdf = (tmp_path / "report.pdf").read_bytes()
    assert code == 0 and pdf.startswith(b"%PDF") and pdf.count(b"/Type /Page\n") + pdf.count(b"/Type /Page ") == 1
    assert "within" in out


@pytest.mark.parametrize("case", ["missing nominal", "open nominal", "no trace", "few points",
                                  "bad tolerance", "bad picture", "picture over library"])
def test_bad_inspect_input_is_one_line_exit_2(tmp_path, capsys, case):
    db, drawing = tmp_path / "lib.db", write_dxf(tmp_path / "bracket.dxf", BRACKET_MM)
    trace_id = stored_trace(db)
    args = ["inspect", str(trace_id), "--nominal", drawing, "--db", str(db)]
    if case == "missing nominal":
        args[3] = str(tmp_path / "nope.dxf")
    elif case == "open nominal":
        doc = ezdxf.new("R2010", units=4)
        doc.modelspace().add_lwpolyline(BRACKET_MM)
        doc.saveas(tmp_path / "open.dxf")
        args[3] = str(tmp_path / "open.dxf")
    elif case == "no trace":
        args[1] = "99"
    elif case == "few points":
        with Library.open(db) as library:
            short = library.begin_trace(shape="x", outline_table_m=[[0, 0], [1e-2, 0], [0, 1e-2]],
                                        table_origin_m=ORIGIN_M, probe_radius_m=PROBE_M,
                                        profile="ideal", algorithm="paper", parameters={})
        args[1] = str(short)
    elif case == "bad tolerance":
        args += ["--tolerance", "-1"]
    elif case == "bad picture":
        args += ["-o", str(tmp_path / "map.txt")]
    elif case == "picture over library":
        db_png = tmp_path / "lib.png"
        (tmp_path / "lib.db").rename(db_png)
        args[5] = str(db_png)
        args += ["-o", str(db_png)]
    code = exit_code(args)
    _, err = capsys.readouterr()
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def exit_code(args: list[str]) -> int:
    """main's return value, or the code of the SystemExit argparse raises on usage errors."""
    try:
        return main(args)
    except SystemExit as exit_:
        return int(exit_.code or 0)
