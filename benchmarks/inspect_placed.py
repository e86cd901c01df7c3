#!/usr/bin/env python3
"""Inspection of a hidden, placed part against its DXF drawing, end to end (issue 15's must-show).

    python benchmarks/inspect_placed.py [--seed 3] [--place DX,DY,DEG] [--start X,Y]
                                        [--tolerance 0.5] [--out DIR] [--picture FILE.png]

A bracket (42 x 30 mm, a 90-degree arc, a concave corner; no symmetry) is drawn in its own
frame (corner at the drawing origin, mm) as a DXF file. The simulated part is that drawing
placed on the force table with --place (unknown to everything but the simulator). Then, as a
user would, through the command line only:

1. ``calibrate --shape square --profile paper --seed S`` (the arm's calibration);
2. ``trace --shape bracket.dxf --place ... --profile paper --algorithm improved`` and the same
   with ``--algorithm paper`` (the baseline), started at --start when the trace command has
   that option (``--start search``: the table search; older trace commands plan the approach);
3. ``inspect ID --nominal bracket.dxf --tolerance T --json`` for both;
4. ``parts export ID --csv``: the deviations recomputed independently with shapely from the
   exported points and the reported transform, and the least-squares cost compared with
   transforms 0.01 mm / 0.01 degree away.

Prints the figures and what they are compared with; writes --picture (the deviation map of the
improved trace) if given. Lengths in mm, angles in degrees.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BRACKET_MM = [(0, 0, 0), (42, 0, 0), (42, 10, math.tan(math.pi / 8)), (32, 20, 0), (14, 20, 0),
              (14, 30, 0), (0, 30, 0)]
"""The drawing: LWPOLYLINE vertices (x, y, bulge) in mm; the bulge makes a 90-degree arc."""


def forcetrace(*args: str, check_codes: tuple[int, ...] = (0,)) -> tuple[int, str]:
    """Run `python -m forcetrace.cli ARGS`; (exit code, stdout)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    done = subprocess.run([sys.executable, "-m", "forcetrace.cli", *args], env=env,
                          capture_output=True, text=True)
    if done.returncode not in check_codes:
        sys.exit(f"forcetrace {' '.join(args)} exited {done.returncode}: {done.stderr.strip()}")
    return done.returncode, done.stdout


def last_json(stdout: str) -> dict:
    return json.loads([line for line in stdout.splitlines() if line.startswith("{")][-1])


def write_drawing(path: Path) -> None:
    import ezdxf

    doc = ezdxf.new("R2010", units=4)
    doc.modelspace().add_lwpolyline(BRACKET_MM, format="xyb", close=True, dxfattribs={"layer": "PART"})
    doc.saveas(path)


