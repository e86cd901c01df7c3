"""The part library nothing can overwrite, merge or crash (issue 14): ids never reused, a
recording trace cannot be deleted, damaged rows are listed, read-only libraries are readable,
names cannot drive the terminal, output paths never land on the library or an input, exports
import back, and everything stored or printed is strict JSON."""

from __future__ import annotations

import csv
import json
import math
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fakes import operator_start
from test_store import SRC, begin, circle_contour, stored_circle

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY
from forcetrace.contour import TraceStatus
from forcetrace.errors import StoreError
from forcetrace.store import Library, export_csv
from forcetrace.store.importing import import_csv
from forcetrace.strictjson import dumps

ENV = {**os.environ, "PYTHONPATH": str(SRC)}


def forcetrace(*args, cwd=None, preexec_fn=None, timeout=120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "forcetrace.cli", *map(str, args)], env=ENV,
                          capture_output=True, text=True, timeout=timeout, cwd=cwd,
                          preexec_fn=preexec_fn)


class _Ran:
    """What `cli` returns: like a CompletedProcess (returncode, stdout, stderr)."""

    def __init__(self, returncode: int, stdout: str, stderr: str) -> None:
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def cli(capsys, *args) -> _Ran:
    """The command line in this process (fast: no interpreter start); output captured."""
    from forcetrace.cli import main

    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return _Ran(code, out, err)


def one_line_exit_2(result: subprocess.CompletedProcess, mentions: str) -> None:
    assert "Traceback" not in result.stderr + result.stdout
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and mentions.lower() in lines[0].lower(), result.stderr


# --- ids, deleting ------------------------------------------------------------------------------

def test_ids_are_never_reused_after_a_delete(tmp_path):
    with Library.open(tmp_path / "lib.db") as library:
        first, second = begin(library), begin(library)
        library.finish_trace(second, TraceStatus.COMPLETE, {})
        library.finish_trace(first, TraceStatus.COMPLETE, {})
        library.delete_trace(second)
        third = begin(library)
    assert (first, second, third) == (1, 2, 3)


def test_a_version_1_library_is_upgraded_and_keeps_its_traces(tmp_path):
    path = tmp_path / "old.db"
    stored_circle(path, n=5)
    raw = sqlite3.connect(path)  # rebuild the file as version 1 had it (no AUTOINCREMENT)
    raw.executescript("""PRAGMA foreign_keys = OFF; BEGIN;
        CREATE TABLE t1 AS SELECT id, part_id, shape, outline_table_m, table_origin_x_m,
            table_origin_y_m, probe_radius_m, profile, algorithm, parameters, seed, status,
            started_utc, finished_utc, metrics FROM traces;
        DROP TABLE traces; ALTER TABLE t1 RENAME TO traces;
        UPDATE schema_version SET version = 1; COMMIT;""")
    raw.close()
    with Library.open(path, readonly=True) as library:  # read as it is
        assert library.traces()[0].points == 5
    with Library.open(path) as library:
        assert len(library.contour(1)) == 5 and begin(library) == 2
        library.finish_trace(2, TraceStatus.FAILED, {})
        library.delete_trace(2)
        assert begin(library) == 3


def test_a_trace_still_recording_cannot_be_deleted_but_a_dead_ones_can(tmp_path):
    path = tmp_path / "lib.db"
    with Library.open(path) as library:
        running = begin(library)  # recorded by this (live) process
        with pytest.raises(StoreError, match="still being recorded"):
            library.delete_trace(running)
    result = forcetrace("parts", "delete", running, "--db", path, "--yes")
    one_line_exit_2(result, "still being recorded")
    assert Library.open(path, readonly=True).trace(running).points == 0
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    raw = sqlite3.connect(path)
    raw.execute("UPDATE traces SET recorder_pid = ? WHERE id = ?", (int(dead), running))
    raw.commit()
    raw.close()
    assert forcetrace("parts", "delete", running, "--db", path, "--yes").returncode == 0


