#!/usr/bin/env python3
"""The paper baseline against the improved algorithm on the same runs; a side-by-side table.

    python benchmarks/compare.py [--profile paper] [--seed S] [--reference square]
                                 [--shapes circle,l-notch] [--hidden N] [--jobs J]
                                 [--json out/compare.json]

First the improved tracer calibrates the arm (profile, seed) on the reference shape; then every
shape (the named ones and N random ones nobody has seen, seeds 31000 + k) is traced on the same
arm by both algorithms. Accuracy is the runner's metric: for the baseline its recorded points,
for the improved algorithm its compensated probe-centre points, both against the true
probe-centre path; "outline" is the improved object outline against the true outline. Lengths
in mm, forces in oz, times in s of workstation time.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

HIDDEN_BASE_SEED = 31000
"""Random shapes here use seeds HIDDEN_BASE_SEED + k, used nowhere else."""

PAIRED = [("rms mm", "rms_error_mm", "{:.3f}"), ("max mm", "max_error_mm", "{:.3f}"),
          ("gap mm", "largest_gap_mm", "{:.2f}"), ("closed", "closed", "{}"), ("jams", "jams", "{}"),
          ("Fmax oz", "max_force_oz", "{:.1f}"), ("moves/mm", "moves_per_mm", "{:.2f}"),
          ("time s", "sim_time_s", "{:.0f}")]


def _shape(spec: str):
    from forcetrace.shapes import load_shape, random_shape

    if spec.startswith("hidden-"):
        return random_shape(np.random.default_rng(int(spec.removeprefix("hidden-"))))
    return load_shape(spec)


def calibrate(profile: str, seed: int, reference: str):
    """Calibrate the arm on the reference shape; returns (Calibration, reference metrics)."""
    from forcetrace.improved.run import calibrate_on
    from forcetrace.sim import Workstation

    shape = _shape(reference)
    with Workstation.from_profile(profile, shape=shape, seed=seed) as ws:
        fit, outcome = calibrate_on(ws, shape)
    return fit, outcome.metrics


def run_one(job: tuple) -> dict:
    """Trace one shape with one algorithm on the arm (profile, seed); returns the metrics row."""
    from forcetrace.improved.run import run_improved
    from forcetrace.runner import prepare_approach, run_trace
    from forcetrace.sim import Workstation

    spec, algorithm, profile, seed, calibration = job
    shape = _shape(spec)
    with Workstation.from_profile(profile, shape=shape, seed=seed) as ws:
        outline = shape.placed(ws.table_origin_m)
        approach = prepare_approach(outline, ws.probe_radius_m, geometry=ws.nominal_geometry)
        kwargs = dict(outline_base=outline, probe_radius_m=ws.probe_radius_m, approach=approach,
                      geometry=ws.nominal_geometry)
        if algorithm == "paper":
            outcome = run_trace(ws.arm, ws.sensor, ws.clock, **kwargs)
        else:
            outcome = run_improved(ws.arm, ws.sensor, ws.clock, calibration=calibration, **kwargs)
    return {"shape": spec, "algorithm": algorithm, "profile": profile, "seed": seed, **outcome.metrics}


def markdown_table(rows: list[dict]) -> str:
    """Baseline (p) and improved (i) side by side, one line per shape."""
    by = {(r["shape"], r["algorithm"]): r for r in rows}
    shapes = list(dict.fromkeys(r["shape"] for r in rows))
    head = ["shape"] + [f"{title} p / i" for title, _, _ in PAIRED] + ["time i/p", "outline rms i"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for shape in shapes:
        p, i = by[(shape, "paper")], by[(shape, "improved")]
        cells = [shape] + [f"{fmt.format(p[key])} / {fmt.format(i[key])}" for _, key, fmt in PAIRED]
        cells += [f"{i['sim_time_s'] / p['sim_time_s']:.2f}", f"{i.get('outline_rms_error_mm', float('nan')):.3f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from forcetrace.shapes import named_shapes

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--profile", default="paper")
    parser.add_argument("--seed", type=int, default=2, help="which arm (its parametric errors)")
    parser.add_argument("--reference", default="square", help="the calibration artefact")
    parser.add_argument("--shapes", default=",".join(named_shapes()))
    parser.add_argument("--hidden", type=int, default=4, help="random unseen shapes")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", default="out/compare.json")
    args = parser.parse_args(argv)
    fit, reference_metrics = calibrate(args.profile, args.seed, args.reference)
    specs = [s for s in args.shapes.split(",") if s]
    specs += [f"hidden-{HIDDEN_BASE_SEED + k}" for k in range(args.hidden)]
    jobs = [(s, a, args.profile, args.seed, fit.geometry, fit.compliance) for s in specs for a in ("paper", "improved")]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(run_one, jobs))
    print(f"calibration on {args.reference} (arm sim:{args.profile}:{args.seed}): residual "
          f"{fit.residual_before_mm:.3f} -> {fit.residual_mm:.3f} mm, "
          f"reference trace {reference_metrics['sim_time_s']:.0f} s\n")
    print(markdown_table(rows))
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"calibration": fit.parameters(), "rows": rows}, indent=1, default=str))
    print(f"\nwrote {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
