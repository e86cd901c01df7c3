"""The paper's algorithm on the paper profile is the reference: its contours stay bit-identical.

`forcetrace trace --shape S --profile paper --seed N` (the table search, then the paper's
algorithm) must record the same points, to the last bit of every joint angle, position, force
and time, as when these digests were taken. A change to the approach, the steps, the band hold,
the watchdog or the simulated paper workstation that alters them fails here; such a change needs
a stated reason and new digests.
"""

from __future__ import annotations

import contextlib
import io
import json

import pytest

from forcetrace.cli import main
from forcetrace.store import Library
from forcetrace.sweep.runone import contour_digest

pytestmark = pytest.mark.slow

GOLDEN = {
    ("square", 0): (536, "aa516110a84aee140a5d021cbdceb55aff265b347ebc38a5e87abbaf39158f75"),
    ("l-notch", 4): (533, "815bc9b0272ee80f9155607288562359d1758b07a1f06079a705d1a39f522fec"),
}


@pytest.mark.parametrize(("shape", "seed"), sorted(GOLDEN))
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
    points, digest = GOLDEN[shape, seed]
    assert len(contour.q_rad) == points
    assert contour_digest(contour.q_rad, contour.p_base_m, contour.f_base_n, contour.t_s) == digest