def test_parts_delete_asks_on_a_terminal_and_yes_skips_it(tmp_path):
    pexpect = pytest.importorskip("pexpect")
    path = tmp_path / "lib.db"
    stored_circle(path, n=3)
    stored_circle(path, n=4)
    child = pexpect.spawn(sys.executable, ["-m", "forcetrace.cli", "parts", "delete", "1",
                                           "--db", str(path)], env=ENV, encoding="utf-8", timeout=60)
    child.expect(r"delete trace 1 .*\[y/N\]")
    child.sendline("n")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 1 and "kept trace 1" in child.before
    assert [r.trace_id for r in Library.open(path, readonly=True).traces()] == [1, 2]
    child = pexpect.spawn(sys.executable, ["-m", "forcetrace.cli", "parts", "delete", "1",
                                           "--db", str(path), "--yes"], env=ENV, encoding="utf-8",
                          timeout=60)
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0 and "deleted trace 1" in child.before
    assert [r.trace_id for r in Library.open(path, readonly=True).traces()] == [2]


# --- damaged rows, read-only folders, names -----------------------------------------------------

DAMAGE = {
    "metrics": "UPDATE traces SET metrics = '{\"rms_error_mm\": NaN}' WHERE id = 2",
    "parameters": "UPDATE traces SET parameters = '[1, 2' WHERE id = 2",
    "outline": "UPDATE traces SET outline_table_m = '\"not an outline\"' WHERE id = 2",
    "origin": "UPDATE traces SET table_origin_x_m = 9e999 WHERE id = 2",
    "metrics-not-dict": "UPDATE traces SET metrics = '[1]' WHERE id = 2",
}


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_a_damaged_row_is_listed_as_damaged_never_a_traceback(tmp_path, damage, capsys):
    path = tmp_path / "lib.db"
    stored_circle(path, n=3)
    stored_circle(path, n=4)
    raw = sqlite3.connect(path)
    raw.execute("PRAGMA ignore_check_constraints = ON")
    raw.execute(DAMAGE[damage])
    raw.commit()
    raw.close()
    listing = cli(capsys, "parts", "list", "--db", path)
    assert listing.returncode == 0 and "Traceback" not in listing.stderr, listing.stderr
    assert "damaged" in listing.stdout and "complete" in listing.stdout  # trace 1 still listed
    as_json = cli(capsys, "parts", "list", "--db", path, "--json")
    records = json.loads(as_json.stdout, parse_constant=lambda name: pytest.fail(name))
    assert [r["damage"] is not None for r in records] == [False, True]
    assert cli(capsys, "parts", "show", "2", "--db", path).returncode == 0
    one_line_exit_2(cli(capsys, "parts", "export", "2", "--db", path, "--csv", tmp_path / "o.csv"),
                    "damaged")


def test_a_point_stored_as_text_is_named_not_a_traceback(tmp_path):
    path = tmp_path / "lib.db"
    stored_circle(path, n=3)
    raw = sqlite3.connect(path)
    raw.execute("UPDATE points SET x_m = 'abc' WHERE trace_id = 1 AND idx = 1")
    raw.commit()
    raw.close()
    assert forcetrace("parts", "list", "--db", path).returncode == 0
    one_line_exit_2(forcetrace("parts", "export", "1", "--db", path, "--csv", tmp_path / "o.csv"),
                    "point 1 of trace 1 is damaged: x_m")


def _as_nobody():  # root ignores folder permissions; a read-only folder needs another user
    if os.getuid() == 0:
        os.setgid(65534)
        os.setuid(65534)


def test_a_library_in_a_read_only_folder_can_be_listed_and_shown():
    import shutil
    import tempfile

    folder = Path(tempfile.mkdtemp(prefix="forcetrace-ro-"))  # a folder another user can enter
    path = folder / "lib.db"
    stored_circle(path, n=6)
    os.chmod(path, 0o444)
    os.chmod(folder, 0o555)
    try:
        listing = forcetrace("parts", "list", "--db", path, "--json", preexec_fn=_as_nobody)
        assert listing.returncode == 0, listing.stderr
        assert json.loads(listing.stdout)[0]["points"] == 6
        shown = forcetrace("parts", "show", "1", "--db", path, "--json", preexec_fn=_as_nobody)
        assert shown.returncode == 0 and json.loads(shown.stdout)["points"] == 6, shown.stderr
    finally:
        os.chmod(folder, 0o755)
        shutil.rmtree(folder)


