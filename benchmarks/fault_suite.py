#!/usr/bin/env python3
"""Trace every named shape under every fault kind (and all at once); print a summary table.

    PYTHONPATH=src python benchmarks/fault_suite.py [--profile ideal] [--shapes square,circle]
                                                    [--faults dropout,spike] [--seed S] [--jobs J]
                                                    [--algorithm NAME|PATH.py:FACTORY]
                                                    [--json out/faults.json]

Each run is `forcetrace trace --faults KIND` on the MuJoCo workstation, recorded into a fresh
part library as the command does. Per fault kind (rows) it sums over the shapes:
    runs, injected (faults the injector made), detected (the tracer's faults_detected), missed
    and extra (per kind, injected but not detected / detected beyond what was injected: a sharp
    concave corner that trips the force watchdog is re-approached and counted as a slip),
    recovered (runs with faults that still closed), safe stops (stopped_safely), failed (neither),
    jams (controller lock-ups under force: the tracer's jam events plus the simulator's own
    count), points lost (points the tracer recorded that are not in the library), rms mm (mean).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

KINDS = ("none", "dropout", "spike", "stuck", "lockup", "slip", "serial-noise", "all")
COLUMNS = ("fault", "runs", "injected", "detected", "missed", "extra", "recovered", "safe stops",
           "failed", "jams", "points lost", "rms mm")


def run_one(job: tuple[str, str, str, int, str]) -> dict:
    """One trace of `shape` with fault `kind` injected; returns its row."""
    from forcetrace.shapes import load_shape
    from functools import partial

    from forcetrace.evaluation.metrics import Truth, score_outcome
    from forcetrace.jobs.session import trace_and_store
    from forcetrace.sim import Workstation
    from forcetrace.sim.faults import FAULT_KINDS, with_faults
    from forcetrace.store import Library
    from forcetrace.tracing.config import PAPER_CONFIG

    shape_name, kind, profile, seed, algorithm = job
    kinds = () if kind == "none" else FAULT_KINDS if kind == "all" else (kind,)
    shape = load_shape(shape_name)
    with tempfile.TemporaryDirectory() as tmp, Library.open(Path(tmp) / "lib.db") as library:
        with Workstation.from_profile(profile, shape=shape, seed=seed) as sim, \
                with_faults(sim, kinds, seed=seed) as (ws, log):
            truth = Truth.of_shape(shape, ws.table_origin_m)
            outcome = trace_and_store(ws, library, approach=None, shape=shape.name,
                                      outline_table_m=truth.vertices_table_m(),
                                      config=PAPER_CONFIG, profile=profile, algorithm=algorithm,
                                      probe=None, seed=seed,
                                      measure=partial(score_outcome, truth=truth,
                                                      probe_radius_m=ws.probe_radius_m))
            sim_jams = sim.jams
        stored = library.trace(outcome.trace_id).points
    m = outcome.metrics
    detected, injected = m["faults_detected"], dict(log)
    kinds_seen = set(detected) | set(injected)
    return {"missed": sum(max(0, injected.get(k, 0) - detected.get(k, 0)) for k in kinds_seen),
            "extra": sum(max(0, detected.get(k, 0) - injected.get(k, 0)) for k in kinds_seen),
            "shape": shape_name, "fault": kind, "injected": sum(log.values()),
            "detected": sum(m["faults_detected"].values()), "faults_detected": m["faults_detected"],
            "faults_injected": dict(log), "closed": m["closed"], "stopped_safely": m["stopped_safely"],
            "jams": m["jams"] + sim_jams, "points": len(outcome.result.contour),
            "points_lost": len(outcome.result.contour) - stored, "rms_error_mm": m["rms_error_mm"],
            "message": m["message"], "wall_time_s": outcome.wall_time_s}


def summarise(rows: list[dict]) -> list[dict]:
    """One summary per fault kind, in KINDS order."""
    table = []
    for kind in KINDS:
        group = [r for r in rows if r["fault"] == kind]
        if not group:
            continue
        table.append({
            "fault": kind, "runs": len(group), "injected": sum(r["injected"] for r in group),
            "detected": sum(r["detected"] for r in group),
            "missed": sum(r["missed"] for r in group), "extra": sum(r["extra"] for r in group),
            "recovered": sum(r["closed"] for r in group if r["injected"]),
            "safe stops": sum(r["stopped_safely"] for r in group),
            "failed": sum(not r["closed"] and not r["stopped_safely"] for r in group),
            "jams": sum(r["jams"] for r in group), "points lost": sum(r["points_lost"] for r in group),
            "rms mm": sum(r["rms_error_mm"] for r in group) / len(group)})
    return table


def markdown(table: list[dict]) -> str:
    """The summary as a Markdown table."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "|".join("---:" if c != "fault" else "---"
                                                              for c in COLUMNS) + "|"]
    for row in table:
        cells = [f"{row[c]:.3f}" if c == "rms mm" else str(row[c]) for c in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from forcetrace.shapes.named import named_shapes
    from forcetrace.terminal.progress import mapped

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="ideal")
    parser.add_argument("--shapes", default=",".join(named_shapes()))
    parser.add_argument("--faults", default=",".join(KINDS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", type=Path, help="also write every run's row here")
    parser.add_argument("--quiet", action="store_true", help="no progress line on the terminal")
    parser.add_argument("--algorithm", default="paper", help="paper, improved (uncalibrated), "
                        "PATH.py:FACTORY or MODULE:FACTORY")
    args = parser.parse_args(argv)
    jobs = [(shape, kind, args.profile, args.seed, args.algorithm) for kind in args.faults.split(",")
            for shape in args.shapes.split(",")]
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = mapped(pool, run_one, jobs, label="fault suite", quiet=args.quiet)
    for r in rows:
        if not r["closed"]:
            print(f"{r['fault']:>12} {r['shape']:<18} {r['message']}", file=sys.stderr)
    print(f"fault suite: {len(rows)} traces, profile {args.profile}, seed {args.seed}")
    print(markdown(summarise(rows)))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
