#!/usr/bin/env python3
"""Replay a corpus of hostile inputs through the command line and count what went wrong.

    PYTHONPATH=src python benchmarks/hostile_inputs.py [--only WORD]

The corpus is generated in a temporary folder: DXF bombs (nested blocks, MINSERT arrays, blocks
nested too deep), shapes at the vertex budget (19,500 vertices, a star of 9,750 inward
corners), names MjSpec cannot take (a lone surrogate, 100,000 characters), shape files that
are no files (a FIFO, /dev/urandom, a folder), numbers that overflow or are no numbers, outputs
through a symlink or a hard link onto the part library, its write-ahead log or an input, and a
library of the previous release with NaN stored in its metrics. Each case runs
`forcetrace ...` in a fresh process with a time limit and is expected to exit with a given code
(2: bad input, one line on stderr) and no traceback.

Prints one row per case (exit code, wall time [s], verdict) and the counts of tracebacks, hangs
(past the case's limit) and wrong exit codes; the goal is 0 / 0 / 0. Exit status 1 if any.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sqlite3
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

LIMIT_S = 10.0
"""Wall time after which a case counts as a hang [s] (the goal of the budgets: under 2 s of
work after start-up; start-up alone is about 1 s)."""


@dataclass(frozen=True)
class Case:
    """One hostile command line.

    Attributes:
        label: What it is.
        args: The arguments after ``forcetrace``; "{dir}" stands for the corpus folder.
        expect: The exit code expected.
        mentions: A word the one line on stderr must hold ("" for any).
        intact: A file of the corpus that must be unchanged afterwards ("" for none).
    """

    label: str
    args: tuple[str, ...]
    expect: int = 2
    mentions: str = ""
    intact: str = ""


def _c(label: str, *args: str, expect: int = 2, mentions: str = "", intact: str = "") -> Case:
    return Case(label, args, expect, mentions, intact)


LIB = "{dir}/lib.db"
CASES: tuple[Case, ...] = (
    # drawings and shapes
    _c("DXF bomb (nested blocks), model", "model", "--mjcf", "{dir}/m.xml", "--shape", "{dir}/bomb.dxf", mentions="entities"),
    _c("DXF bomb (nested blocks), trace", "trace", "--shape", "{dir}/bomb.dxf", "--db", LIB, mentions="entities"),
    _c("DXF bomb (nested blocks), inspect", "inspect", "1", "--db", LIB, "--nominal", "{dir}/bomb.dxf", mentions="entities"),
    _c("DXF MINSERT array, inspect", "inspect", "1", "--db", LIB, "--nominal", "{dir}/minsert.dxf", mentions="entities"),
    _c("DXF blocks nested 6 deep, model", "model", "--mjcf", "{dir}/m.xml", "--shape", "{dir}/deep.dxf", mentions="deeper"),
    _c("19,500-vertex circle, model", "model", "--mjcf", "{dir}/m.xml", "--shape", "{dir}/dense.json", mentions="vertices"),
    _c("19,500-vertex circle, trace", "trace", "--shape", "{dir}/dense.json", "--db", LIB, mentions="vertices"),
    _c("19,500-vertex circle, inspect", "inspect", "1", "--db", LIB, "--nominal", "{dir}/dense.json", mentions="vertices"),
    _c("19,500-vertex star, model", "model", "--mjcf", "{dir}/m.xml", "--shape", "{dir}/star.json", mentions="vertices"),
    _c("1,000-vertex star (500 reflex), model", "model", "--mjcf", "{dir}/m.xml", "--shape", "{dir}/reflex.json", mentions="reflex"),
    _c("20,001-vertex outline, trace", "trace", "--shape", "{dir}/over.json", "--db", LIB, mentions="at most"),
    _c("name with a lone surrogate, model", "model", "--mjcf", "{dir}/m.xml", "--shape", "{dir}/surrogate.json", expect=0),
    _c("name of 100,000 characters, model", "model", "--mjcf", "{dir}/m.xml", "--shape", "{dir}/longname.json", expect=0),
    _c("a FIFO as shape file, model", "model", "--mjcf", "{dir}/m.xml", "--shape", "{dir}/fifo.json", mentions="FIFO"),
    _c("a FIFO as DXF file, inspect", "inspect", "1", "--db", LIB, "--nominal", "{dir}/fifo.dxf", mentions="FIFO"),
    _c("/dev/urandom as shape file, trace", "trace", "--shape", "{dir}/urandom.svg", "--db", LIB, mentions="device"),
    _c("a folder as shape file, model", "model", "--mjcf", "{dir}/m.xml", "--shape", "{dir}/folder.json", mentions="folder"),
    _c("/dev/urandom as --truth, trace", "trace", "--shape", "square", "--truth", "{dir}/urandom.svg", "--db", LIB, mentions="device"),
    # numbers
    _c("--start=1e308,0", "trace", "--shape", "square", "--start=1e308,0", "--db", LIB, mentions="out of range"),
    _c("--seed --", "trace", "--shape", "square", "--seed", "--", mentions="expected one argument"),
    _c("--seed=--", "render", "-o", "{dir}/r.png", "--seed=--", mentions="expected one argument"),
    _c("--toward=1e308,1.7e308", "trace", "--shape", "square", "--start", "0.26,0", "--toward=1e308,1.7e308", mentions="out of range"),
    _c("plot --dpi 100000", "plot", "1", "--db", LIB, "-o", "{dir}/p.png", "--dpi", "100000", mentions="out of range"),
    _c("render --size 100000x100000", "render", "-o", "{dir}/r.png", "--size", "100000x100000", mentions="out of range"),
    _c("render --size of 5000 digits", "render", "-o", "{dir}/r.png", "--size", "9" * 5000 + "x9"),
    _c("--place 0,0,1e308", "model", "--mjcf", "{dir}/m.xml", "--place", "0,0,1e308", mentions="out of range"),
    _c("--place -inf,0,0 (after a space)", "model", "--mjcf", "{dir}/m.xml", "--place", "-inf,0,0", mentions="finite"),
    _c("--seed of 5000 digits", "calibrate", "--seed", "9" * 5000),
    _c("--tolerance nan", "inspect", "1", "--db", LIB, "--nominal", "square", "--tolerance", "nan", mentions="finite"),
    _c("--netft-port 1e3", "emulate", "--shape", "square", "--netft-port", "1e3", mentions="whole number"),
    _c("--place -0.01,0.005,10 (after a space) works", "model", "--mjcf", "{dir}/placed.xml", "--place", "-0.01,0.005,10", expect=0),
    # outputs onto the library or an input
    _c("plot -o symlink to the library", "plot", "1", "--db", LIB, "-o", "{dir}/link.png", mentions="overwrite", intact="lib.db"),
    _c("plot -o hard link to the library", "plot", "1", "--db", LIB, "-o", "{dir}/hard.png", mentions="overwrite", intact="lib.db"),
    _c("plot -o symlink to the library's WAL", "plot", "1", "--db", LIB, "-o", "{dir}/wal.png", mentions="-wal", intact="lib.db"),
    _c("render -o symlink to the library", "render", "--trace", "1", "--db", LIB, "-o", "{dir}/link.png", mentions="overwrite", intact="lib.db"),
    _c("render -o hard link to the library (no --db)", "render", "-o", "{dir}/hard.png", mentions="SQLite", intact="lib.db"),
    _c("workspace -o symlink to the library", "workspace", "-o", "{dir}/link.png", mentions="SQLite", intact="lib.db"),
    _c("workspace -o hard link to --shape", "workspace", "-o", "{dir}/shape-link.png", "--shape", "{dir}/square.json", mentions="--shape", intact="square.json"),
    _c("model --mjcf symlink to the library", "model", "--mjcf", "{dir}/link.xml", mentions="SQLite", intact="lib.db"),
    _c("model --mjcf hard link to the library", "model", "--mjcf", "{dir}/hard.xml", mentions="SQLite", intact="lib.db"),
    _c("trace --plot symlink to the library", "trace", "--shape", "square", "--db", LIB, "--plot", "{dir}/link.png", mentions="overwrite", intact="lib.db"),
    _c("inspect -o hard link to the library", "inspect", "1", "--db", LIB, "--nominal", "square", "-o", "{dir}/hard.png", mentions="overwrite", intact="lib.db"),
    _c("parts export --csv symlink to the library", "parts", "export", "1", "--db", LIB, "--csv", "{dir}/link.csv", mentions="overwrite", intact="lib.db"),
    _c("render --trace of a part nobody described (no outline) works", "render", "--trace", "1", "--db", LIB,
       "-o", "{dir}/contour.png", expect=0),
    # libraries of older releases
    _c("a v1 library with NaN in metrics: parts list", "parts", "list", "--db", "{dir}/nan-v1.db", expect=0),
)
"""The corpus: every hostile input found so far."""


def build_corpus(folder: Path) -> None:
    """Write the corpus's files into `folder` (bombs, shapes, links, a library)."""
    _drawings(folder)
    _shapes(folder)
    _not_files(folder)
    _library(folder)
    _links(folder)