def test_names_are_printed_with_control_characters_escaped(tmp_path):
    path = tmp_path / "lib.db"
    with Library.open(path) as library:
        trace_id = begin(library, shape="evil\x1b[2J\x1b]0;owned\x07\nname", part="p\x1b[31m")
        library.finish_trace(trace_id, TraceStatus.COMPLETE, {})
    for action in (("list",), ("show", "1")):
        result = forcetrace("parts", *action, "--db", path)
        assert result.returncode == 0 and "\x1b" not in result.stdout and "\x07" not in result.stdout
        assert "\\x1b[2J" in result.stdout.replace("\n", "")


# --- output paths -------------------------------------------------------------------------------

@pytest.mark.parametrize("option,target", [("--csv", "lib.db"), ("--svg", "lib.db"),
                                           ("--csv", "lib.db-wal"), ("--svg", "lib.db-shm")])
def test_export_onto_the_library_is_refused_and_the_library_survives(tmp_path, option, target,
                                                                     capsys, monkeypatch):
    stored_circle(tmp_path / "lib.db", n=5)
    monkeypatch.chdir(tmp_path)
    before = (tmp_path / "lib.db").read_bytes()
    result = cli(capsys, "parts", "export", "1", "--db", "lib.db", option, target)
    one_line_exit_2(result, "would overwrite")
    assert (tmp_path / "lib.db").read_bytes() == before
    assert cli(capsys, "parts", "list", "--db", "lib.db").returncode == 0


def test_export_to_one_file_twice_is_refused(tmp_path, capsys, monkeypatch):
    stored_circle(tmp_path / "lib.db", n=5)
    monkeypatch.chdir(tmp_path)
    one_line_exit_2(cli(capsys, "parts", "export", "1", "--db", "lib.db", "--csv", "a.svg",
                        "--svg", "./a.svg"), "would overwrite")


def test_trace_outputs_onto_the_library_or_the_shape_are_refused_before_anything_moves(tmp_path):
    svg = tmp_path / "part.svg"
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg"><rect x="0" y="0" width="40" '
                   'height="40"/></svg>')
    before = svg.read_bytes()
    one_line_exit_2(forcetrace("trace", "--shape", svg, "--plot", svg, "--db", tmp_path / "l.db"),
                    "would overwrite --shape")
    assert svg.read_bytes() == before and not (tmp_path / "l.db").exists()
    stored_circle(tmp_path / "lib.png", n=4)
    library = (tmp_path / "lib.png").read_bytes()
    one_line_exit_2(forcetrace("trace", "--shape", "square", "--db", tmp_path / "lib.png", "--plot",
                               tmp_path / "lib.png"), "would overwrite --db")
    assert (tmp_path / "lib.png").read_bytes() == library


# --- import -------------------------------------------------------------------------------------

def test_an_export_imports_back_point_for_point(tmp_path):
    contour = circle_contour(30)
    contour.points[:] = [type(p)(np.clip(p.q_rad, -0.5, 0.0), p.p_base_m, p.f_base_n, p.t_s)
                         for p in contour.points]  # joint angles within the limits
    with Library.open(tmp_path / "lib.db") as library:
        trace_id = begin(library)
        for point in contour.points:
            library.add_point(trace_id, point)
        library.finish_trace(trace_id, TraceStatus.COMPLETE, {})
    out = tmp_path / "t.csv"
    assert forcetrace("parts", "export", "1", "--db", tmp_path / "lib.db", "--csv", out).returncode == 0
    result = forcetrace("parts", "import", out, "--db", tmp_path / "lib.db", "--json")
    assert result.returncode == 0, result.stderr
    line = json.loads(result.stdout.splitlines()[-1])
    assert line["trace_id"] == 2 and line["points"] == 30
    with Library.open(tmp_path / "lib.db", readonly=True) as library:
        original, imported = library.contour(1), library.contour(2)
        record = library.trace(2)
    assert np.array_equal(original.q_rad, imported.q_rad)  # exact: repr round trip
    assert np.array_equal(original.p_base_m, imported.p_base_m)
    assert np.array_equal(original.f_base_n[:, :2], imported.f_base_n[:, :2])
    assert record.status is TraceStatus.COMPLETE and record.outline_table_m == []


