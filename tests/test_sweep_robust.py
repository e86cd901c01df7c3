"""A sweep that is honest under bad plans, failing runs, cut tables and signals: plans bounded
and references checked before anything runs; a relative plug-in path works on a worker started
elsewhere (a file the workers cannot read is refused before the sweep starts); failed runs make
exit 1 and are named; a row cut while it was written is dropped and run again; SIGTERM leaves
the summary and the resume command."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from forcetrace.cli import main
from processes import dask, dask_scheduler
from forcetrace.arms import default_arm
from forcetrace.errors import UsageError
from forcetrace.sweep.plan import MAX_RUNS, SweepPlan, absolute_plugin, parse_seeds
from forcetrace.sweep.table import drop_partial_row, read_rows

pytestmark = pytest.mark.slow

SRC = Path(__file__).resolve().parent.parent / "src"
DISC = {"name": "disc", "circle": {"radius": 0.006}}
FAILS_ON_WORKERS = ("from forcetrace.algorithms import paper\n"
                    "def make(setup):\n"
                    "    from distributed import get_worker\n"
                    "    try:\n"
                    "        get_worker()\n"
                    "    except ValueError:\n"
                    "        return paper(setup)  # on the client: fine\n"
                    "    raise RuntimeError('no licence on this worker')\n")


@pytest.fixture
def disc(tmp_path: Path) -> str:
    path = tmp_path / "disc.json"
    path.write_text(json.dumps(DISC))
    return str(path)


def _sweep(*args: str, cwd: Path, env: dict | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "forcetrace.cli", "sweep", *args], cwd=cwd,
                            env={**os.environ, "PYTHONPATH": str(SRC), **(env or {})},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_plans_are_bounded_and_the_reference_checked_before_anything_runs(disc, tmp_path, capsys):
    t0 = time.perf_counter()
    with pytest.raises(UsageError, match=f"100000000000 runs .* at most {MAX_RUNS}"):
        SweepPlan.build(shapes=[disc], seeds=parse_seeds("0-99999999999"), profile="ideal",
                        algorithms=["paper"], arm=default_arm())
    with pytest.raises(UsageError, match=f"at most {MAX_RUNS}"):
        SweepPlan.build(shapes=[disc], seeds=[0], profile="ideal", algorithms=["paper"],
                        random_places=100_000_000, arm=default_arm())
    assert time.perf_counter() - t0 < 2.0
    table = tmp_path / "t.csv"
    for argv in (["--seeds", "0-99999999999"], ["--random-place", "100000000"], ["--reference", "nope"]):
        assert main(["sweep", "--shape", disc, *argv, "--out", str(table)]) == 2
        (line,) = capsys.readouterr().err.strip().splitlines()
        assert "error" in line and not table.exists()


def test_a_plugin_path_is_made_absolute(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert absolute_plugin("plug.py:make") == f"{tmp_path / 'plug.py'}:make"
    assert absolute_plugin("paper") == "paper"
    assert absolute_plugin("forcetrace.algorithms:paper") == "forcetrace.algorithms:paper"


def test_failed_runs_make_exit_1_say_how_many_and_why_and_stay_out_of_the_plot(disc, tmp_path):
    (tmp_path / "plug.py").write_text(FAILS_ON_WORKERS)
    out = tmp_path / "t.csv"
    process = _sweep("--shape", disc, "--seeds", "0-1", "--algorithm", "paper", "--algorithm",
                     "plug.py:make", "--workers", "1", "--out", str(out), "--json", cwd=tmp_path)
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 1, stderr
    summary = json.loads(stdout.strip().splitlines()[-1])
    assert summary["runs"] == 4 and summary["failed"] == 2
    (reason,) = summary["failures"]
    assert "no licence on this worker" in reason and summary["failures"][reason] == 2
    assert "2 of 4 runs failed or did not close: 2 x " in stderr and "no licence" in stderr
    rows = read_rows(str(out))
    assert sum(r["exit"] != 0 for r in rows) == 2
    from forcetrace.sweep.figure import sweep_figure

    figure = sweep_figure(rows, title="t")
    time_panel = figure.axes[3]  # wall time per run: only the two runs that ran
    dots = sum(len(c.get_offsets()) for c in time_panel.collections)
    assert dots == 2
    picture = tmp_path / "t.png"
    assert main(["sweep-plot", str(out), "-o", str(picture)]) == 0


def test_resume_after_the_last_row_was_cut_has_every_row_once(disc, tmp_path):
    out = tmp_path / "t.csv"
    args = ["--shape", disc, "--seeds", "0-2", "--workers", "1", "--json"]
    first = _sweep(*args, "--out", str(out), cwd=tmp_path)
    first.communicate(timeout=300)
    assert first.returncode == 0
    whole = out.read_bytes()
    last_start = whole.rstrip(b"\r\n").rfind(b"\n") + 1
    key_end = whole.index(b",", last_start) + 1
    for cut in (key_end, last_start + (len(whole) - last_start) // 2):  # right after the key; mid-row
        out.write_bytes(whole[:cut])
        assert len(read_rows(str(out))) == 2  # the cut row is not a row
        resumed = _sweep(*args, "--resume", str(out), cwd=tmp_path)
        stdout, stderr = resumed.communicate(timeout=300)
        assert resumed.returncode == 0, stderr
        assert "dropped its last row, cut while it was written" in stderr
        rows = read_rows(str(out))
        summary = json.loads(stdout.strip().splitlines()[-1])
        assert len(rows) == 3 and len({r["run"] for r in rows}) == 3  # every row once
        assert summary["runs"] == len(rows) and summary["ran"] == 1
        assert all(r["status"] == "complete" for r in rows)
    assert drop_partial_row(str(out)) == 0


def test_sigterm_writes_the_summary_and_the_resume_command(disc, tmp_path):
    out = tmp_path / "t.csv"
    process = _sweep("--shape", disc, "--seeds", "0-40", "--workers", "1", "--out", str(out),
                     "--json", cwd=tmp_path)
    try:
        deadline = time.monotonic() + 120
        while not (out.exists() and read_rows(str(out))):
            assert process.poll() is None and time.monotonic() < deadline
            time.sleep(0.2)
        process.send_signal(signal.SIGTERM)
        stdout, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 1
    assert "interrupted by SIGTERM" in stderr and "resume with: forcetrace sweep" in stderr
    summary = json.loads(stdout.strip().splitlines()[-1])
    assert summary["finished"] is False and summary["runs"] == len(read_rows(str(out))) < 41


def test_a_relative_plugin_path_runs_on_a_worker_started_elsewhere(tmp_path):
    here, elsewhere = tmp_path / "here", tmp_path / "elsewhere"
    here.mkdir()
    elsewhere.mkdir()
    (here / "disc.json").write_text(json.dumps(DISC))
    (here / "plug.py").write_text("from forcetrace.algorithms import paper as make\n")
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    with dask_scheduler(tmp_path / "scheduler.json", env=env, cwd=elsewhere) as (address, processes):
        processes.append(dask("worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                              "--host", "127.0.0.1", env=env, cwd=elsewhere))
        shape = str(here / "disc.json")
        ran = _sweep("--shape", shape, "--algorithm", "plug.py:make", "--scheduler", address,
                     "--out", str(here / "t.csv"), "--json", cwd=here)
        stdout, stderr = ran.communicate(timeout=300)
        refused = _sweep("--shape", "disc.json", "--scheduler", address, "--out",
                         str(here / "refused.csv"), cwd=here)
        _, refusal = refused.communicate(timeout=120)
    assert ran.returncode == 0, stderr
    (row,) = read_rows(str(here / "t.csv"))
    assert row["status"] == "complete" and row["algorithm"] == f"{here / 'plug.py'}:make"
    assert refused.returncode == 2 and not (here / "refused.csv").exists()
    (line,) = refusal.strip().splitlines()
    assert f"--shape disc.json: the Dask worker" in line and f"(in {elsewhere})" in line
