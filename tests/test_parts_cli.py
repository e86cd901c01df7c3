"""`forcetrace parts ...` and `forcetrace plot ...` as a user runs them."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from test_store import SRC, begin, stored_circle

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY
from forcetrace.store import Library

from forcetrace.cli import main


@pytest.fixture
def db(tmp_path):
    """A library with trace 1 (part "cam", 40 points) and trace 2 (25 points)."""
    path = tmp_path / "lib.db"
    stored_circle(path, n=40, part="cam")
    stored_circle(path, n=25)
    return path


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_list_table_and_json(db, capsys):
    code, out, _ = run(capsys, "parts", "list", "--db", db)
    assert code == 0
    rows = [line for line in out.splitlines() if "circle" in line]
    assert len(rows) == 2 and "cam" in rows[0] and "complete" in rows[0] and "40" in rows[0]
    assert "0.31" in rows[0]  # rms_error_mm from the stored metrics
    code, out, _ = run(capsys, "parts", "list", "--db", db, "--json")
    records = json.loads(out)
    assert [(r["trace_id"], r["points"], r["part"]) for r in records] == [(1, 40, "cam"), (2, 25, None)]
    code, out, _ = run(capsys, "parts", "list", "--db", db, "--part", "cam", "--json")
    assert [r["trace_id"] for r in json.loads(out)] == [1]


def test_show_json_has_metadata_metrics_and_events(db, capsys):
    code, out, _ = run(capsys, "parts", "show", "2", "--db", db, "--json")
    data = json.loads(out)
    assert code == 0 and data["trace_id"] == 2 and data["status"] == "complete"
    assert data["metrics"]["rms_error_mm"] == 0.31 and data["table_origin_m"] == [0.30, 0.05]
    assert data["events"] == [{"kind": "contact", "t_s": 0.0, "detail": "first contact"}]
    code, out, _ = run(capsys, "parts", "show", "2", "--db", db)
    assert "probe radius [m]" in out and "rms_error_mm" in out and "contact" in out


def test_export_csv_and_svg(db, tmp_path, capsys):
    csv_path, svg_path = tmp_path / "t1.csv", tmp_path / "t1.svg"
    code, out, err = run(capsys, "parts", "export", "1", "--db", db, "--csv", csv_path, "--svg", svg_path)
    assert code == 0 and "40 points" in err and out == ""  # "wrote ..." on stderr, like every command
    assert err.count(f"wrote {csv_path}") == 1 and err.count(f"wrote {svg_path}") == 1
    rows = list(csv.reader(csv_path.open()))
    assert rows[0] == ["x_m", "y_m", "z_m", "q1_rad", "q2_rad", "q3_rad", "q4_rad", "q5_rad",
                       "fx_n", "fy_n", "fz_n", "t_s"]
    assert np.array(rows[1:], dtype=float).shape == (40, 12)
    assert ET.parse(svg_path).getroot().get("viewBox")


def test_assign_then_delete(db, capsys):
    assert run(capsys, "parts", "assign", "2", "flange", "--db", db)[0] == 0
    _, out, _ = run(capsys, "parts", "list", "--db", db, "--part", "flange", "--json")
    assert [r["trace_id"] for r in json.loads(out)] == [2]
    code, out, _ = run(capsys, "parts", "delete", "1", "--db", db)
    assert code == 0 and "40 points" in out
    _, out, _ = run(capsys, "parts", "list", "--db", db, "--json")
    assert [r["trace_id"] for r in json.loads(out)] == [2]


@pytest.mark.parametrize("argv, message", [
    (["parts", "show", "17"], "no trace 17 in {db}; traces are 1-2"),
    (["parts", "delete", "x7"], "trace id must be a whole number like 3, got 'x7'"),
    (["parts", "export", "0", "--csv", "out.csv"], "trace id must be from 1 to 9223372036854775807, got 0"),
    (["parts", "export", "1"], "parts export needs --csv OUT, --svg OUT and/or --dxf OUT"),
    (["plot", "3", "-o", "out.png"], "no trace 3 in {db}; traces are 1-2"),
])
def test_bad_input_one_line_exit_2(db, capsys, argv, message):
    code, out, err = run(capsys, *argv, "--db", db)
    assert code == 2 and out == ""
    assert err == f"forcetrace: error: {message.format(db=db)}\n"


@pytest.mark.parametrize("action", [["list"], ["show", "1"], ["export", "1", "--csv", "o.csv"],
                                    ["delete", "1"]])
def test_missing_db_is_an_error_not_a_new_file(tmp_path, capsys, action):
    missing = tmp_path / "absent.db"
    code, _, err = run(capsys, "parts", *action, "--db", missing)
    assert code == 2 and "no such part library" in err and err.count("\n") == 1
    assert not missing.exists()


def test_unreadable_db_one_line(tmp_path, capsys):
    garbage = tmp_path / "garbage.db"
    garbage.write_bytes(os.urandom(4096))
    code, _, err = run(capsys, "parts", "list", "--db", garbage)
    assert code == 2 and err.count("\n") == 1 and "not a database" in err


@pytest.mark.parametrize("kind", ["outline", "all"])
def test_plot_writes_png(db, tmp_path, capsys, kind):
    out_png = tmp_path / f"{kind}.png"
    code, out, _ = run(capsys, "plot", "1", "--db", db, "-o", out_png, "--kind", kind, "--dpi", "40")
    assert code == 0 and out_png.read_bytes()[:4] == b"\x89PNG"


def test_plot_band_from_stored_parameters():
    from forcetrace.commands.plot import band_oz

    assert band_oz({}) == {"f_contact_min": 5.0, "f_jam": 15.0}
    band = band_oz({"f_contact_min_n": 4 * 0.278013851, "f_jam_n": 20 * 0.278013851})
    assert np.allclose([band["f_contact_min"], band["f_jam"]], [4.0, 20.0], rtol=1e-12)


def test_real_process_bad_id_no_traceback(db):
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    result = subprocess.run([sys.executable, "-m", "forcetrace.cli", "parts", "show", "99", "--db",
                             str(db)], capture_output=True, text=True, env=env, timeout=60)
    assert result.returncode == 2
    assert result.stderr == f"forcetrace: error: no trace 99 in {db}; traces are 1-2\n"


# --- DXF export (issue 15) ---------------------------------------------------------------------

def _lwpolylines(path, layer):
    import ezdxf

    doc = ezdxf.readfile(path)
    return doc, [e for e in doc.modelspace().query("LWPOLYLINE") if e.dxf.layer == layer]


def test_export_dxf_is_mm_with_a_closed_contour_matching_the_csv(db, tmp_path, capsys):
    csv_path, dxf_path = tmp_path / "t1.csv", tmp_path / "t1.dxf"
    code, _, err = run(capsys, "parts", "export", "1", "--db", db, "--csv", csv_path, "--dxf", dxf_path)
    assert code == 0 and "layers CONTOUR and OUTLINE" in err  # "wrote ..." on stderr
    doc, contour = _lwpolylines(dxf_path, "CONTOUR")
    assert doc.header["$INSUNITS"] == 4  # millimetres
    assert len(contour) == 1 and contour[0].closed
    dxf_mm = np.array(contour[0].get_points("xy"))
    with csv_path.open() as handle:
        rows = list(csv.DictReader(handle))
    csv_mm = np.array([[float(r["x_m"]), float(r["y_m"])] for r in rows]) * 1000.0
    assert dxf_mm.shape == csv_mm.shape == (40, 2)
    assert np.abs(dxf_mm - csv_mm).max() < 0.01  # mm
    _, outline = _lwpolylines(dxf_path, "OUTLINE")
    assert len(outline) == 1 and outline[0].closed
    from shapely.geometry import Point, Polygon

    ring = Polygon(dxf_mm).exterior
    gaps = [ring.distance(Point(xy)) for xy in outline[0].get_points("xy")]
    assert min(gaps) > 2.9 and np.median(gaps) == pytest.approx(3.0, abs=0.05)  # probe radius 3 mm


def test_export_dxf_fits_lines_and_arcs_within_the_tolerance(db, tmp_path, capsys):
    from ezdxf import path as ezpath
    from shapely.geometry import LineString, Point, Polygon

    plain, fitted = tmp_path / "plain.dxf", tmp_path / "fitted.dxf"
    assert run(capsys, "parts", "export", "1", "--db", db, "--dxf", plain)[0] == 0
    code, out, _ = run(capsys, "parts", "export", "1", "--db", db, "--dxf", fitted,
                       "--fit-lines-arcs", "0.05")
    assert code == 0
    lines, arcs = (int(word) for word in out.split("OUTLINE as ")[1].split()[0:4:3])
    assert arcs >= 1 and lines + arcs >= 2
    _, (dense,) = _lwpolylines(plain, "OUTLINE")
    _, (simple,) = _lwpolylines(fitted, "OUTLINE")
    bulges = [b for *_, b in simple.get_points("xyseb")]
    assert sum(b != 0 for b in bulges) == arcs and len(bulges) == lines + arcs
    curve = np.array([tuple(v)[:2] for v in ezpath.make_path(simple).flattening(0.001)])
    vertices = np.array(dense.get_points("xy"))
    fitted_ring, dense_ring = LineString(curve), Polygon(vertices).exterior
    assert max(fitted_ring.distance(Point(xy)) for xy in vertices) <= 0.05 + 0.002
    assert max(dense_ring.distance(Point(xy)) for xy in curve) <= 0.05 + 0.002


def test_export_never_overwrites_the_library(db, capsys):
    for option in ("--dxf", "--csv", "--svg"):
        code, _, err = run(capsys, "parts", "export", "1", "--db", db, option, db)
        assert code == 2 and "would overwrite" in err and len(err.splitlines()) == 1
    assert run(capsys, "parts", "list", "--db", db)[0] == 0


def test_compare_two_traces_of_one_part_after_a_best_fit(tmp_path, capsys):
    """B is A's part moved by 5 mm and 20 degrees with 0.1 mm more noise: the fit takes the move
    out, the distances are the scatter."""
    from test_store import begin

    from forcetrace.contour import ContourPoint, TraceStatus
    from forcetrace.store import Library

    rng = np.random.default_rng(4)
    angle = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    ellipse = np.column_stack([0.03 * np.cos(angle), 0.018 * np.sin(angle)])
    turn = np.radians(20.0)
    rotation = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    moved = ellipse @ rotation.T + [0.005, -0.002] + rng.normal(0, 1e-4, ellipse.shape)
    db = tmp_path / "lib.db"
    with Library.open(db) as library:
        for xy in (ellipse, moved):
            trace_id = begin(library)
            for i, p in enumerate(xy):
                point = ContourPoint(np.zeros(5), np.array([0.30 + p[0], 0.05 + p[1], 0.02]),
                                     np.array([1.0, 0.0, 0.0]), 0.1 * i)
                library.add_point(trace_id, point)
            library.finish_trace(trace_id, TraceStatus.COMPLETE, {})
    code, out, _ = run(capsys, "parts", "compare", "1", "2", "--db", db, "--json")
    figures = json.loads(out)
    assert code == 0 and (figures["a"], figures["b"]) == (1, 2)
    assert figures["rotation_deg"] == pytest.approx(-20.0, abs=0.3)  # carries B onto A
    assert 0.05 < figures["rms_distance_mm"] < 0.12  # the 0.1 mm scatter (normal component)
    assert figures["max_distance_mm"] < 0.5
    code, out, _ = run(capsys, "parts", "compare", "1", "1", "--db", db, "--json")
    assert json.loads(out)["max_distance_mm"] < 1e-6  # a trace against itself
    code, _, err = run(capsys, "parts", "compare", "1", "9", "--db", db)
    assert code == 2 and len(err.splitlines()) == 1


def test_exported_csv_imports_back_with_the_same_points(tmp_path, capsys):
    """The unit-suffixed export (q1_rad..q5_rad, fz_n) is read by `parts import`: the
    imported trace's points export to the same file, to the last bit."""
    from forcetrace.arm.kinematics import inverse
    from forcetrace.contour import ContourPoint, TraceStatus

    db, csv_path, again = tmp_path / "lib.db", tmp_path / "t1.csv", tmp_path / "again.csv"
    with Library.open(db) as library:
        trace_id = begin(library)
        for i, angle in enumerate(np.linspace(0, 2 * np.pi, 12, endpoint=False)):
            p = np.array([0.3 + 0.028 * np.cos(angle), 0.028 * np.sin(angle), 0.02])
            library.add_point(trace_id, ContourPoint(inverse(p, DEFAULT_GEOMETRY), p, np.array([-2.5, 0.1, 0.3]), 0.25 * i))
        library.finish_trace(trace_id, TraceStatus.COMPLETE, {})
    assert run(capsys, "parts", "export", str(trace_id), "--db", db, "--csv", csv_path)[0] == 0
    code, out, err = run(capsys, "parts", "import", str(csv_path), "--db", db)
    assert code == 0, err
    with Library.open(db, readonly=True) as library:
        newest = max(record.trace_id for record in library.traces())
    assert newest != trace_id
    assert run(capsys, "parts", "export", str(newest), "--db", db, "--csv", again)[0] == 0
    assert again.read_text() == csv_path.read_text()
