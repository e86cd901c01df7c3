#!/usr/bin/env python3
"""The paper's findings on parts nobody tuned for: shrink, distortion, jaggedness, chatter, time.

    python3 benchmarks/paper_findings.py [--seeds 0,4,7,11] [--kinds blob,convex] [--jobs 2]
                                         [--only trace|stiff|params]

For each seeded random part (`forcetrace.shapes.random_shape`) at the table centre, through the
command line as a user runs it, in a fresh part library per part:

- ``trace``: `forcetrace trace --profile paper` (compliant probe, paper algorithm), then
  `forcetrace retrace`, then `forcetrace analyze --json`: x/y shrink, broad distortion,
  jaggedness vs force x compliance, retrace / trace time;
- ``stiff``: `forcetrace trace --profile paper --probe stiff`: points, chatter flips, how it ended;
- ``params``: per arm seed, the size of the parametric errors alone (rigid arm, no force): the
  true tip of the set points for a 50 mm circle at the table centre against the circle, before
  and after a rigid best fit (rotation and translation), and the part of it the gear
  eccentricity makes (the same with the eccentricity set to zero).

Prints one row per run and the worst case of each figure (not the best).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

FORCETRACE = [sys.executable, "-m", "forcetrace.cli"]


def cli_json(*argv: str, cwd: Path) -> dict:
    """Run one forcetrace command; its JSON line (plus ``exit``)."""
    done = subprocess.run([*FORCETRACE, *argv, "--json"], cwd=cwd, capture_output=True, text=True, check=False)
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if not lines:
        return {"exit": done.returncode, "message": done.stderr.strip()[-200:]}
    return {**json.loads(lines[-1]), "exit": done.returncode}


def write_part(seed: int, kind: str, folder: Path) -> Path:
    from forcetrace.shapes import random_shape

    shape = random_shape(np.random.default_rng(seed), kind=kind, name=f"{kind}{seed}")
    path = folder / f"{shape.name}.json"
    path.write_text(json.dumps({"name": shape.name, "outline": np.asarray(shape.outline.exterior.coords)[:-1].tolist()}))
    return path


def trace_row(seed: int, kind: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        part = write_part(seed, kind, folder)
        traced = cli_json("trace", "--shape", str(part), "--profile", "paper", "--seed", str(seed),
                          "--db", "lib.db", "--quiet", cwd=folder)
        if traced.get("trace_id") is None:
            return {"part": part.stem, "seed": seed, "error": traced.get("message")}
        tid = str(traced["trace_id"])
        cli_json("retrace", tid, "--db", "lib.db", "--quiet", cwd=folder)
        found = cli_json("analyze", tid, "--db", "lib.db", cwd=folder)
        return {"part": part.stem, "seed": seed, "status": traced.get("status"), **{k: found.get(k) for k in (
            "x_extent_error_mm", "y_extent_error_mm", "x_to_y_shrink", "broad_distortion_rms_mm",
            "jaggedness_rms_mm", "force_threshold_jaggedness_mm", "retrace_time_ratio", "trace_time_s")}}


def stiff_row(seed: int, kind: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        part = write_part(seed, kind, folder)
        traced = cli_json("trace", "--shape", str(part), "--profile", "paper", "--probe", "stiff",
                          "--seed", str(seed), "--db", "lib.db", "--quiet", cwd=folder)
        return {"part": part.stem, "seed": seed, **{k: traced.get(k) for k in (
            "status", "points", "chatter_flips", "stopped_safely", "exit")},
            "message": str(traced.get("message"))[:90]}


def params_row(seed: int, kind: str) -> dict:
    """The parametric error's size for arm `seed` (`kind` unused: one row per seed)."""
    from dataclasses import replace

    from forcetrace.arm.kinematics import forward, inverse
    from forcetrace.arms import default_arm
    from forcetrace.sim.parametric import true_transmission
    from forcetrace.sim.profile import PAPER

    nominal = default_arm().geometry
    angle = np.linspace(0.0, 2.0 * np.pi, 360, endpoint=False)
    p = np.stack([0.3 + 0.025 * np.cos(angle), 0.025 * np.sin(angle), np.full_like(angle, 0.02)], axis=1)
    units = nominal.to_controller(inverse(p, nominal))

    def residual_mm(profile) -> tuple[float, float]:
        gears = true_transmission(nominal, profile, seed)
        tip = forward(np.array([gears.output_rad(u) for u in units]), gears.geometry)[:, :2]
        raw = np.linalg.norm(tip - p[:, :2], axis=1)
        return float(np.sqrt(np.mean(raw ** 2)) * 1e3), float(_rigid_rms(tip, p[:, :2]) * 1e3)

    raw, rigid = residual_mm(PAPER)
    _, rigid_plain = residual_mm(replace(PAPER, eccentricity_sigma_units=0.0))
    return {"seed": seed, "tip_error_rms_mm": round(raw, 4), "after_rigid_fit_rms_mm": round(rigid, 4),
            "after_rigid_fit_without_eccentricity_mm": round(rigid_plain, 4)}


def _rigid_rms(a: np.ndarray, b: np.ndarray) -> float:
    """rms distance [m] of points a (n, 2) from b (n, 2) after the best rotation and translation."""
    ca, cb = a - a.mean(axis=0), b - b.mean(axis=0)
    u, _, vt = np.linalg.svd(ca.T @ cb)
    d = np.sign(np.linalg.det(u @ vt))
    rotation = u @ np.diag([1.0, d]) @ vt
    return float(np.sqrt(np.mean(np.sum((ca @ rotation - cb) ** 2, axis=1))))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0,4,7,11")
    parser.add_argument("--kinds", default="blob,convex")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--only", choices=("trace", "stiff", "params"), default=None)
    args = parser.parse_args()
    jobs = [(int(s), k) for s in args.seeds.split(",") for k in args.kinds.split(",")]
    for what, row in (("params", params_row), ("trace", trace_row), ("stiff", stiff_row)):
        if args.only not in (None, what):
            continue
        if what == "params":
            print("## params")
            for seed in sorted({s for s, _ in jobs}):
                print(json.dumps(params_row(seed, "")))
            continue
        with ThreadPoolExecutor(args.jobs) as pool:
            rows = list(pool.map(lambda job: row(*job), jobs))
        print(f"## {what}")
        for r in rows:
            print(json.dumps(r))
        print(f"worst of {what}: " + json.dumps(worst(rows, what)))
    return 0


def worst(rows: list[dict], what: str) -> dict:
    def values(key):
        return [r[key] for r in rows if isinstance(r.get(key), int | float)]
    if what == "stiff":
        return {"fewest_points": min(values("points"), default=None),
                "fewest_flips": min(values("chatter_flips"), default=None),
                "not_parked": sum(1 for r in rows if r.get("stopped_safely") is False and r.get("status") != "complete")}
    ratio = [abs(r["x_extent_error_mm"]) / abs(r["y_extent_error_mm"]) for r in rows
             if r.get("x_extent_error_mm") is not None and r.get("y_extent_error_mm")]
    return {"mean_abs_x_mm": float(np.mean(np.abs(values("x_extent_error_mm")))) if values("x_extent_error_mm") else None,
            "mean_abs_y_mm": float(np.mean(np.abs(values("y_extent_error_mm")))) if values("y_extent_error_mm") else None,
            "lowest_x_to_y": min(ratio, default=None),
            "retrace_ratio_range": [min(values("retrace_time_ratio"), default=None),
                                    max(values("retrace_time_ratio"), default=None)],
            "largest_jaggedness_mm": max(values("jaggedness_rms_mm"), default=None)}


if __name__ == "__main__":
    sys.exit(main())
