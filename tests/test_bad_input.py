"""Bad input everywhere: one line on stderr, exit code 2, never a traceback.

Shape files, command-line arguments, shell input, corrupt and locked part libraries, each
through the real command line (`python -m forcetrace.cli` in a subprocess).
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
ENV = {**os.environ, "PYTHONPATH": str(SRC)}


def forcetrace(*args: str, stdin: str | None = None, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "forcetrace.cli", *args], env=ENV, input=stdin,
                          capture_output=True, text=True, timeout=timeout)


def assert_one_line_exit_2(result: subprocess.CompletedProcess, *, mentions: str = "") -> None:
    assert "Traceback" not in result.stderr + result.stdout
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert mentions.lower() in lines[0].lower(), lines[0]


# --- shape files -------------------------------------------------------------------------------

SQUARE = [[-0.02, -0.02], [0.02, -0.02], [0.02, 0.02], [-0.02, 0.02]]
BAD_SHAPES = {
    "not-json": ("{outline: [[0, 0],", ""),
    "empty": ("", ""),
    "self-intersecting": (json.dumps({"name": "bow", "outline": [[0, 0], [0.04, 0.04], [0.04, 0], [0, 0.04]]}), ""),
    "nan": ('{"name": "n", "outline": [[0, 0], [0.04, NaN], [0.04, 0.04], [0, 0.04]]}', ""),
    "huge": (json.dumps({"name": "huge", "outline": [[-5, -5], [5, -5], [5, 5], [-5, 5]]}), ""),
    "outside-workspace": (json.dumps({"name": "far", "outline": [[0.10, -0.02], [0.20, -0.02], [0.20, 0.02], [0.10, 0.02]]}),
                          "workspace"),  # 0.40-0.50 m from the waist: beyond the 0.44 m reach
    "not-an-object": ("[1, 2, 3]", ""),
    "too-few-points": (json.dumps({"name": "two", "outline": [[0, 0], [0.04, 0]]}), ""),
    "too-many-vertices": (json.dumps({"name": "dense", "outline": [
        [0.02 * math.cos(a), 0.02 * math.sin(a)] for a in (2 * math.pi * k / 30000 for k in range(30000))]}),
        "at most"),
}


@pytest.mark.parametrize("case", sorted(BAD_SHAPES))
def test_bad_shape_file(tmp_path, case):
    text, mentions = BAD_SHAPES[case]
    path = tmp_path / f"{case}.json"
    path.write_text(text)
    assert_one_line_exit_2(forcetrace("trace", "--shape", str(path), "--db", str(tmp_path / "lib.db")),
                           mentions=mentions)


def test_missing_shape_file_and_unknown_name(tmp_path):
    assert_one_line_exit_2(forcetrace("trace", "--shape", str(tmp_path / "nope.json")))
    assert_one_line_exit_2(forcetrace("trace", "--shape", "no-such-shape"))


# --- command-line arguments --------------------------------------------------------------------

BAD_ARGS = {
    "unknown command": ["frobnicate"],
    "no command": [],
    "negative seed": ["trace", "--shape", "square", "--seed", "-3"],
    "seed not a number": ["trace", "--shape", "square", "--seed", "many"],
    "unknown fault": ["trace", "--shape", "square", "--faults", "dropout,gremlins"],
    "empty fault list": ["trace", "--shape", "square", "--faults", ","],
    "unknown profile": ["trace", "--shape", "square", "--profile", "mars"],
    "robot spec": ["trace", "--shape", "square", "--robot", "usb0"],
    "mixed sim and serial": ["trace", "--shape", "square", "--sensor", "serial:/dev/null"],
    "trace id not a number": ["parts", "show", "seven"],
    "missing shape": ["trace"],
    "video every zero": ["trace", "--shape", "square", "--video-every", "0"],
    "seed too large": ["trace", "--shape", "square", "--seed", "9" * 30],
    "trace id too large": ["parts", "show", "9" * 30],
    "plot into a missing folder": ["trace", "--shape", "square", "--plot", "/nonexistent/p.png"],
    "plot not an image": ["trace", "--shape", "square", "--plot", "p.txt"],
    "video into a missing folder": ["trace", "--shape", "square", "--video", "/nonexistent/v.gif"],
    "picture into a missing folder": ["render", "-o", "/nonexistent/r.png"],
    "model into a missing folder": ["model", "--mjcf", "/nonexistent/m.xml"],
    "workspace plot not an image": ["workspace", "-o", "w.txt"],
    "start not a point": ["trace", "--shape", "square", "--start", "0.26"],
    "toward without start": ["trace", "--shape", "square", "--toward", "1,0"],
    "zero toward": ["trace", "--shape", "square", "--start", "0.26,0", "--toward", "0,0"],
    "truth-place without truth": ["trace", "--shape", "square", "--truth-place", "0,0,10"],
    "unknown truth": ["trace", "--shape", "square", "--truth", "no-such-outline"],
    "shape over serial": ["trace", "--shape", "square", "--robot", "serial:/dev/null"],
    "place over serial": ["trace", "--place", "0.01,0,0", "--robot", "serial:/dev/null"],
    "no shape in the simulator": ["trace", "--start", "0.26,0"],
    "place off the table": ["trace", "--shape", "square", "--place", "0.07,0,0"],
    "place not three numbers": ["model", "--mjcf", "m.xml", "--place", "1,2"],
}


@pytest.mark.parametrize("case", sorted(BAD_ARGS))
def test_bad_command_line(tmp_path, case):
    args = BAD_ARGS[case]
    if args and args[0] == "parts":
        args = [*args, "--db", str(tmp_path / "lib.db")]
    elif args and args[0] == "trace":
        args = [*args, "--db", str(tmp_path / "lib.db")]
    assert_one_line_exit_2(forcetrace(*args))


def test_faults_name_the_valid_kinds():
    result = forcetrace("trace", "--shape", "square", "--faults", "gremlins")
    assert_one_line_exit_2(result, mentions="serial-noise")


# --- part libraries ----------------------------------------------------------------------------

def test_corrupt_library(tmp_path):
    db = tmp_path / "lib.db"
    db.write_bytes(b"SQLite format 3\x00" + os.urandom(4000))
    assert_one_line_exit_2(forcetrace("parts", "list", "--db", str(db)))
    assert_one_line_exit_2(forcetrace("trace", "--shape", "square", "--db", str(db)))


def test_not_a_library(tmp_path):
    db = tmp_path / "notes.txt"
    db.write_text("shopping list\n")
    assert_one_line_exit_2(forcetrace("parts", "list", "--db", str(db)))
    assert_one_line_exit_2(forcetrace("parts", "list", "--db", str(tmp_path / "missing.db")))
    assert_one_line_exit_2(forcetrace("parts", "list", "--db", str(tmp_path)))  # a directory


@pytest.mark.slow
def test_locked_library(tmp_path):
    """Another process holds the write lock: the writer gives up after its 5 s with one line."""
    db = tmp_path / "lib.db"
    assert forcetrace("parts", "list", "--db", str(db)).returncode == 2  # missing: not created
    from forcetrace.store import Library

    Library.open(db).close()
    holder = sqlite3.connect(db, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    try:
        assert_one_line_exit_2(forcetrace("parts", "assign", "1", "bracket", "--db", str(db)),
                               mentions="locked")
    finally:
        holder.execute("ROLLBACK")
        holder.close()


# --- shell input -------------------------------------------------------------------------------

SHELL_INPUT = [
    "M\nnot numbers\n",               # MOVE with garbage
    "M\n1.0 2.0 3.0\n",               # unreachable
    "M\n0.2000 0.1000 0.0040\n",      # into the table: the safety envelope refuses it
    "M 0.3 0.0\n",                    # too few coordinates
    "X\n",                            # no such command
    "R abc\n",                        # retrace: no library yet
]


@pytest.mark.parametrize("typed", SHELL_INPUT, ids=["garbage", "unreachable", "table", "two-numbers",
                                                    "unknown", "retrace-id"])
def test_bad_shell_input_is_one_error_line_and_the_session_goes_on(tmp_path, typed):
    result = forcetrace("shell", "--db", str(tmp_path / "lib.db"), stdin=typed + "H\nQ\n", timeout=120)
    out = result.stdout + result.stderr
    assert "Traceback" not in out and "unexpected" not in out, out
    assert result.returncode == 0
    errors = [line for line in out.splitlines() if "error" in line.lower()]
    assert len(errors) == 1, out
    assert "joints" in result.stdout  # HERE still ran afterwards: the session survived
