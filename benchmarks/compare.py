#!/usr/bin/env python3
"""The paper baseline against the improved algorithm on the same runs; a side-by-side table.

    python benchmarks/compare.py [--profile paper] [--seed S | --seeds 0,4,11] [--reference square]
                                 [--shapes circle,l-notch] [--hidden N] [--jobs J]
                                 [--json out/compare.json]

First the improved tracer calibrates each arm (profile, seed) on the reference shape; then every
shape (the named ones and N random ones nobody has seen, seeds 31000 + k) is traced on the same
arm by the paper baseline (p), the improved algorithm with the calibration (i) and without it
(u). The last two columns are the improved run's ratios to the workstation's floors
(`forcetrace.sim.floors`: accuracy from force noise through the compliance, time from one
corner-safe step per point plus the setup at the envelope's longest moves). Accuracy is the runner's metric: for the baseline its recorded points,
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

ALGORITHMS = ("paper", "improved", "uncalibrated")
"""Columns p / i / u: the paper baseline, improved after calibration, improved without it."""

TRIPLED = [("rms mm", "rms_error_mm", "{:.3f}"), ("max mm", "max_error_mm", "{:.3f}"),
           ("closed", "closed", "{}"), ("jams", "jams", "{}"), ("Fmax oz", "max_force_oz", "{:.1f}"),
           ("moves/mm", "moves_per_mm", "{:.2f}"), ("time s", "sim_time_s", "{:.0f}")]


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
    """Trace one shape with one algorithm on the arm (profile, seed), started where the table
    search touches it; returns the metrics row (scored against the simulated part)."""
    from forcetrace.evaluation.metrics import Truth, score_outcome
    from forcetrace.improved.run import run_improved
    from forcetrace.sim import Workstation
    from forcetrace.tracing.runner import run_trace, search_start

    spec, algorithm, profile, seed, geometry, compliance = job
    shape = _shape(spec)
    with Workstation.from_profile(profile, shape=shape, seed=seed) as ws:
        search = search_start(ws.arm, ws.sensor, ws.clock, table_origin_m=ws.table_origin_m,
                              probe_radius_m=ws.probe_radius_m, geometry=ws.nominal_geometry)
        if search.approach is None:
            raise RuntimeError(f"{spec}: {search.message}")
        approach = search.approach
        kwargs = dict(probe_radius_m=ws.probe_radius_m, approach=approach,
                      geometry=ws.nominal_geometry)
        if algorithm == "paper":
            outcome = run_trace(ws.arm, ws.sensor, ws.clock, **kwargs)
        elif algorithm == "improved":
            outcome = run_improved(ws.arm, ws.sensor, ws.clock, calibration=geometry,
                                   compliance=compliance, **kwargs)
        else:
            outcome = run_improved(ws.arm, ws.sensor, ws.clock, **kwargs)
        score_outcome(outcome, Truth.of_shape(shape, ws.table_origin_m), probe_radius_m=ws.probe_radius_m)
    start = np.array([*approach.start_xy_m, 0.02])
    return {"shape": spec, "algorithm": algorithm, "profile": profile, "seed": seed,
            "start_m": start.tolist(), **outcome.metrics}


def workstation_floors(profile: str):
    """The floors of the workstation `profile` (`forcetrace.sim.floors`), with a function giving
    the time floor of a row (its perimeter and start)."""
    from forcetrace.shapes import load_shape
    from forcetrace.sim import Workstation
    from forcetrace.sim.floors import floors, measure_move_s, setup_moves
    from forcetrace.tracing.config import PAPER_CONFIG

    with Workstation.from_profile(profile, shape=load_shape("square"), seed=0) as ws:
        g = ws.nominal_geometry
        step = measure_move_s(ws.arm, ws.clock, g, step_m=0.0006)
        longest = measure_move_s(ws.arm, ws.clock, g, step_m=0.038)
        base = floors(ws.profile, g, move_step_s=step, move_setup_s=longest, setup_moves=0)

    def time_floor_s(row: dict) -> float:
        n = setup_moves(g, safe_m=PAPER_CONFIG.safe_p_base_m, start_m=row["start_m"])
        return base.time_s(row["true_perimeter_mm"]) + n * longest

    return base, time_floor_s


def markdown_table(rows: list[dict], time_floor_s=None, accuracy_floor_mm: float | None = None) -> str:
    """Baseline (p), improved after calibration (i) and without it (u), one line per seed and
    shape; with floors, the improved run's ratio to each."""
    by = {(r["seed"], r["shape"], r["algorithm"]): r for r in rows}
    keys = list(dict.fromkeys((r["seed"], r["shape"]) for r in rows))
    head = (["seed", "shape"] + [f"{title} p / i / u" for title, _, _ in TRIPLED]
            + ["time i/p", "time u/p", "outline rms i"])
    if time_floor_s is not None:
        head += ["rms i/floor", "time i/floor"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for seed, shape in keys:
        p, i, u = (by[(seed, shape, a)] for a in ALGORITHMS)
        cells = [str(seed), shape] + [" / ".join(fmt.format(r[key]) for r in (p, i, u)) for _, key, fmt in TRIPLED]
        cells += [f"{i['sim_time_s'] / p['sim_time_s']:.2f}", f"{u['sim_time_s'] / p['sim_time_s']:.2f}",
                  f"{i.get('outline_rms_error_mm', float('nan')):.3f}"]
        if time_floor_s is not None:
            cells += [f"{i['rms_error_mm'] / accuracy_floor_mm:.2f}", f"{i['sim_time_s'] / time_floor_s(i):.2f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from forcetrace.shapes import named_shapes
    from forcetrace.terminal.progress import mapped

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--profile", default="paper")
    parser.add_argument("--seed", type=int, default=2, help="which arm (its parametric errors)")
    parser.add_argument("--seeds", default=None, help="several arms, comma-separated (overrides --seed)")
    parser.add_argument("--reference", default="square", help="the calibration artefact")
    parser.add_argument("--shapes", default=",".join(named_shapes()))
    parser.add_argument("--hidden", type=int, default=4, help="random unseen shapes")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", default="out/compare.json")
    parser.add_argument("--quiet", action="store_true", help="no progress line on the terminal")
    args = parser.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",") if s] if args.seeds else [args.seed]
    specs = [s for s in args.shapes.split(",") if s]
    specs += [f"hidden-{HIDDEN_BASE_SEED + k}" for k in range(args.hidden)]
    floor, time_floor_s = workstation_floors(args.profile)
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        fits = dict(zip(seeds, pool.map(calibrate, [args.profile] * len(seeds), seeds,
                                        [args.reference] * len(seeds))))
        jobs = [(s, a, args.profile, seed, fits[seed][0].gear_trains, fits[seed][0].compliance)
                for seed in seeds for s in specs for a in ALGORITHMS]
        rows = mapped(pool, run_one, jobs, label="compare", quiet=args.quiet)
    for seed in seeds:
        fit, reference_metrics = fits[seed]
        c = fit.compliance.as_dict() if fit.compliance else {}
        print(f"calibration on {args.reference} (arm sim:{args.profile}:{seed}): residual "
              f"{fit.residual_before_mm:.3f} -> {fit.residual_mm:.3f} mm, compliance c_rr "
              f"{c.get('c_rr_mm_per_n', float('nan')):.4f} +- {fit.sigma.get('c_rr', float('nan')) * 1e3:.4f}, "
              f"c_tt {c.get('c_tt_mm_per_n', float('nan')):.4f} +- {fit.sigma.get('c_tt', float('nan')) * 1e3:.4f} mm/N, "
              f"reference traces {fit.extra.get('reference_sim_time_s', reference_metrics['sim_time_s']):.0f} s")
    print(f"floors ({args.profile}): accuracy {floor.accuracy_mm:.4f} mm rms (force noise; encoder bound "
          f"{floor.encoder_mm:.4f} mm), time {floor.per_mm_s:.3f} s/mm + {floor.fixed_s:.1f} s + setup moves "
          f"(corner-safe step {floor.corner_step_mm:.2f} mm)\n")
    print(markdown_table(rows, time_floor_s, floor.accuracy_mm))
    for row in rows:
        row["time_floor_s"] = time_floor_s(row)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"calibration": {s: f.parameters() for s, (f, _) in fits.items()},
                                           "floors": floor.as_dict(), "rows": rows}, indent=1, default=str))
    print(f"\nwrote {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
