"""A hard probe chatters (paper section 4 (iii)): it runs along the contour with the force
flipping across the band, counts the flips and stops, parked, by the paper's criterion."""

from __future__ import annotations

import json

from forcetrace.cli import main


def test_a_stiff_probe_chatters_along_the_contour_and_stops_by_the_papers_criterion(tmp_path, capsys):
    code = main(["trace", "--shape", "square", "--profile", "paper", "--probe", "stiff", "--seed", "0",
                 "--db", str(tmp_path / "lib.db"), "--json", "--quiet"])
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert code == 1 and report["status"] == "failed"
    assert report["points"] >= 50 and report["chatter_flips"] >= 10  # along the contour, not jammed at first touch
    assert report["stopped_safely"] is True  # parked: backed off and lifted
    assert "chattered" in report["message"] and "section 4 (iii)" in report["message"]


def test_a_compliant_probe_does_not_chatter(tmp_path, capsys):
    code = main(["trace", "--shape", "square", "--profile", "paper", "--seed", "0",
                 "--db", str(tmp_path / "lib.db"), "--json", "--quiet"])
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    # at most one excursion out of the band and back at each of the square's four corners (the
    # radially soft paper arm lets the force dip leaving a corner); the stiff probe makes 40 and more
    assert code == 0 and report["chatter_flips"] <= 8 and "chattered" not in report["message"]
