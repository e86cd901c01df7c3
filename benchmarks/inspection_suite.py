#!/usr/bin/env python3
"""Inspection on parts nobody tuned for: the gear's rotation, lines and arcs of random polygons,
the uncertainty, and the part off its fixture (the figures of docs/results/inspection.md).

    python3 benchmarks/inspection_suite.py [--seed 0] [--polygons 4] [--gears 4] [--out DIR]

Through the command line only, on the paper workstation (calibrated on the square first):

1. a 10-tooth gear (examples/gear.json) placed at 37 degrees and a seeded random shift, traced
   by the paper and the improved algorithm with --gears different arm seeds: `rotation_deg` of
   every trace (the smallest equivalent is 1 degree);
2. --polygons seeded random convex polygons (4 to 7 edges, 35 to 50 mm across, no angle under
   70 degrees) at seeded random placements, traced by the improved algorithm:
   `parts export --dxf --fit-lines-arcs 0.05` (lines against edges, the largest arc radius),
   `inspect` (U, the decision) and `inspect --fit none --nominal-place` with the drawing
   placed 0.5 mm off where the part lies (the profile that finds).

Prints one row per trace and the worst case of each figure. Lengths in mm, angles in degrees.
Takes a few minutes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def forcetrace(*args: str) -> tuple[int, dict | None, str]:
    """Run `python -m forcetrace.cli ARGS`: (exit code, the last JSON line or None, stdout)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    done = subprocess.run([sys.executable, "-m", "forcetrace.cli", *args], env=env, capture_output=True, text=True)
    if done.returncode == 2:
        sys.exit(f"forcetrace {' '.join(args)}: {done.stderr.strip()}")
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    return done.returncode, json.loads(lines[-1]) if lines else None, done.stdout


def random_polygon(rng: np.random.Generator) -> np.ndarray:
    """A convex polygon, 4 to 7 edges, about 35 to 50 mm across, no interior angle under 70°."""
    while True:
        count = int(rng.integers(4, 8))
        angles = np.sort(rng.uniform(0.0, 2 * math.pi, count))
        radius = rng.uniform(0.0175, 0.025)
        xy = radius * np.column_stack([np.cos(angles), np.sin(angles)])
        before, after = xy - np.roll(xy, 1, axis=0), np.roll(xy, -1, axis=0) - xy
        turn = np.arctan2(before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0],
                          np.einsum("ij,ij->i", before, after))
        edges = np.linalg.norm(after, axis=1)
        if np.all(np.degrees(turn) <= 110.0) and edges.min() > 0.010:
            return xy


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0, help="seed of the parts and placements (default 0)")
    parser.add_argument("--polygons", type=int, default=4, help="random polygons (default 4)")
    parser.add_argument("--gears", type=int, default=2, help="arm seeds per algorithm for the gear (default 2)")
    parser.add_argument("--out", type=Path, default=None, help="folder for the files (default: a temp one)")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="inspection-"))
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    db = str(out / "lib.db")
    forcetrace("calibrate", "--shape", "square", "--profile", "paper", "--seed", "3", "--db", db, "--json")
    gear = str(ROOT / "examples" / "gear.json")
    rotations = []
    for arm in range(args.gears):
        for algorithm in ("improved", "paper"):
            shift = rng.uniform(-0.01, 0.01, 2)
            place = f"{shift[0]:.4f},{shift[1]:.4f},37"
            code, trace, _ = forcetrace("trace", "--shape", gear, f"--place={place}", "--profile", "paper",
                                        "--algorithm", algorithm, "--seed", str(arm), "--db", db, "--json", "--quiet")
            _, report, _ = forcetrace("inspect", str(trace["trace_id"]), "--nominal", gear, "--db", db, "--json")
            rotations.append(report["rotation_deg"])
            print(f"gear at {place}: {algorithm:8s} arm seed {arm}: trace {trace['trace_id']} {trace['status']}, "
                  f"rotation_deg {report['rotation_deg']:.3f}, dx {report['dx_mm']:.3f} (placed "
                  f"{shift[0] * 1e3:.3f}), dy {report['dy_mm']:.3f} (placed {shift[1] * 1e3:.3f}), "
                  f"profile {report['profile_mm']:.3f}, not inspected {report['not_inspected_mm']:.1f} mm")
    rows = []
    for k in range(args.polygons):
        outline = random_polygon(rng)
        shape = out / f"polygon{k}.json"
        shape.write_text(json.dumps({"name": f"polygon{k}", "outline": outline.tolist()}))
        place = f"{rng.uniform(-0.01, 0.01):.4f},{rng.uniform(-0.01, 0.01):.4f},{rng.uniform(-180, 180):.1f}"
        code, trace, _ = forcetrace("trace", "--shape", str(shape), f"--place={place}", "--profile", "paper",
                                    "--algorithm", "improved", "--seed", "3", "--db", db, "--json", "--quiet")
        trace_id = str(trace["trace_id"])
        _, _, message = forcetrace("parts", "export", trace_id, "--db", db, "--dxf", str(out / f"polygon{k}.dxf"),
                                   "--fit-lines-arcs", "0.05")
        counts = message.split("OUTLINE as ")[1].split(" within")[0]
        lines, arcs = int(counts.split()[0]), int(counts.split()[3])
        radii = [float(r) for r in counts.split("(R ")[1].split(" mm")[0].split(", ")] if "(R " in counts else []
        code_best, best, _ = forcetrace("inspect", trace_id, "--nominal", str(shape), "--db", db, "--json")
        dx, dy, deg = (float(v) for v in place.split(","))
        a = math.radians(deg)
        off = f"{dx + 0.0005 * math.cos(a):.6f},{dy + 0.0005 * math.sin(a):.6f},{deg}"
        code_none, fixtured, _ = forcetrace("inspect", trace_id, "--nominal", str(shape), "--db", db, "--json",
                                            "--fit", "none", f"--nominal-place={off}")
        rows.append((len(outline), lines, arcs, max(radii, default=0.0), best["uncertainty_mm"], code_best,
                     best["decision"], fixtured["profile_mm"], code_none))
        print(f"polygon {k} ({len(outline)} edges) at {place}: trace {trace_id} {trace['status']}; "
              f"OUTLINE {counts}; inspect exit {code_best} {best['decision']}, profile {best['profile_mm']:.3f}, "
              f"U {best['uncertainty_mm']:.4f}; --fit none 0.5 mm off: profile {fixtured['profile_mm']:.3f}, "
              f"exit {code_none}")
    if rotations:
        print(f"gear: worst |rotation_deg - 1| {max(abs(r - 1.0) for r in rotations):.3f} over {len(rotations)} traces")
    if rows:
        print(f"polygons: {sum(r[1] == r[0] for r in rows)} of {len(rows)} with one LINE per edge; "
              f"{sum(r[2] for r in rows)} arcs in all, largest radius {max(r[3] for r in rows):.1f} mm; "
              f"U {min(r[4] for r in rows):.4f}..{max(r[4] for r in rows):.4f} mm; best fit exit 0 in "
              f"{sum(r[5] == 0 for r in rows)} of {len(rows)}; --fit none 0.5 mm off: smallest profile "
              f"{min(r[7] for r in rows):.3f} mm, exit 1 in {sum(r[8] == 1 for r in rows)} of {len(rows)}")
    print(f"files in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
