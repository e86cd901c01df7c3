"""Live progress on a terminal, silence in pipes, and a closed stdout that ends quietly."""

from __future__ import annotations

import io
import json
import os
import re
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from forcetrace.contour import ContourPoint
from forcetrace.terminal.progress import CountProgress, TraceProgress

SRC = str(Path(__file__).resolve().parents[1] / "src")
READING = re.compile(r"(\d+) points  ([\d.]+) mm  ([\d.]+) oz  workstation ([\d.]+) s")


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": SRC, "COLUMNS": "120"}


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "forcetrace.cli", *args]


def _point(x_m: float, t_s: float) -> ContourPoint:
    return ContourPoint(np.zeros(5), np.array([x_m, 0.0, 0.02]), np.array([2.78, 0.0, 0.0]), t_s)


def _terminal(buffer: io.StringIO):
    from rich.console import Console

    return Console(file=buffer, force_terminal=True, width=120)


def test_trace_progress_counts_points_perimeter_force_and_time():
    """Three points 1 mm apart: 2.0 mm so far, |F| 2.78 N = 10.0 oz, the newest time."""
    buffer = io.StringIO()
    with TraceProgress("trace circle", console=_terminal(buffer), min_redraw_s=0.0) as progress:
        for i in range(3):
            progress.on_point(_point(0.3 + 0.001 * i, 1.5 * i))
    readings = READING.findall(buffer.getvalue())
    assert readings[-1] == ("3", "2.0", "10.0", "3.0")
    assert len(set(readings)) == 3 and progress.redraws >= 4  # start, 3 points (and the close)


def test_nothing_is_drawn_when_not_a_terminal_or_quiet():
    from rich.console import Console

    for console, quiet in ((Console(file=io.StringIO()), False), (_terminal(io.StringIO()), True)):
        with CountProgress("retrace 1", total=2, unit="moves", console=console, quiet=quiet) as p:
            p.step(t_s=0.1)
            p.step(t_s=0.2)
        assert console.file.getvalue() == "" and not p.enabled



class _NoIsatty:
    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        pass


def _closed() -> io.StringIO:
    closed = io.StringIO()
    closed.close()
    return closed


@pytest.mark.parametrize("stderr", [None, _closed(), _NoIsatty()], ids=["none", "closed", "no-isatty"])
def test_a_missing_or_closed_stderr_shows_nothing_and_does_not_crash(stderr, monkeypatch):
    """(`forcetrace trace ... 2>&-` leaves sys.stderr None: the trace exited 1 with no JSON line)"""
    for name in ("FORCE_COLOR", "TTY_COMPATIBLE", "TTY_INTERACTIVE"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(sys, "stderr", stderr)
    with TraceProgress("trace square") as progress:
        progress.on_point(_point(0.30, 0.1))
    assert not progress.enabled


def test_force_color_draws_the_live_line_on_a_stderr_that_is_no_tty(monkeypatch):
    monkeypatch.setenv("FORCE_COLOR", "1")
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    with TraceProgress("trace square") as progress:
        for i in range(3):
            progress.on_point(_point(0.30 + 0.001 * i, 0.1 * (i + 1)))
    assert progress.enabled and READING.search(sys.stderr.getvalue())


@pytest.mark.slow
def test_paper_trace_in_a_terminal_shows_live_progress_and_piped_shows_none(tmp_path):
    """In a pseudo-terminal at least three distinct readings appear before the trace ends;
    the same trace with stderr piped writes nothing there."""
    pexpect = pytest.importorskip("pexpect")
    args = ["trace", "--shape", "circle", "--profile", "paper"]
    child = pexpect.spawn(sys.executable, ["-m", "forcetrace.cli", *args, "--db", str(tmp_path / "a.db")],
                          env=_env(), encoding="utf-8", timeout=600, dimensions=(24, 120))
    output = child.read()
    child.close()
    assert child.exitstatus == 0, output[-500:]
    readings = READING.findall(output)
    assert len(set(readings)) >= 3, output[-500:]
    counts = [int(r[0]) for r in readings]
    assert counts == sorted(counts)  # drawn as the trace goes, never backwards
    piped = subprocess.run(_cli(*args, "--db", str(tmp_path / "b.db"), "--json"), env=_env(),
                           capture_output=True, text=True, timeout=600)
    assert piped.returncode == 0 and piped.stderr == ""
    assert json.loads(piped.stdout.splitlines()[-1])["points"] > 0


@pytest.mark.slow
def test_progress_into_head_ends_quietly_and_leaves_the_trace_aborted(tmp_path):
    """`trace --progress | head -1`: one progress line, nothing on stderr; the trace is kept as
    aborted (with the points it has) and the arm was lifted off the part."""
    db = tmp_path / "lib.db"
    command = " ".join(_cli("trace", "--shape", "circle", "--progress", "--db", str(db))) + " | head -1; exit ${PIPESTATUS[0]}"
    done = subprocess.run(["bash", "-c", command], env=_env(), capture_output=True, text=True,
                          timeout=600)
    assert done.stderr == "" and done.returncode == 1  # ran, did not finish
    assert list(json.loads(done.stdout)) == ["progress"]
    with sqlite3.connect(db) as connection:
        (status,) = connection.execute("SELECT status FROM traces").fetchone()
    assert status == "aborted"


@pytest.mark.slow
def test_trace_video_closeup_writes_the_file_and_says_where(tmp_path):
    """`trace --video x.gif --camera closeup`: the GIF exists with frames of the asked size and
    stderr has exactly one line saying where it went."""
    from PIL import Image

    video = tmp_path / "x.gif"
    done = subprocess.run(_cli("trace", "--shape", "circle", "--video", str(video), "--camera", "closeup",
                               "--size", "160x112", "--video-every", "60", "--db", str(tmp_path / "v.db")),
                          env=_env(), capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    assert done.stderr.count(f"wrote {video}") == 1 and len(done.stderr.splitlines()) == 1
    with Image.open(video) as gif:
        assert gif.size == (160, 112) and gif.n_frames >= 3


def test_progress_into_a_stalled_pipe_does_not_hold_up_the_trace(tmp_path):
    """`trace --progress | (sleep ...; cat)`: nobody reads stdout (a 4 KB pipe, full after ~40
    lines), yet the trace finishes and is stored complete while the reader still sleeps; only
    then is stdout read: every line a progress line or the JSON summary, the summary last."""
    import fcntl
    import time

    db = tmp_path / "lib.db"
    read_end, write_end = os.pipe()
    fcntl.fcntl(write_end, 1031, 4096)  # F_SETPIPE_SZ: the smallest pipe Linux gives
    child = subprocess.Popen(_cli("trace", "--shape", "square", "--progress", "--json", "--db", str(db)),
                             env=_env(), stdout=write_end, stderr=subprocess.PIPE)
    os.close(write_end)
    try:
        deadline = time.monotonic() + 300
        status = "running"
        while status == "running" and time.monotonic() < deadline and child.poll() is None:
            time.sleep(0.5)
            if db.exists():
                with sqlite3.connect(db) as connection:
                    row = connection.execute("SELECT status FROM traces").fetchone()
                status = row[0] if row else "running"
        assert status == "complete"  # finished while stdout was not read at all
        with os.fdopen(read_end, "r") as reader:
            lines = reader.read().splitlines()
        assert child.wait(timeout=120) == 0
    finally:
        if child.poll() is None:
            child.kill()
    *progress, summary = [json.loads(line) for line in lines]
    assert progress and all(list(line) == ["progress"] for line in progress)
    assert summary["closed"] is True and summary["points"] >= len(progress)
