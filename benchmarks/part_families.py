#!/usr/bin/env python3
"""Trace parts nobody tuned for: random parts of every family, both algorithms, both profiles.

    python benchmarks/part_families.py --n N --seed S [--families star,gear] [--profiles ideal,paper]
                                       [--arm-seeds 4,11] [--reference-places P;P;..] [--jobs 2]
                                       [--json out/part_families.json]

Part k of a family is `forcetrace.shapes.families.family_part(family, rng)` at a
`random_placement`, rng = default_rng([S, family index, k]): the same --seed gives the same parts.
Each part is traced on the simulated workstation of arm seed --arm-seeds[k % len] with the
paper's algorithm and with `improved`, from the same start (where the table search, run on a
workstation of its own, touches the part) and the same power-on pose, as `forcetrace trace
--start X,Y --toward U,V` does. `improved` uses the arm's calibration on the square at --reference-places (as `forcetrace
calibrate --shape square --place ...` makes it, one per profile and arm seed; default the three
places of `forcetrace.improved.run.REFERENCE_PLACES`). Prints per family and profile: closed fraction,
watchdog stops, jams, peak force (worst), time ratio improved/paper (worst), rms (worst); then
the worst runs. Lengths in mm, forces in oz, times are workstation (simulated) seconds.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np


def part(family: str, seed: int, k: int):
    """Part k of `family` for --seed `seed`: (placed shape, placement)."""
    from forcetrace.shapes.families import FAMILIES, family_part, placed_part

    rng = np.random.default_rng([seed, FAMILIES.index(family), k])
    return placed_part(family_part(family, rng, name=f"{family}-{seed}-{k}"), rng)


def calibration(job: tuple[str, int, tuple[str, ...]]) -> tuple[tuple[str, int], dict]:
    """The square's calibration of arm (profile, seed) at the places (DX,DY,DEG texts), in the
    stored form: what `forcetrace calibrate --shape square --place P1 --place P2 ...` stores."""
    from forcetrace.arm.kinematics import DEFAULT_GEOMETRY
    from forcetrace.improved.run import fit_references, trace_reference
    from forcetrace.shapes import parse_placement
    from forcetrace.sim import Workstation
    from forcetrace.sim.part import load_placed_shape

    profile, arm_seed, places = job
    references = []
    for where in places:
        square = load_placed_shape("square", parse_placement(where), profile=profile, geometry=DEFAULT_GEOMETRY)
        with Workstation.from_profile(profile, shape=square, seed=arm_seed) as ws:
            references.append(trace_reference(ws, square))
            nominal, probe_radius_m = ws.nominal_geometry, ws.probe_radius_m
    fit = fit_references(references, nominal=nominal, probe_radius_m=probe_radius_m)
    return (profile, arm_seed), fit.parameters()


def trace_part(job: tuple[str, int, int, str, int, dict]) -> list[dict]:
    """Part (family, seed, k) under `profile` on arm seed `arm_seed`: one row per algorithm."""
    from forcetrace.algorithms import resolve
    from forcetrace.evaluation.metrics import Truth, score_outcome
    from forcetrace.sim import Workstation
    from forcetrace.tracing.pipeline import run
    from forcetrace.tracing.runner import search_start
    from forcetrace.tracing.strategies import AlgorithmSetup

    family, seed, k, profile, arm_seed, calibrated = job
    shape, placement = part(family, seed, k)
    with Workstation.from_profile(profile, shape=shape, seed=arm_seed) as ws:
        search = search_start(ws.arm, ws.sensor, ws.clock, table_origin_m=ws.table_origin_m,
                              probe_radius_m=ws.probe_radius_m, geometry=ws.nominal_geometry)
    if search.approach is None:
        return [dict(family=family, k=k, profile=profile, algorithm=name, closed=False,
                     message=search.message, place=placement.text()) for name in ("paper", "improved")]
    start, rows = search.approach, []
    for name in ("paper", "improved"):  # each from the power-on pose, as `trace --start` does
        with Workstation.from_profile(profile, shape=shape, seed=arm_seed) as ws:
            setup = AlgorithmSetup(geometry=ws.nominal_geometry,
                                   calibration=calibrated if name == "improved" else None)
            outcome = run(ws, resolve(name).build(setup), start)
            score_outcome(outcome, Truth.of_shape(shape, ws.table_origin_m), probe_radius_m=ws.probe_radius_m)
        m = outcome.metrics
        rows.append(dict(family=family, k=k, profile=profile, arm_seed=arm_seed, algorithm=name,
                         place=placement.text(), start=[float(v) for v in start.start_xy_m],
                         toward=[float(v) for v in start.direction_xy],
                         **{key: m.get(key) for key in (
                             "closed", "points", "message", "stopped_safely", "jams", "max_force_oz",
                             "sim_time_s", "rms_error_mm", "max_error_mm", "stiffness_n_per_mm",
                             "chatter_predicted")},
                         watchdog_stop="watchdog" in str(m.get("message"))))
    return rows


def summary_rows(rows: list[dict]) -> list[dict]:
    """One row per (family, profile): closed fractions, stops, jams, worst peak, ratio, rms."""
    out = []
    keys = sorted({(r["family"], r["profile"]) for r in rows})
    for family, profile in keys:
        these = [r for r in rows if r["family"] == family and r["profile"] == profile]
        by = {a: [r for r in these if r["algorithm"] == a] for a in ("paper", "improved")}
        ratios = []
        for r in by["improved"]:
            base = [b for b in by["paper"] if b["k"] == r["k"]]
            if base and base[0].get("sim_time_s") and r.get("sim_time_s") is not None:
                ratios.append(r["sim_time_s"] / base[0]["sim_time_s"])
        row = dict(family=family, profile=profile, parts=len(by["paper"]))
        for a, rs in by.items():
            row[f"{a}_closed"] = sum(bool(r["closed"]) for r in rs) / max(len(rs), 1)
            row[f"{a}_watchdog"] = sum(bool(r.get("watchdog_stop")) for r in rs)
            row[f"{a}_jams"] = sum(int(r.get("jams") or 0) for r in rs)
            row[f"{a}_peak_oz"] = max((r.get("max_force_oz") or 0.0 for r in rs), default=None)
            row[f"{a}_rms_mm"] = max((r["rms_error_mm"] for r in rs if r.get("rms_error_mm") is not None),
                                     default=None)
        row["ratio_worst"] = max(ratios, default=None)
        out.append(row)
    return out


def _fmt(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def markdown(summary: list[dict]) -> str:
    """The summary as a markdown table."""
    head = ("| family | profile | parts | closed paper | closed improved | watchdog stops p/i | "
            "jams p/i | peak oz p/i (worst) | time improved/paper (worst) | rms mm p/i (worst) |")
    lines = [head, "|" + "---|" * 10]
    for r in summary:
        lines.append(
            f"| {r['family']} | {r['profile']} | {r['parts']} | {r['paper_closed']:.2f} | "
            f"{r['improved_closed']:.2f} | {r['paper_watchdog']}/{r['improved_watchdog']} | "
            f"{r['paper_jams']}/{r['improved_jams']} | {_fmt(r['paper_peak_oz'], '.1f')}/"
            f"{_fmt(r['improved_peak_oz'], '.1f')} | {_fmt(r['ratio_worst'], '.2f')} | "
            f"{_fmt(r['paper_rms_mm'], '.3f')}/{_fmt(r['improved_rms_mm'], '.3f')} |")
    return "\n".join(lines)


def worst(rows: list[dict], count: int = 8) -> str:
    """The runs that did not close, then the highest peaks: one line each."""
    failed = [r for r in rows if not r["closed"]]
    peaks = sorted((r for r in rows if r["closed"]), key=lambda r: -(r.get("max_force_oz") or 0.0))
    lines = []
    for r in (failed + peaks)[:count]:
        lines.append(f"{r['family']}-{r['k']} {r['profile']} {r['algorithm']} place {r.get('place')} "
                     f"closed={r['closed']} peak={_fmt(r.get('max_force_oz'), '.1f')} oz "
                     f"rms={_fmt(r.get('rms_error_mm'), '.3f')} mm: {r.get('message')}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from forcetrace.improved.run import REFERENCE_PLACES
    from forcetrace.shapes.families import FAMILIES

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=2, help="parts per family")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--families", default=",".join(FAMILIES))
    parser.add_argument("--profiles", default="ideal,paper")
    parser.add_argument("--arm-seeds", default="4,11")
    parser.add_argument("--reference-places", default=";".join(REFERENCE_PLACES),
                        help="where the square stands for the calibration, DX,DY,DEG;... (default: "
                        "forcetrace.improved.run.REFERENCE_PLACES; 0,0,0 for the centre alone)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", default="out/part_families.json")
    args = parser.parse_args(argv)
    families = args.families.split(",")
    unknown = sorted(set(families) - set(FAMILIES))
    if unknown:
        parser.exit(2, f"part_families: error: unknown families {unknown}; valid: {', '.join(FAMILIES)}\n")
    profiles, arm_seeds = args.profiles.split(","), [int(s) for s in args.arm_seeds.split(",")]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        places = tuple(args.reference_places.split(";"))
        calibrations = dict(pool.map(calibration, [(p, s, places) for p in profiles for s in arm_seeds]))
        jobs = [(f, args.seed, k, p, arm_seeds[k % len(arm_seeds)], calibrations[p, arm_seeds[k % len(arm_seeds)]])
                for f in families for k in range(args.n) for p in profiles]
        rows = [row for rs in pool.map(trace_part, jobs) for row in rs]
    summary = summary_rows(rows)
    print(f"part families: --n {args.n} --seed {args.seed}, arm seeds {arm_seeds}, square at {places}")
    print(markdown(summary))
    print("\nworst runs:")
    print(worst(rows))
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"rows": rows, "summary": summary}, indent=1))
    print(f"\nwrote {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
