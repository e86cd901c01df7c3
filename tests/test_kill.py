"""Durable recording: `forcetrace trace` SIGKILLed at random moments keeps every point it reported.

Each run starts a real trace on the MuJoCo workstation with --progress (one JSON line per point,
printed after the point is committed), kills it with SIGKILL after a random number of reported
points plus a random fraction of a point's time, then checks the library: it passes
`pragma integrity_check`, the trace is marked running (shown as incomplete by `parts list`),
and every reported point is stored, bit for bit, in order.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from forcetrace.contour import TraceStatus
from forcetrace.store import Library

pytestmark = pytest.mark.slow
SRC = Path(__file__).resolve().parents[1] / "src"
ENV = {**os.environ, "PYTHONPATH": str(SRC)}


def start_trace(db: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "forcetrace.cli", "trace", "--shape", "square",
                             "--db", str(db), "--progress"], env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)


@pytest.mark.parametrize("run", range(4))
def test_sigkill_at_a_random_moment_keeps_every_reported_point(tmp_path, run):
    rng = np.random.default_rng([run, 0x6B11])
    kill_after = int(rng.integers(1, 400))  # the square has about 540 points
    db = tmp_path / "lib.db"
    tracer = start_trace(db)
    reported = []
    while len(reported) < kill_after:
        line = tracer.stdout.readline()
        assert line, f"the trace ended before {kill_after} points"
        reported.append(json.loads(line)["progress"])
    time.sleep(float(rng.uniform(0, 0.01)))  # a random moment inside the next point's commit
    tracer.send_signal(signal.SIGKILL)
    tracer.wait(timeout=10)
    tracer.stdout.close()
    with Library.open(db, readonly=True) as library:
        assert library.integrity_check() == "ok"
        (record,) = library.traces()
        contour = library.contour(record.trace_id)
    assert record.status is TraceStatus.RUNNING
    assert len(contour) >= len(reported)  # points committed after the last report may be there
    assert [r["point"] for r in reported] == list(range(1, len(reported) + 1))
    assert np.array_equal(np.array([r["p_base_m"] for r in reported]), contour.p_base_m[:len(reported)])
    assert np.array_equal(np.array([r["t_s"] for r in reported]), contour.t_s[:len(reported)])


def test_parts_list_shows_a_killed_trace_as_incomplete(tmp_path):
    db = tmp_path / "lib.db"
    tracer = start_trace(db)
    for _ in range(5):
        assert tracer.stdout.readline()
    tracer.send_signal(signal.SIGKILL)
    tracer.wait(timeout=10)
    tracer.stdout.close()
    listing = subprocess.run([sys.executable, "-m", "forcetrace.cli", "parts", "list", "--db", str(db)],
                             env=ENV, capture_output=True, text=True, timeout=60)
    assert listing.returncode == 0, listing.stderr
    assert "incomplete" in listing.stdout
