#!/usr/bin/env python3
"""Trace every named shape (and some unseen random ones) under every profile; print a table.

    python benchmarks/trace_suite.py [--profiles ideal,paper] [--shapes square,circle]
                                     [--hidden N] [--seed S] [--jobs J] [--json out/suite.json]
                                     [--algorithm paper|improved|PATH.py:FACTORY|MODULE:FACTORY]

Each row is one TRACE (with --algorithm, default the paper's; a plug-in runs exactly like the
built-in ones, uncalibrated) on the MuJoCo workstation, started where the table search
(`forcetrace.tracing.search`) touches the part, followed by a RETRACE of its joint angles; figures are
the runner's, scored by `forcetrace.evaluation.metrics` against the simulated part (lengths in mm,
forces in oz, times in s; the search's own time is not in sim_time_s).
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

COLUMNS = [
    ("shape", "shape", "{}"),
    ("profile", "profile", "{}"),
    ("closed", "closed", "{}"),
    ("points", "points", "{}"),
    ("moves/mm", "moves_per_mm", "{:.2f}"),
    ("rms mm", "rms_error_mm", "{:.3f}"),
    ("max mm", "max_error_mm", "{:.3f}"),
    ("gap mm", "largest_gap_mm", "{:.2f}"),
    ("dx mm", "x_extent_error_mm", "{:+.2f}"),
    ("dy mm", "y_extent_error_mm", "{:+.2f}"),
    ("losses", "contact_losses", "{}"),
    ("unrec", "unrecovered_losses", "{}"),
    ("band", "band_fraction", "{:.2f}"),
    ("band reads", "reading_band_fraction", "{:.2f}"),
    ("Fmax oz", "max_force_oz", "{:.1f}"),
    ("jams", "jams", "{}"),
    ("trace s", "sim_time_s", "{:.0f}"),
    ("retrace/trace", "retrace_ratio", "{:.2f}"),
    ("wall s", "wall_time_s", "{:.1f}"),
]


def run_one(job: tuple[str, str, int, int | None, str]) -> dict:
    """Trace one shape under one profile with one algorithm; returns the metrics row."""
    from forcetrace.algorithms import resolve
    from forcetrace.evaluation.metrics import Truth, score_outcome
    from forcetrace.jobs.session import retrace_waypoints
    from forcetrace.shapes import load_shape, random_shape
    from forcetrace.sim import Workstation
    from forcetrace.tracing.config import PAPER_CONFIG
    from forcetrace.tracing.pipeline import run
    from forcetrace.tracing.replay import retrace
    from forcetrace.tracing.runner import search_start
    from forcetrace.tracing.strategies import AlgorithmSetup

    spec, profile, seed, hidden_seed, algorithm_spec = job
    shape = random_shape(np.random.default_rng(hidden_seed)) if hidden_seed is not None else load_shape(spec)
    with Workstation.from_profile(profile, shape=shape, seed=seed) as ws:
        search = search_start(ws.arm, ws.sensor, ws.clock, table_origin_m=ws.table_origin_m,
                              probe_radius_m=ws.probe_radius_m, geometry=ws.nominal_geometry)
        if search.approach is None:
            raise RuntimeError(f"{spec}: {search.message}")
        algorithm = resolve(algorithm_spec).build(AlgorithmSetup(geometry=ws.nominal_geometry))
        outcome = run(ws, algorithm, search.approach)
        score_outcome(outcome, Truth.of_shape(shape, ws.table_origin_m), probe_radius_m=ws.probe_radius_m)
        paths = retrace_waypoints(outcome.result.contour, PAPER_CONFIG.safe_p_base_m,
                                  ws.nominal_geometry, ws.arm.joints())
        replay = retrace(ws.arm, ws.clock, outcome.result.contour, **paths)
    row = {"shape": spec if hidden_seed is None else f"hidden-{hidden_seed}", "profile": profile,
           "seed": seed, **outcome.metrics}
    row["retrace_ratio"] = replay.sim_time_s / max(outcome.result.sim_time_s, 1e-9)
    return row


def markdown_table(rows: list[dict]) -> str:
    """The rows as a GitHub-flavoured markdown table."""
    lines = ["| " + " | ".join(title for title, _, _ in COLUMNS) + " |",
             "|" + "---|" * len(COLUMNS)]
    for row in rows:
        lines.append("| " + " | ".join(fmt.format(row[key]) for _, key, fmt in COLUMNS) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from forcetrace.shapes import named_shapes
    from forcetrace.terminal.progress import mapped

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--profiles", default="ideal,paper")
    parser.add_argument("--shapes", default=",".join(named_shapes()))
    parser.add_argument("--hidden", type=int, default=2, help="random unseen shapes per profile")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", default="out/trace_suite.json")
    parser.add_argument("--quiet", action="store_true", help="no progress line on the terminal")
    parser.add_argument("--algorithm", default="paper", help="paper, improved, PATH.py:FACTORY or MODULE:FACTORY")
    args = parser.parse_args(argv)
    from forcetrace.algorithms import resolve
    from forcetrace.errors import UsageError

    try:
        resolve(args.algorithm)  # a bad plug-in: one line, before any worker starts
    except UsageError as error:
        parser.exit(2, f"trace_suite: error: {error}\n")
    a = args.algorithm
    jobs = [(s, p, args.seed, None, a) for p in args.profiles.split(",") for s in args.shapes.split(",")]
    jobs += [(None, p, args.seed, 1000 + k, a) for p in args.profiles.split(",") for k in range(args.hidden)]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = mapped(pool, run_one, jobs, label="trace suite", quiet=args.quiet)
    print(markdown_table(rows))
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(rows, indent=1))
    print(f"\nwrote {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
