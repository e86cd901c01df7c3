#!/usr/bin/env python3
"""How long and how much memory hostile shape files cost before they are refused (issue 14).

    PYTHONPATH=src python benchmarks/input_limits.py

Each case runs `forcetrace trace --shape FILE` in a fresh process and prints its exit code, the
wall time [s] and the child's peak resident memory [MB] (startup included: importing numpy,
shapely and MuJoCo alone is most of both). The goal: a few kB never costs more than a few MB of
work, the 4 kB cubic bomb is refused in under 10 s and 600 MB.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _cases(folder: Path) -> dict[str, Path]:
    curve = "C 1000000 1000000 -1000000 1000000 0 0 "
    bomb = "M 0 0 " + curve * ((4000 - 100) // len(curve)) + "Z"
    arcs = "M 0 0 " + "A 1000000 1000000 0 1 1 1 0 " * 80 + "Z"
    entities = ('<?xml version="1.0"?><!DOCTYPE s [<!ENTITY a "aaaaaaaaaa">'
                + "".join(f'<!ENTITY a{i} "{"&a;" * 10}">' for i in range(8)) + ']><svg>&a7;</svg>')
    deep = "[" * 100_000 + "]" * 100_000
    files = {"cubic bomb (4 kB SVG)": ("bomb.svg", f'<svg xmlns="http://www.w3.org/2000/svg"><path d="{bomb}"/></svg>'),
             "arc bomb (SVG)": ("arcs.svg", f'<svg xmlns="http://www.w3.org/2000/svg"><path d="{arcs}"/></svg>'),
             "entity expansion (SVG)": ("laugh.svg", entities),
             "nested JSON (200 kB)": ("deep.json", deep),
             "too many vertices (JSON)": ("dense.json", json.dumps(
                 {"name": "dense", "outline": [[0.02 * (i % 2), 0.00001 * i] for i in range(50_000)]}))}
    out = {}
    for label, (name, text) in files.items():
        path = folder / name
        path.write_text(text)
        out[label] = path
    return out


_MEASURED = """
import resource, sys
from forcetrace.cli import main
sys.argv[0] = "forcetrace"
try:
    code = main(sys.argv[1:])
finally:
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)
sys.exit(code)
"""
"""The command line in a child that prints its own peak resident memory [kB] last on stderr."""


def main() -> int:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        print(f"{'case':<28} {'bytes':>8} {'exit':>4} {'wall s':>7} {'peak MB':>8}")
        for label, path in _cases(folder).items():
            t0 = time.perf_counter()
            result = subprocess.run([sys.executable, "-c", _MEASURED, "trace", "--shape", str(path),
                                     "--db", str(folder / "lib.db")], env=env,
                                    capture_output=True, text=True)
            wall = time.perf_counter() - t0
            *lines, peak_kb = result.stderr.strip().splitlines() or ["0"]
            print(f"{label:<28} {path.stat().st_size:>8} {result.returncode:>4} {wall:>7.2f} "
                  f"{int(peak_kb) / 1024:>8.0f}   {' '.join(lines)[:70]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
