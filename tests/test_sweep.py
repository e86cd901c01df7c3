"""`forcetrace sweep`: rows equal sequential runs and `forcetrace trace`; a killed worker costs a
retry, never a lost or duplicated row; a run that raises is a row with its error.

Kept lean: the ideal profile and a 6 mm disc (a quarter of the square's perimeter).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from forcetrace.arms import default_arm
from forcetrace.cli import main
from processes import dask, dask_scheduler
from forcetrace.errors import UsageError
from forcetrace.store import Library
from forcetrace.sweep.engine import embedded_cluster, sweep
from forcetrace.sweep.plan import SweepPlan, parse_seeds
from forcetrace.sweep.runone import VARIABLE_COLUMNS, contour_digest, run_one
from forcetrace.sweep.table import read_rows

pytestmark = pytest.mark.slow

SRC = Path(__file__).resolve().parent.parent / "src"
PLUGIN = f"{SRC.parent / 'examples' / 'custom_step.py'}:make_algorithm"
DISC = {"name": "disc", "circle": {"radius": 0.006}}


@pytest.fixture
def disc(tmp_path: Path) -> str:
    path = tmp_path / "disc.json"
    path.write_text(json.dumps(DISC))
    return str(path)


def _fixed(row: dict) -> dict:
    """A row without the columns that depend on where and when it ran."""
    return {k: v for k, v in row.items() if k not in VARIABLE_COLUMNS}


def _cli(argv: list[str]) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv)
    return code, out.getvalue()


def test_a_local_cluster_sweep_equals_sequential_runs_row_for_row(disc, tmp_path):
    runs = SweepPlan.build(arm=default_arm(), shapes=[disc], seeds=range(2), profile="ideal", algorithms=["paper"],
                           places=["0,0,0", "0.01,0,30"]).runs
    gone_file = tmp_path / "gone.json"
    gone_file.write_text(json.dumps(DISC))
    gone = SweepPlan.build(arm=default_arm(), shapes=[str(gone_file)], seeds=[0], profile="ideal",
                           algorithms=["paper"]).runs
    gone_file.unlink()  # this run raises on the worker: a row with its error, not a dead sweep
    specs = [runs[0], runs[3]] + gone  # two placements, two arms, one run that raises
    with embedded_cluster(workers=2) as client:
        rows = {row["run"]: row for row in sweep(client, specs)}
    assert sorted(rows) == sorted(s.key for s in specs)
    sequential = {s.key: run_one(s) for s in specs}
    for key, row in rows.items():
        assert _fixed(row) == _fixed(sequential[key])  # exact: same floats, same contour digest
        assert row["worker"].startswith("tcp://127.0.0.1:")
    error = rows[gone[0].key]
    assert error["status"] == "error" and error["exit"] == 2 and "gone.json" in error["error"]
    assert all(rows[s.key]["status"] == "complete" for s in specs[:2])


def test_a_sweep_row_is_the_trace_commands_result_with_the_same_arguments(disc, tmp_path):
    out = tmp_path / "r.csv"
    code, text = _cli(["sweep", "--shape", disc, "--place", "0.005,-0.01,45", "--seeds", "1",
                       "--profile", "ideal", "--algorithm", "paper", "--algorithm", PLUGIN,
                       "--workers", "1", "--out", str(out), "--json"])
    assert code == 0
    summary = json.loads(text.strip().splitlines()[-1])
    assert summary["runs"] == 2 and summary["failed"] == 0 and summary["runs_per_s"] > 0
    assert set(summary["by_shape"][disc]["paper"]["rms_error_mm"]) == {"median", "p95", "max"}
    rows = {row["algorithm"]: row for row in read_rows(str(out))}
    assert rows.keys() == {"paper", PLUGIN}  # the plug-in by its spec, resolved on the worker
    for spec, name in (("paper", "paper"), (PLUGIN, "custom-step")):
        row = rows[spec]
        db = tmp_path / f"{name}.db"
        code, text = _cli(["trace", "--shape", disc, "--place", row["place"], "--seed", "1",
                           "--profile", "ideal", "--algorithm", spec, "--db", str(db), "--json"])
        traced = json.loads(text.strip().splitlines()[-1])
        assert traced.pop("algorithm") == name
        for key, value in traced.items():
            if key in ("trace_id", "wall_time_s"):
                continue
            cell = row[key] if key in row else json.loads(row["other"])[key]
            expected = json.dumps(value, sort_keys=True) if isinstance(value, (dict, list)) else value
            assert cell == expected, (spec, key)  # exact, floats to the last bit
        with Library.open(str(db)) as library:
            contour = library.contour(traced["trace_id"])
        assert row["contour_sha256"] == contour_digest(contour.q_rad, contour.p_base_m,
                                                       contour.f_base_n, contour.t_s)
    assert rows[PLUGIN]["points"] != rows["paper"]["points"]  # the plug-in's own steps ran
    code = main(["sweep", "--shape", disc, "--seeds", "1", "--out", str(out)])
    assert code == 2  # never overwrites a table it was not asked to resume
    picture = tmp_path / "r.png"
    assert main(["sweep-plot", str(out), "-o", str(picture)]) == 0
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_without_the_sweep_extra_the_sweep_is_one_line_and_exit_2(disc, capsys, monkeypatch):
    import importlib.util

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "distributed" else find_spec(name, *a))
    assert main(["sweep", "--shape", disc, "--out", "x.csv"]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "distributed" in line and "pip install 'forcetrace[sweep]'" in line


def test_seeds_placements_and_algorithms_are_checked_before_anything_runs(disc, capsys, tmp_path):
    assert list(parse_seeds("0-3")) == [0, 1, 2, 3] and list(parse_seeds("7")) == [7]
    broken = tmp_path / "broken.py"
    broken.write_text("def make_algorithm(setup):\n    return 42\n")
    table = tmp_path / "x.csv"
    for argv in (["--seeds", "3-1"], ["--place", "0.2,0,0"], ["--shape", "no-such-shape"],
                 ["--algorithm", "no-such-algorithm"], ["--algorithm", f"{tmp_path}/none.py:make"],
                 ["--algorithm", f"{broken}:make_algorithm"]):
        assert main(["sweep", "--shape", disc, *argv, "--out", str(table)]) == 2
        (line,) = capsys.readouterr().err.strip().splitlines()
        assert "error" in line and not table.exists()
    calibrating = tmp_path / "calibrating.py"
    calibrating.write_text("from forcetrace.algorithms import improved as calibrated\n")
    plan = SweepPlan.build(arm=default_arm(), shapes=[disc], seeds=[0], profile="ideal", reference="square",
                           algorithms=["paper", "improved", PLUGIN, f"{calibrating}:calibrated"])
    assert [s.reference for s in plan.runs] == [None, "square", None, "square"]  # as they use one


def read_rows_if_any(table: Path) -> list[dict]:
    """The complete rows of a table being written (none while its first row is half written)."""
    try:
        return [r for r in read_rows(str(table)) if r.get("worker")] if table.exists() else []
    except (UsageError, ValueError):
        return []


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_through_a_dask_scheduler_a_killed_worker_costs_a_retry_and_every_row_is_there_once(
        disc, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    with dask_scheduler(tmp_path / "scheduler.json", env=env) as (address, processes):
        ports = [_free_port() for _ in range(2)]
        workers = {f"tcp://127.0.0.1:{port}": dask(
            "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--host",
            "127.0.0.1", "--worker-port", str(port), env=env) for port in ports}
        processes += workers.values()
        out = tmp_path / "r.csv"
        sweep_process = subprocess.Popen(
            [sys.executable, "-m", "forcetrace.cli", "sweep", "--shape", disc, "--seeds", "0-4",
             "--profile", "ideal", "--scheduler", address, "--out", str(out), "--json"],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        while sweep_process.poll() is None and not read_rows_if_any(out):
            time.sleep(0.2)
        first_worker = read_rows_if_any(out)[0]["worker"]
        (busy,) = [w for w in workers if w != first_worker]  # started with it, still running
        workers[busy].send_signal(signal.SIGKILL)  # mid-run: that run is lost and must be redone
        stdout, stderr = sweep_process.communicate(timeout=300)
    assert sweep_process.returncode == 0, stderr
    rows = read_rows(str(out))
    expected = SweepPlan.build(arm=default_arm(), shapes=[disc], seeds=range(5), profile="ideal", algorithms=["paper"])
    assert sorted(r["run"] for r in rows) == sorted(s.key for s in expected.runs)  # each once
    assert all(r["status"] == "complete" and r["error"] is None for r in rows)
    assert json.loads(stdout.strip().splitlines()[-1])["runs"] == 5
    assert sum(r["worker"] == first_worker for r in rows) >= 4  # the lost run was redone there