def _drawings(folder: Path) -> None:
    import ezdxf

    square = [(0, 0), (40, 0), (40, 40), (0, 40)]
    nested = ezdxf.new()
    nested.header["$INSUNITS"] = 4
    nested.blocks.new("B0").add_lwpolyline(square, close=True)
    for level in range(1, 4):
        block = nested.blocks.new(f"B{level}")
        for i in range(60):  # 60 ** 3 = 216,000 squares from 35 kB
            block.add_blockref(f"B{level - 1}", (i * 0.001, 0))
    nested.modelspace().add_blockref("B3", (0, 0))
    nested.saveas(folder / "bomb.dxf")
    array = ezdxf.new()
    array.header["$INSUNITS"] = 4
    array.blocks.new("B0").add_lwpolyline(square, close=True)
    reference = array.modelspace().add_blockref("B0", (0, 0))
    reference.dxf.row_count, reference.dxf.column_count = 30000, 30000
    reference.dxf.row_spacing, reference.dxf.column_spacing = 1e-6, 1e-6
    array.saveas(folder / "minsert.dxf")
    deep = ezdxf.new()
    deep.header["$INSUNITS"] = 4
    deep.blocks.new("D0").add_lwpolyline(square, close=True)
    for level in range(1, 7):
        deep.blocks.new(f"D{level}").add_blockref(f"D{level - 1}", (0, 0))
    deep.modelspace().add_blockref("D6", (0, 0))
    deep.saveas(folder / "deep.dxf")


