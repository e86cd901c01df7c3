"""The SQLite part library: round trips, durability under SIGKILL, concurrent readers, bad files."""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Point

from forcetrace.contour import Contour, ContourPoint, TraceStatus
from forcetrace.errors import StoreError
from forcetrace.store import CSV_HEADER, Library, export_csv, export_svg

SRC = Path(__file__).resolve().parents[1] / "src"
ORIGIN_M = (0.30, 0.05)
RADIUS_M = 0.03
PROBE_M = 0.003


def circle_outline_table_m(n: int = 64) -> list[list[float]]:
    """A circle of radius RADIUS_M round the table origin, as polygon vertices [m]."""
    return [list(xy) for xy in Point(0, 0).buffer(RADIUS_M, quad_segs=n // 4).exterior.coords[:-1]]


def circle_contour(n: int = 80, *, noise_m: float = 3e-4, seed: int = 0) -> Contour:
    """Points on the probe-centre path round the circle (base frame) with radial noise."""
    rng = np.random.default_rng(seed)
    angle = np.linspace(0, 2 * np.pi, n, endpoint=False)
    radius = RADIUS_M + PROBE_M + rng.normal(0, noise_m, n)
    contour = Contour()
    for i, (a, r) in enumerate(zip(angle, radius)):
        p = np.array([ORIGIN_M[0] + r * np.cos(a), ORIGIN_M[1] + r * np.sin(a), 0.02])
        f = -np.array([np.cos(a), np.sin(a), 0.0]) * rng.uniform(2.5, 4.0)  # 9-14 ozf
        contour.append(ContourPoint(rng.normal(size=5), p, f, 0.25 * i))
    return contour


def begin(library: Library, **overrides) -> int:
    """Start a circle trace with plausible metadata."""
    options = dict(shape="circle", outline_table_m=circle_outline_table_m(), table_origin_m=ORIGIN_M,
                   probe_radius_m=PROBE_M, profile="ideal", algorithm="paper",
                   parameters={"f_jam_oz": 15.0, "step_m": np.float64(6e-4)}, seed=7)
    return library.begin_trace(**{**options, **overrides})


def stored_circle(path: Path, *, n: int = 80, part: str | None = None) -> tuple[int, Contour]:
    """A finished circle trace in the library at path."""
    contour = circle_contour(n)
    with Library.open(path) as library:
        trace_id = begin(library, part=part)
        for point in contour.points:
            library.add_point(trace_id, point)
        library.add_event(trace_id, "contact", t_s=0.0, detail="first contact")
        library.finish_trace(trace_id, TraceStatus.COMPLETE, {"rms_error_mm": 0.31, "points": n})
    return trace_id, contour


def assert_same_points(got: Contour, expected: Contour) -> None:
    assert len(got) == len(expected)
    for name in ("q_rad", "p_base_m", "f_base_n", "t_s"):
        assert np.array_equal(getattr(got, name), getattr(expected, name)), name  # bit-exact


# --- round trips -----------------------------------------------------------------------------

def test_points_round_trip_bit_exact_with_metadata(tmp_path):
    db = tmp_path / "lib.db"
    trace_id, contour = stored_circle(db, part="bracket")
    with Library.open(db, readonly=True) as library:
        got = library.contour(trace_id)
        record = library.trace(trace_id)
    assert_same_points(got, contour)
    assert got.status == TraceStatus.COMPLETE
    assert (record.shape, record.part, record.points, record.seed) == ("circle", "bracket", 80, 7)
    assert record.table_origin_m == ORIGIN_M and record.probe_radius_m == PROBE_M
    assert record.parameters == {"f_jam_oz": 15.0, "step_m": 6e-4}
    assert record.metrics == {"rms_error_mm": 0.31, "points": 80}
    assert record.started_utc.endswith("+00:00") and record.finished_utc >= record.started_utc
    assert np.isclose(record.outline_base().centroid.x, ORIGIN_M[0], atol=1e-12)


def test_point_indices_events_and_running_status(tmp_path):
    contour = circle_contour(3)
    with Library.open(tmp_path / "lib.db") as library:
        trace_id = begin(library)
        assert [library.add_point(trace_id, p) for p in contour.points] == [0, 1, 2]
        library.add_event(trace_id, "loss", t_s=1.5, detail="|F| < 5 oz")
        library.add_event(trace_id, "recovery", t_s=1.75)
        assert library.trace(trace_id).status == TraceStatus.RUNNING
        assert [(e.kind, e.t_s) for e in library.events(trace_id)] == [("loss", 1.5), ("recovery", 1.75)]
        library.finish_trace(trace_id, TraceStatus.ABORTED, {})
        with pytest.raises(StoreError, match="aborted"):
            library.add_point(trace_id, contour.points[0])
        with pytest.raises(StoreError, match="finishes as one of"):
            library.finish_trace(begin(library), TraceStatus.RUNNING, {})


def test_parts_traces_filter_and_delete(tmp_path):
    db = tmp_path / "lib.db"
    first, _ = stored_circle(db, n=5, part="flange")
    second, _ = stored_circle(db, n=5)
    with Library.open(db) as library:
        library.assign_part(second, "flange")
        third = begin(library, part="cam")
        assert [(p.name, p.traces) for p in library.parts()] == [("cam", 1), ("flange", 2)]
        assert [t.trace_id for t in library.traces(part="flange")] == [first, second]
        library.delete_trace(first)
        assert [t.trace_id for t in library.traces()] == [second, third]
        with pytest.raises(StoreError, match=rf"no trace {first} in .*traces are 2-3"):
            library.contour(first)
        with pytest.raises(StoreError, match="parts are: cam, flange"):
            library.traces(part="gear")
        count = sqlite3.connect(db).execute("SELECT count(*) FROM points WHERE trace_id = ?", (first,))
        assert count.fetchone()[0] == 0  # points went with the trace


def test_unknown_trace_names_file_and_valid_ids(tmp_path):
    db = tmp_path / "lib.db"
    with Library.open(db) as library:
        with pytest.raises(StoreError, match="holds no traces"):
            library.trace(1)
        for _ in range(5):
            begin(library)
        with pytest.raises(StoreError) as error:
            library.add_event(17, "contact", t_s=0)
    assert str(error.value) == f"no trace 17 in {db}; traces are 1-5"


def test_calibrations_latest_per_arm(tmp_path):
    with Library.open(tmp_path / "lib.db") as library:
        assert library.latest_calibration("paper/seed=1") is None
        library.save_calibration(arm_key="paper/seed=1", parameters={"l2": 0.221}, residual_mm=0.4)
        newest = library.save_calibration(arm_key="paper/seed=1", parameters={"l2": 0.2205},
                                          residual_mm=0.2)
        library.save_calibration(arm_key="paper/seed=2", parameters={"l2": 0.219}, residual_mm=0.3)
        latest = library.latest_calibration("paper/seed=1")
    assert (latest["id"], latest["parameters"], latest["residual_mm"]) == (newest, {"l2": 0.2205}, 0.2)


def test_wal_mode_foreign_keys_and_schema_version(tmp_path):
    db = tmp_path / "lib.db"
    stored_circle(db, n=2)
    raw = sqlite3.connect(db)
    assert raw.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert raw.execute("SELECT version FROM schema_version").fetchall() == [(3,)]  # schema 3: a profile may be null (unknown)
    with Library.open(db) as library:
        assert library._conn.execute("PRAGMA foreign_keys").fetchone()[0] == 1


def test_non_finite_point_is_refused(tmp_path):
    good = circle_contour(1).points[0]
    bad = ContourPoint(good.q_rad, np.array([np.nan, 0.0, 0.0]), good.f_base_n, good.t_s)
    with Library.open(tmp_path / "lib.db") as library:
        trace_id = begin(library)
        with pytest.raises(StoreError, match="finite"):
            library.add_point(trace_id, bad)
        assert len(library.contour(trace_id)) == 0


# --- export ----------------------------------------------------------------------------------

def test_csv_header_and_exact_values():
    contour = circle_contour(10)
    contour.status = TraceStatus.COMPLETE  # a trace that did not close has one more column
    buffer = io.StringIO()
    export_csv(contour, buffer)
    rows = list(csv.reader(io.StringIO(buffer.getvalue())))
    header = "x_m,y_m,z_m,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,fx_n,fy_n,fz_n,t_s"
    assert ",".join(rows[0]) == header == ",".join(CSV_HEADER)
    values = np.array(rows[1:], dtype=float)
    assert values.shape == (10, 12)
    expected = np.column_stack([contour.p_base_m, contour.q_rad, contour.f_base_n, contour.t_s])
    assert np.array_equal(values, expected)  # full precision: parses back bit-exact


def test_csv_to_a_file_path(tmp_path):
    export_csv(circle_contour(4), tmp_path / "c.csv")
    assert len((tmp_path / "c.csv").read_text().splitlines()) == 5
    with pytest.raises(StoreError, match="cannot write"):
        export_csv(circle_contour(4), tmp_path / "no" / "such" / "dir.csv")


def test_svg_is_closed_in_mm_with_the_csv_y_direction_and_a_scale_bar(tmp_path):
    db = tmp_path / "lib.db"
    trace_id, contour = stored_circle(db, n=40)
    with Library.open(db, readonly=True) as library:
        outline = library.trace(trace_id).outline_base()
    estimated = outline.buffer(-1e-4)
    export_svg(contour, tmp_path / "c.svg", outline_base=outline, estimated_base=estimated)
    root = ET.parse(tmp_path / "c.svg").getroot()
    ns = {"svg": "http://www.w3.org/2000/svg"}
    view = root.find("svg:g[@id='top-view']", ns)
    assert view.get("transform") == "scale(1,-1)"  # drawn with y up; coordinates as in the CSV
    recorded = view.find("svg:polygon[@id='recorded-contour']", ns).get("points").split()  # closed
    svg_xy = np.array([pair.split(",") for pair in recorded], dtype=float)
    assert len(svg_xy) == 40
    assert np.allclose(svg_xy, contour.p_base_m[:, :2] * 1000, atol=1e-4)  # mm, same x and y as the CSV
    assert view.find("svg:polygon[@id='true-outline']", ns) is not None
    assert view.find("svg:polygon[@id='estimated-outline']", ns) is not None
    assert root.get("width").endswith("mm") and root.get("height").endswith("mm")
    x0, y0, width, height = map(float, root.get("viewBox").split())
    assert float(root.get("width")[:-2]) == pytest.approx(width)  # 1 user unit = 1 mm
    flipped = np.column_stack([svg_xy[:, 0], -svg_xy[:, 1]])  # where scale(1,-1) puts them
    assert x0 <= flipped[:, 0].min() and flipped[:, 0].max() <= x0 + width
    assert y0 <= flipped[:, 1].min() and flipped[:, 1].max() <= y0 + height
    bar = root.find("svg:g[@id='scale-bar']/svg:line", ns)
    assert float(bar.get("x2")) - float(bar.get("x1")) == pytest.approx(10.0)
    assert y0 <= float(bar.get("y1")) <= y0 + height


# --- durability and concurrency (issue 6) ----------------------------------------------------

WRITER = """
import sys, time
import numpy as np
from forcetrace.contour import ContourPoint
from forcetrace.store import Library

def point(i):
    v = np.random.default_rng(i).normal(size=12)
    return ContourPoint(v[0:5], v[5:8], v[8:11], float(v[11]))

with Library.open(sys.argv[1]) as library:
    trace_id = library.begin_trace(shape="circle", outline_table_m=[[0, 0], [1, 0], [0, 1]],
        table_origin_m=(0.3, 0.0), probe_radius_m=0.003, profile="ideal", algorithm="paper",
        parameters={})
    print(trace_id, flush=True)
    for i in range(int(sys.argv[2])):
        print(library.add_point(trace_id, point(i)), flush=True)
"""


def expected_point(i: int) -> np.ndarray:
    """The 12 numbers the writer records as point i (q, p, f, t)."""
    return np.random.default_rng(i).normal(size=12)


def start_writer(db: Path, points: int) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.Popen([sys.executable, "-c", WRITER, str(db), str(points)], env=env,
                            stdout=subprocess.PIPE, text=True)


def stored_rows(contour: Contour) -> np.ndarray:
    return np.column_stack([contour.q_rad, contour.p_base_m, contour.f_base_n, contour.t_s])


@pytest.mark.parametrize("run", range(4))
def test_sigkill_leaves_every_reported_point_in_a_sound_file(tmp_path, run):
    rng = np.random.default_rng(run)
    kill_after = int(rng.integers(1, 150))
    db = tmp_path / "lib.db"
    writer = start_writer(db, 100_000)
    trace_id = int(writer.stdout.readline())
    reported = [int(writer.stdout.readline()) for _ in range(kill_after)]
    time.sleep(float(rng.uniform(0, 0.005)))  # land the kill at a random moment of a write
    writer.send_signal(signal.SIGKILL)
    writer.wait(timeout=10)
    writer.stdout.close()
    with Library.open(db) as library:
        assert library.integrity_check() == "ok"
        contour = library.contour(trace_id)
        assert library.trace(trace_id).status == TraceStatus.RUNNING  # incomplete, not lost
    assert reported == list(range(kill_after))
    assert len(contour) >= kill_after  # points committed after the last report may be there too
    expected = np.array([expected_point(i) for i in range(len(contour))])
    assert np.array_equal(stored_rows(contour), expected)  # no torn or altered point


def test_readers_read_while_a_writer_records(tmp_path):
    db = tmp_path / "lib.db"
    total = 400
    writer = start_writer(db, total)
    trace_id = int(writer.stdout.readline())
    seen = []
    while writer.poll() is None:
        with Library.open(db, readonly=True, timeout_s=0.5) as reader:
            seen.append(len(reader.contour(trace_id)))
    writer.stdout.read()
    writer.stdout.close()
    assert writer.returncode == 0
    assert seen == sorted(seen)  # a reader only ever sees committed points, in order
    assert any(0 < n < total for n in seen), seen[:10]  # it did read mid-trace


def test_reader_not_blocked_by_open_write_but_second_writer_times_out(tmp_path):
    db = tmp_path / "lib.db"
    trace_id, contour = stored_circle(db, n=10)
    blocker = sqlite3.connect(db, isolation_level=None)
    blocker.execute("BEGIN IMMEDIATE")
    blocker.execute("DELETE FROM points")  # uncommitted
    try:
        with Library.open(db, readonly=True, timeout_s=0.1) as reader:
            assert len(reader.contour(trace_id)) == 10
        with Library.open(db, timeout_s=0.1) as writer:
            with pytest.raises(StoreError, match=r"lib\.db: cannot begin a trace: database is locked"):
                begin(writer)
    finally:
        blocker.execute("ROLLBACK")
        blocker.close()


# --- bad files -------------------------------------------------------------------------------

def one_line_store_error(path: Path, **options) -> str:
    with pytest.raises(StoreError) as error:
        with Library.open(path, **options) as library:
            library.traces()
    message = str(error.value)
    assert "\n" not in message and str(path) in message
    return message


def test_not_a_database(tmp_path):
    path = tmp_path / "notes.db"
    path.write_text("these are not the droids\n" * 100)
    assert "file is not a database" in one_line_store_error(path)


def test_corrupt_header(tmp_path):
    path = tmp_path / "lib.db"
    stored_circle(path, n=5)
    data = bytearray(path.read_bytes())
    data[0:100] = os.urandom(100)
    path.write_bytes(bytes(data))
    assert "not a database" in one_line_store_error(path)


def test_other_programs_database_is_refused_untouched(tmp_path):
    path = tmp_path / "other.db"
    sqlite3.connect(path).execute("CREATE TABLE accounts (id INTEGER)")
    assert "not a forcetrace part library" in one_line_store_error(path)
    tables = sqlite3.connect(path).execute("SELECT name FROM sqlite_master").fetchall()
    assert tables == [("accounts",)]


def test_newer_schema_is_refused(tmp_path):
    path = tmp_path / "lib.db"
    stored_circle(path, n=1)
    raw = sqlite3.connect(path)
    raw.execute("UPDATE schema_version SET version = 99")
    raw.commit()
    raw.close()
    assert "schema version 99" in one_line_store_error(path)


def test_missing_unwritable_and_directory_paths(tmp_path):
    assert "no such part library" in one_line_store_error(tmp_path / "absent.db", readonly=True)
    assert not (tmp_path / "absent.db").exists()  # read-only open creates nothing
    assert "cannot open" in one_line_store_error(tmp_path / "no" / "dir" / "lib.db")
    assert "is a directory" in one_line_store_error(tmp_path)


def test_readonly_library_refuses_writes(tmp_path):
    path = tmp_path / "lib.db"
    trace_id, _ = stored_circle(path, n=1)
    with Library.open(path, readonly=True) as library:
        with pytest.raises(StoreError, match="read-only"):
            library.delete_trace(trace_id)


def test_metrics_json_has_no_nan():
    from forcetrace.store.records import finite_json

    cleaned = finite_json({"rms_error_mm": float("nan"), "series": [1.0, float("inf")]})
    assert json.loads(json.dumps(cleaned, allow_nan=False)) == {"rms_error_mm": None,
                                                                "series": [1.0, None]}
