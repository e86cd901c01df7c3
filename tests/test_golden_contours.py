"""The paper algorithm's golden contours: the digest (SHA-256 of joint angles, points, forces and
times as float64 bytes) of two sweep runs, pinned. Any change to what the arm is sent or when
the force is read during a normal trace changes them (the motion channel must not)."""

from __future__ import annotations

import pytest

from forcetrace.sweep.plan import RunSpec
from forcetrace.sweep.runone import run_one

GOLDEN = {
    RunSpec("square", "0,0,0", 1, "paper", "paper"):
        "49c193498a20f1e9b714bec1598654882d53f6948297979966195ab971638759",
    # the ideal profile's probe became the paper's 8 N/mm spring (default traces close on any
    # part): its contours changed once there, the paper profile's did not
    RunSpec("star", "0,0,10", 3, "ideal", "paper"):
        "05d13d26708f4c68b3e318cd45544c99818d9fe510cb28a7d47e43df24e5a9e2",
}


@pytest.mark.parametrize("spec", list(GOLDEN), ids=lambda spec: spec.key)
def test_the_paper_algorithms_contours_are_bit_identical(spec):
    row = run_one(spec)
    assert row["status"] == "complete", row["error"] or row["message"]
    assert row["contour_sha256"] == GOLDEN[spec]