def _outline(n: int, *, wave: float = 0.0) -> list[list[float]]:
    """n vertices round a 20 mm circle, every other one `wave` [m] further out."""
    return [[(0.02 + wave * (k % 2)) * math.cos(2 * math.pi * k / n),
             (0.02 + wave * (k % 2)) * math.sin(2 * math.pi * k / n)] for k in range(n)]


def _shapes(folder: Path) -> None:
    shapes = {"dense": _outline(19_500), "star": _outline(19_500, wave=0.002),
              "reflex": _outline(1_000, wave=0.002), "over": _outline(20_001),
              "square": [[-0.02, -0.02], [0.02, -0.02], [0.02, 0.02], [-0.02, 0.02]]}
    for name, outline in shapes.items():
        (folder / f"{name}.json").write_text(json.dumps({"name": name, "outline": outline}))
    square = shapes["square"]
    (folder / "surrogate.json").write_text('{"name": "a\\udc80b", "outline": %s}' % json.dumps(square))
    (folder / "longname.json").write_text(json.dumps({"name": "x" * 100_000, "outline": square}))


def _not_files(folder: Path) -> None:
    os.mkfifo(folder / "fifo.json")
    os.mkfifo(folder / "fifo.dxf")
    (folder / "urandom.svg").symlink_to("/dev/urandom")
    (folder / "folder.json").mkdir()


def _library(folder: Path) -> None:
    """lib.db, a part library with one trace (imported from a CSV export of a few points), and
    nan-v1.db: a library of schema version 1 whose metrics hold NaN (as that release wrote)."""
    from forcetrace.contour import Contour, ContourPoint, TraceStatus
    from forcetrace.store import Library
    from forcetrace.store.importing import store_imported

    points = [ContourPoint(q_rad=[0.0] * 5, p_base_m=[0.3 + 0.02 * math.cos(a), 0.02 * math.sin(a), 0.02],
                           f_base_n=[1.0, 0.0, 0.0], t_s=0.1 * i)
              for i, a in enumerate(2 * math.pi * k / 16 for k in range(16))]
    with Library.open(folder / "lib.db") as library:
        store_imported(library, Contour(points, TraceStatus.COMPLETE), source="corpus")
    _version_1_library(folder / "nan-v1.db")