def test_import_accepts_the_unit_suffixed_column_names(tmp_path):
    contour = circle_contour(6)
    contour.points[:] = [type(p)(np.clip(p.q_rad, -0.5, 0), p.p_base_m, p.f_base_n, p.t_s)
                         for p in contour.points]
    path = tmp_path / "new.csv"
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["t_s", "x_m", "y_m", "z_m", *[f"q{i}_rad" for i in range(1, 6)],
                         "fx_n", "fy_n", "fz_n"])
        for p in contour.points:
            writer.writerow([p.t_s, *p.p_base_m, *p.q_rad, *p.f_base_n])
    back = import_csv(path, geometry=DEFAULT_GEOMETRY)
    assert np.allclose(back.q_rad, contour.q_rad, rtol=0, atol=1e-15)
    assert np.allclose(back.f_base_n, contour.f_base_n, rtol=0, atol=1e-15)


BAD_ROWS = {
    "text": ("abc", "line 3: x_m = 'abc' is not a finite number"),
    "nan": ("nan", "line 3: x_m = 'nan' is not a finite number"),
    "short": (None, "values, the header has"),
}


@pytest.mark.parametrize("case", sorted(BAD_ROWS))
def test_import_names_the_bad_row(tmp_path, case):
    contour = circle_contour(4)
    contour.points[:] = [type(p)(np.zeros(5) - 0.1, p.p_base_m, p.f_base_n, p.t_s)
                         for p in contour.points]
    path = tmp_path / "t.csv"
    export_csv(contour, path)
    lines = path.read_text().splitlines()
    value, message = BAD_ROWS[case]
    cells = lines[2].split(",")
    lines[2] = ",".join(cells[1:]) if value is None else ",".join([value, *cells[1:]])
    path.write_text("\n".join(lines) + "\n")
    result = forcetrace("parts", "import", path, "--db", tmp_path / "lib.db")
    one_line_exit_2(result, message)
    assert not (tmp_path / "lib.db").exists() or not Library.open(tmp_path / "lib.db").traces()


# --- strict JSON --------------------------------------------------------------------------------

def test_nan_metrics_are_stored_and_printed_as_null(tmp_path):
    path = tmp_path / "lib.db"
    with Library.open(path) as library:
        trace_id = begin(library)
        library.finish_trace(trace_id, TraceStatus.FAILED,
                             {"rms_error_mm": math.nan, "x": [math.inf, np.float64(2.0)]})
    raw = sqlite3.connect(path)
    assert raw.execute("SELECT json_valid(metrics), metrics FROM traces").fetchone() == (
        1, '{"rms_error_mm": null, "x": [null, 2.0]}')
    shown = forcetrace("parts", "show", "1", "--db", path, "--json")
    assert json.loads(shown.stdout, parse_constant=lambda c: pytest.fail(c))["metrics"][
        "rms_error_mm"] is None
    assert dumps({"a": np.nan}) == '{"a": null}'


def test_faults_injected_and_calibration_id_are_stored_with_the_trace(tmp_path):
    from collections import Counter
    from dataclasses import replace

    from fakes import FakeWorkstation
    from forcetrace.jobs.session import trace_and_store
    from forcetrace.shapes import load_shape
    from forcetrace.tracing.paper import paper_algorithm
    from forcetrace.tracing.strategies import NoFinisher

    shape = load_shape("square")
    log: Counter = Counter()

    class Injecting(NoFinisher):  # what the fault injection did during the run, and a NaN figure
        def finish(self, result):
            log["spike"] += 2
            result.extras["x"] = math.nan

    ws = FakeWorkstation(shape.placed((0.3, 0)))
    from forcetrace.tracing.config import PAPER_CONFIG

    algorithm = replace(paper_algorithm(config=replace(PAPER_CONFIG, max_points=3), geometry=DEFAULT_GEOMETRY), finisher=Injecting())
    with Library.open(tmp_path / "lib.db") as library:
        outcome = trace_and_store(ws, library, approach=operator_start(shape.placed((0.3, 0))),
                                  shape=shape.name, outline_table_m=shape.vertices_m.tolist(),
                                  algorithm=algorithm, profile="ideal", probe=None, seed=0,
                                  faults_injected=log, calibration_id=7)
        record = library.trace(outcome.trace_id)
    assert record.faults_injected == {"spike": 2} and record.calibration_id == 7
    assert record.metrics["x"] is None and record.metrics["start"]["from"] == "operator"
