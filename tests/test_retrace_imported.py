"""`retrace` of a contour brought in with `parts import` on the simulator: --shape (and --place)
put the object on the simulated table; without one it is a clear exit 2."""

from __future__ import annotations

import contextlib
import io
import json

import pytest

from forcetrace.cli import main

pytestmark = pytest.mark.slow


def _cli(capsys, *argv) -> tuple[int, dict | None, str]:
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    lines = captured.out.strip().splitlines()
    return code, json.loads(lines[-1]) if lines and lines[-1].startswith("{") else None, captured.err


def test_an_imported_contour_retraces_on_the_simulator_with_its_part(tmp_path, capsys):
    disc = tmp_path / "disc.json"
    disc.write_text(json.dumps({"name": "disc", "circle": {"radius": 0.006}}))
    db, csv = tmp_path / "lib.db", tmp_path / "disc.csv"
    code, traced, _ = _cli(capsys, "trace", "--shape", disc, "--place", "0.01,0,0", "--db", db,
                           "--json", "--quiet")
    assert code == 0 and traced["closed"]
    assert _cli(capsys, "parts", "export", traced["trace_id"], "--db", db, "--csv", csv)[0] == 0
    assert _cli(capsys, "parts", "import", csv, "--db", db)[0] == 0
    imported = traced["trace_id"] + 1
    code, _, err = _cli(capsys, "retrace", imported, "--db", db, "--json")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "give --shape" in err
    code, _, err = _cli(capsys, "retrace", imported, "--place", "0.01,0,0", "--db", db)
    assert code == 2 and "--place goes with --shape" in err
    code, replay, _ = _cli(capsys, "retrace", imported, "--shape", disc, "--place", "0.01,0,0",
                           "--db", db, "--json", "--quiet")
    assert code == 0 and replay["completed"], replay
    assert replay["moves"] >= traced["points"]
    # the same contour over a part standing 8 mm further out: the replay presses on it and stops
    code, pressed, _ = _cli(capsys, "retrace", imported, "--shape", disc, "--place", "0.018,0,0",
                            "--db", db, "--json", "--quiet")
    assert code == 1 and not pressed["completed"] and pressed["stopped_safely"]