def _version_1_library(path: Path) -> None:
    """A library as the release before schema 2 wrote it, with NaN in a trace's metrics."""
    from forcetrace.store.schema import SCHEMA_V1

    raw = sqlite3.connect(path)
    raw.executescript(SCHEMA_V1)
    raw.execute("INSERT INTO traces (shape, outline_table_m, table_origin_x_m, table_origin_y_m, "
                "probe_radius_m, profile, algorithm, parameters, seed, status, started_utc, "
                "finished_utc, metrics) VALUES ('square', '[]', 0.3, 0.0, 0.005, 'ideal', 'paper', "
                "'{}', 0, 'complete', '2026-01-01T00:00:00+00:00', '2026-01-01T00:01:00+00:00', "
                "'{\"rms_error_mm\": NaN, \"closed\": true}')")
    raw.commit()
    raw.close()


def _links(folder: Path) -> None:
    library = folder / "lib.db"
    for name in ("link.png", "link.xml", "link.csv"):
        (folder / name).symlink_to(library)
    for name in ("hard.png", "hard.xml"):
        os.link(library, folder / name)
    (folder / "wal.png").symlink_to(folder / "lib.db-wal")
    os.link(folder / "square.json", folder / "shape-link.png")


@dataclass(frozen=True)
class Outcome:
    """What one case did."""

    code: int | None
    seconds: float
    traceback: bool
    hang: bool
    wrong: str  # "" when the exit code, the message and the intact file are as expected


SRC = Path(__file__).resolve().parents[1] / "src"
"""The forcetrace source tree the cases run (this checkout's)."""


def run_case(case: Case, folder: Path, *, limit_s: float = LIMIT_S, src: Path = SRC) -> Outcome:
    """Run one case in a fresh process (cwd: the corpus folder) of the forcetrace in `src`."""
    args = [a.replace("{dir}", str(folder)) for a in case.args]
    before = _digest(folder / case.intact) if case.intact else None
    env = {**os.environ, "PYTHONPATH": str(src)}
    started = time.monotonic()
    try:
        result = subprocess.run([sys.executable, "-m", "forcetrace.cli", *args], cwd=folder, env=env,
                                capture_output=True, text=True, timeout=limit_s, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return Outcome(None, time.monotonic() - started, False, True, "")
    seconds = time.monotonic() - started
    traceback = "Traceback" in result.stderr + result.stdout
    return Outcome(result.returncode, seconds, traceback, False,
                   _wrong(case, result, before, folder))


def _wrong(case: Case, result: subprocess.CompletedProcess, before: str | None, folder: Path) -> str:
    lines = result.stderr.strip().splitlines()
    if result.returncode != case.expect:
        return f"exit {result.returncode}, expected {case.expect}: {(lines or [''])[-1][:120]}"
    if case.expect == 2 and (len(lines) != 1 or case.mentions.lower() not in lines[0].lower()):
        return f"not one line naming {case.mentions!r}: {result.stderr[:200]!r}"
    if before is not None and _digest(folder / case.intact) != before:
        return f"{case.intact} changed"
    return ""


def _digest(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="", help="run the cases whose label holds this word")
    parser.add_argument("--src", type=Path, default=SRC,
                        help="run the cases on this forcetrace source tree (e.g. an older release "
                        "unpacked with `git archive`); the corpus is built with this checkout's")
    options = parser.parse_args()
    cases = [c for c in CASES if options.only.lower() in c.label.lower()]
    counts = {"tracebacks": 0, "hangs": 0, "wrong exit codes": 0}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        build_corpus(folder)
        print(f"{'case':58} {'exit':>4} {'wall s':>7}  verdict")
        for case in cases:
            outcome = run_case(case, folder, src=options.src)
            verdict = ("HANG" if outcome.hang else "TRACEBACK" if outcome.traceback
                       else outcome.wrong or "ok")
            counts["tracebacks"] += outcome.traceback
            counts["hangs"] += outcome.hang
            counts["wrong exit codes"] += bool(outcome.wrong) and not outcome.traceback
            print(f"{case.label[:58]:58} {str(outcome.code):>4} {outcome.seconds:7.2f}  {verdict}", flush=True)
    print(f"{len(cases)} cases: " + ", ".join(f"{n} {what}" for what, n in counts.items()))
    return 1 if any(counts.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