def independent(csv_path: Path, origin_m: list[float], report: dict, drawing: Path,
                probe_radius_m: float) -> dict:
    """rms/min/max [mm] from the exported points and the reported transform, by shapely alone,
    and the least-squares cost at nearby transforms relative to the reported one."""
    import shapely
    from shapely.affinity import rotate, translate
    from shapely.geometry import Polygon

    from forcetrace.shapes.dxf import read_dxf_outline

    with csv_path.open() as handle:
        rows = list(csv.DictReader(handle))
    xy = np.array([[float(r["x_m"]) - origin_m[0], float(r["y_m"]) - origin_m[1]] for r in rows])
    nominal = Polygon(read_dxf_outline(drawing).vertices_m)

    def deviations(rotation_deg: float, dx_mm: float, dy_mm: float) -> np.ndarray:
        placed = translate(rotate(nominal, rotation_deg, origin=(0, 0)), dx_mm / 1e3, dy_mm / 1e3)
        zone = placed.buffer(probe_radius_m, quad_segs=64)
        points = shapely.points(xy)
        sign = np.where(shapely.contains(zone, points), -1.0, 1.0)
        return sign * shapely.distance(points, zone.exterior) * 1e3

    best = (report["rotation_deg"], report["dx_mm"], report["dy_mm"])
    d = deviations(*best)
    own = float(np.sum(d**2))
    nearby = [float(np.sum(deviations(best[0] + a, best[1] + x, best[2] + y) ** 2))
              for a, x, y in [(0.01, 0, 0), (-0.01, 0, 0), (0, 0.01, 0), (0, -0.01, 0), (0, 0, 0.01),
                              (0, 0, -0.01)]]
    return {"rms_mm": float(np.sqrt(np.mean(d**2))), "min_mm": float(d.min()), "max_mm": float(d.max()),
            "nearby_cost_ratio_min": min(nearby) / own}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=3, help="which simulated arm (default 3)")
    parser.add_argument("--place", default="-0.015,-0.012,25", help="DX,DY,DEG of the hidden part")
    parser.add_argument("--start", default="0.255,0.0",
                        help="X,Y [m] base frame where the trace starts, or 'search' (the table search)")
    parser.add_argument("--tolerance", default="0.5", help="profile tolerance [mm] (default 0.5)")
    parser.add_argument("--out", type=Path, default=None, help="folder for the files (default: a temp one)")
    parser.add_argument("--picture", default=None, help="write the improved trace's deviation map here")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="inspect-"))
    out.mkdir(parents=True, exist_ok=True)
    drawing, db = out / "bracket.dxf", str(out / "lib.db")
    write_drawing(drawing)
    place = [float(v) for v in args.place.split(",")]
    _, trace_help = forcetrace("trace", "--help")
    start = ["--start", args.start] if "--start" in trace_help and args.start != "search" else []
    common = ["--shape", str(drawing), f"--place={args.place}", "--profile", "paper", "--seed",
              str(args.seed), "--db", db, "--json", *start]
    forcetrace("calibrate", "--shape", "square", "--profile", "paper", "--seed", str(args.seed),
               "--db", db, "--json")
    improved = last_json(forcetrace("trace", *common, "--algorithm", "improved", check_codes=(0, 1))[1])
    paper = last_json(forcetrace("trace", *common, "--algorithm", "paper", check_codes=(0, 1))[1])
    improved_id = improved.get("compensated_trace_id") or improved["trace_id"]
    how = args.start if start else ("the table search" if "--start" in trace_help else "planned")
    print(f"drawing {drawing}; hidden placement {args.place}; start {how}")
    print(f"improved trace: printed id {improved['trace_id']}, compensated points in trace {improved_id}"
          f" ({'one trace id' if improved_id == improved['trace_id'] else 'compensated_trace_id'}); "
          f"paper trace {paper['trace_id']}")
    rows = []
    for label, trace_id in (("improved", improved_id), ("paper", paper["trace_id"])):
        picture = ["-o", args.picture] if args.picture and label == "improved" else []
        code, stdout = forcetrace("inspect", str(trace_id), "--nominal", str(drawing), "--db", db,
                                  "--tolerance", args.tolerance, "--json", *picture, check_codes=(0, 1))
        rows.append((label, trace_id, code, last_json(stdout)))
    for label, trace_id, code, r in rows:
        print(f"{label:8s} trace {trace_id}: exit {code}, within {r['within_tolerance']}, "
              f"dx {r['dx_mm']:.3f} mm (err {r['dx_mm'] - place[0] * 1e3:+.3f}), "
              f"dy {r['dy_mm']:.3f} mm (err {r['dy_mm'] - place[1] * 1e3:+.3f}), "
              f"rotation {r['rotation_deg']:.3f} deg (err {r['rotation_deg'] - place[2]:+.3f}), "
              f"rms {r['rms_deviation_mm']:.4f}, min {r['min_deviation_mm']:+.4f}, "
              f"max {r['max_deviation_mm']:+.4f}, profile {r['profile_mm']:.3f} mm, points {r['points']}")
    label, trace_id, _, report = rows[0]
    csv_path = out / f"trace{trace_id}.csv"
    forcetrace("parts", "export", str(trace_id), "--db", db, "--csv", str(csv_path))
    origin = improved["table_origin_m"]
    check = independent(csv_path, origin, report, drawing, improved["probe_radius_m"])
    print(f"independent ({label} trace {trace_id}, shapely from the CSV and the reported transform): "
          f"rms {check['rms_mm']:.6f} (reported {report['rms_deviation_mm']:.6f}), "
          f"min {check['min_mm']:+.6f} ({report['min_deviation_mm']:+.6f}), "
          f"max {check['max_mm']:+.6f} ({report['max_deviation_mm']:+.6f}) mm; "
          f"best nearby transform (0.01 mm / 0.01 deg) cost / reported cost = "
          f"{check['nearby_cost_ratio_min']:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
