"""The paper's algorithm is the reference: its contours stay bit-identical.

Two ways in, both pinned by digest (SHA-256 of joint angles, points, forces and times as float64
bytes, `forcetrace.sweep.runone.contour_digest`):

- `forcetrace trace --shape S --profile paper --seed N` (the table search, then the paper's
  algorithm), as a user runs it;
- a sweep's run (`forcetrace.sweep.runone.run_one`), from its fixed start.

A change to the approach, the steps, the band hold, the watchdog, what the arm is sent or when
the force is read, or to the simulated workstation, that alters them fails here (the motion
channel must not); such a change needs a stated reason (CHANGELOG.md) and new digests.

History of the digests:
- the ideal profile's probe became the paper's 8 N/mm spring (default traces close on any part):
  its contours changed once there;
- the paper profile was re-identified once, for the paper's analysis: the radial compliance 2.3
  times the tangential (shoulder, elbow and wrist-pitch drives), 0.01 degree of backlash at the
  shoulder and elbow (the play viscous: gear friction there made a stick-slip limit cycle), gear
  eccentricity, and a 0.15 s force read. The ideal profile's digest did not change with it.
"""

from __future__ import annotations

import contextlib
import io
import json

import pytest

from forcetrace.cli import main
from forcetrace.store import Library
from forcetrace.sweep.plan import RunSpec
from forcetrace.sweep.runone import contour_digest, run_one

pytestmark = pytest.mark.slow

GOLDEN_CLI = {
    ("square", 0): (531, "7c96ead5f3ba53ea4a6be8eba3855f08502ecb72cc4d3ba0e180de79ef29ed6d"),
    ("l-notch", 4): (526, "c0b28bd7764de2e2bc7f9e36e535af58f5d186beef1627ba1c115100b719f880"),
}

GOLDEN_SWEEP = {
    RunSpec("square", "0,0,0", 1, "paper", "paper"):
        "1e62736faf1dfd3d7729570f70f4dbfe51f9ebc05fb0664343f26b7675185e6a",
    RunSpec("star", "0,0,10", 3, "ideal", "paper"):
        "05d13d26708f4c68b3e318cd45544c99818d9fe510cb28a7d47e43df24e5a9e2",
}


@pytest.mark.parametrize(("shape", "seed"), sorted(GOLDEN_CLI))
def test_the_paper_algorithm_on_the_paper_profile_records_the_golden_contour(shape, seed, tmp_path):
    db = tmp_path / "golden.db"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["trace", "--shape", shape, "--profile", "paper", "--seed", str(seed),
                     "--db", str(db), "--json", "--quiet"])
    report = json.loads(out.getvalue().strip().splitlines()[-1])
    assert code == 0 and report["closed"], report["message"]
    with Library.open(str(db)) as library:
        contour = library.contour(report["trace_id"])
    points, digest = GOLDEN_CLI[shape, seed]
    assert len(contour.q_rad) == points
    assert contour_digest(contour.q_rad, contour.p_base_m, contour.f_base_n, contour.t_s) == digest


@pytest.mark.parametrize("spec", list(GOLDEN_SWEEP), ids=lambda spec: spec.key)
def test_the_paper_algorithms_sweep_contours_are_bit_identical(spec):
    row = run_one(spec)
    assert row["status"] == "complete", row["error"] or row["message"]
    assert row["contour_sha256"] == GOLDEN_SWEEP[spec]
