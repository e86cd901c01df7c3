"""Benchmark trace wall time and sweep throughput, in one run (figures, never assertions).

Run: PYTHONPATH=src python benchmarks/sweep.py [--baseline DIR] [--pairs N] [--runs N]
     [--fsync-delay-ms MS]

1. Single trace: `forcetrace trace --shape square --profile paper --seed 0 --json` as a user
   runs it (its own process, the part library committing every point), timed as wall time per
   mm of the true perimeter: the whole process, its CPU, and the trace loop alone (the JSON's
   ``wall_time_s``, library included), plus the trace loop in process without the library
   (what a sweep's run does). This tree starts from ``--start 0.264,0 --toward 1,0``: the
   approach older trees planned from the known outline (they had no table search), so both
   trees trace the same contour and the check "same contour" compares them to the last bit;
   this tree's own default (the table search first, 52 s of simulated time more) is timed
   too, as "process, with search". With ``--baseline DIR`` (a checkout of an older commit,
   for example ``git worktree add /tmp/base e75d2d9``) the same work from DIR/src runs in turn
   with this tree's, pair by pair (A B A B ...), and the ratio this/baseline is the median of
   the pairs' ratios: pairing keeps it meaningful on a machine whose load drifts.
   With ``--fsync-delay-ms MS`` (and strace installed) both trees' processes run once more per
   pair with every fsync MS longer (strace's fault injection): a slow or busy disk, where the
   durable per-point commit costs the most (this tree commits from a writer thread,
   `forcetrace.store.recorder`).
   Bytecode: every timed process reads the package's compiled bytecode (``__pycache__``, written
   by one untimed warm-up trace per tree), as an installed package has it (pip compiles it at
   install, Python at the first import); ``PYTHONDONTWRITEBYTECODE`` is removed from the
   children's environment. "process, compiling" runs the same trace from a copy of the tree's
   sources with ``PYTHONDONTWRITEBYTECODE=1``, so it compiles every module of the package each
   time (what a machine that sets that variable pays; the libraries' bytecode stays cached).
2. Sweep throughput: the same small sweep (square and circle, paper profile and algorithm,
   ``--runs`` arms) on an embedded Dask LocalCluster with 1 and then 2 worker processes, in
   turn ``--pairs`` times: runs per second, runs per second per worker, and the 2-worker /
   1-worker ratio (ideal scaling is 2.0 on an otherwise idle machine with 2 cores).

The load average at the start and end is printed: the machine's other work shares the cores.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE_SRC = Path(__file__).resolve().parent.parent / "src"
TRACE_ARGS = ("trace", "--shape", "square", "--profile", "paper", "--seed", "0", "--json")
OPERATOR_START = ("--start", "0.264,0", "--toward", "1,0")
"""The approach older trees planned from the outline: x_min - probe radius - 8 mm, centre y."""


LOOP_DRIVER = """
import json, time
import numpy as np
from forcetrace.shapes import load_shape
from forcetrace.sim import Workstation
from forcetrace.tracing.runner import run_trace
try:  # this tree: the approach is the operator's, the truth only measures
    from forcetrace.evaluation.metrics import Truth, score_outcome
    from forcetrace.tracing.approach import Approach
    known_outline = False
except ImportError:  # older trees: the tracer took the outline (only to measure it)
    from forcetrace.tracing.runner import Approach
    known_outline = True
shape = load_shape("square")
with Workstation.from_profile("paper", shape=shape, seed=0) as ws:
    approach = Approach(start_xy_m=np.array([0.264, 0.0]), direction_xy=np.array([1.0, 0.0]))
    extra = {"outline_base": shape.placed(ws.table_origin_m)} if known_outline else {}
    wall, cpu = time.perf_counter(), time.process_time()
    outcome = run_trace(ws.arm, ws.sensor, ws.clock, probe_radius_m=ws.probe_radius_m,
                        approach=approach, geometry=ws.nominal_geometry, **extra)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    if not known_outline:
        score_outcome(outcome, Truth.of_shape(shape, ws.table_origin_m), probe_radius_m=ws.probe_radius_m)
print(json.dumps({"loop_s": wall, "loop_cpu_s": cpu, "perimeter_mm": outcome.metrics["true_perimeter_mm"],
                  "rms_error_mm": outcome.metrics["rms_error_mm"], "points": len(outcome.result.contour)}))
"""
"""The trace loop alone, in process, without the part library (what a sweep run does), from
OPERATOR_START in any tree."""


def _child(src: Path, argv: list[str], *, prefix: tuple[str, ...] = (),
           compile_each_time: bool = False) -> tuple[dict, float, float]:
    """Run `python argv` with PYTHONPATH=src (under `prefix`, e.g. strace): (last stdout line
    as JSON, wall [s], CPU [s]). Bytecode is read from and written to ``__pycache__`` unless
    compile_each_time (``PYTHONDONTWRITEBYTECODE=1``: no bytecode is written)."""
    env = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(src)
    if compile_each_time:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run([*prefix, sys.executable, *argv], env=env, capture_output=True, text=True,
                          check=False)
    wall_s = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{argv[:3]} from {src} exited {done.returncode}: {done.stderr.strip()[-300:]}")
    cpu_s = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return json.loads(done.stdout.strip().splitlines()[-1]), wall_s, cpu_s


def trace_argv(db: Path, *, baseline: bool) -> list[str]:
    """`python` arguments of the timed `forcetrace trace` into library db: from OPERATOR_START in
    this tree; older trees plan that start themselves."""
    return ["-m", "forcetrace.cli", *TRACE_ARGS, *(() if baseline else OPERATOR_START), "--db", str(db)]


def source_copy(src: Path, into: Path) -> Path:
    """A copy of the package sources src (no ``__pycache__``) under `into`, to run compiling."""
    copy = into / "src"
    shutil.copytree(src, copy, ignore=shutil.ignore_patterns("__pycache__"))
    return copy


def trace_once(src: Path, uncompiled_src: Path, db: Path, *, baseline: bool) -> dict:
    """One `forcetrace trace` process (from OPERATOR_START in this tree; older trees plan that
    start themselves) with its bytecode cached and one compiling from uncompiled_src, this
    tree's default with the table search, and one library-free trace loop from `src`, per mm
    of the true perimeter [ms/mm]."""
    summary, process_s, process_cpu_s = _child(src, trace_argv(db, baseline=baseline))
    _, compiling_s, _ = _child(uncompiled_src, trace_argv(db.with_suffix(".compiling.db"), baseline=baseline),
                               compile_each_time=True)
    loop, _, _ = _child(src, ["-c", LOOP_DRIVER])
    per_mm = 1e3 / summary["true_perimeter_mm"]
    figures = {"process": process_s * per_mm, "process cpu": process_cpu_s * per_mm,
               "process, compiling": compiling_s * per_mm,
               "trace loop": summary["wall_time_s"] * per_mm,
               "loop, no library": loop["loop_s"] * per_mm,
               "loop cpu, no library": loop["loop_cpu_s"] * per_mm,
               "rms_error_mm": summary["rms_error_mm"], "points": summary["points"],
               "same": loop["rms_error_mm"] == summary["rms_error_mm"] and loop["points"] == summary["points"]}
    if not baseline:
        searched, search_s, _ = _child(src, ["-m", "forcetrace.cli", *TRACE_ARGS, "--db", str(db.with_suffix(".search.db"))])
        figures["process, with search"] = search_s * 1e3 / searched["true_perimeter_mm"]
    return figures


FIGURES = ("process", "process cpu", "process, compiling", "trace loop", "loop, no library",
           "loop cpu, no library")
"""Per-mm figures of `trace_once` [ms/mm]: wall of the whole `forcetrace trace` process, its
CPU (user + system: what wall would be on an idle core), the process compiling the package's
sources, its trace loop (JSON wall_time_s, the library committing every point), and the trace
loop without the library, wall and CPU."""


def slow_disk(baseline: Path, pairs: int, delay_ms: float) -> None:
    """Print the `forcetrace trace` process on a slow disk: every fsync (the durable commit of
    each point and event) delayed by delay_ms under strace's fault injection, this tree against
    the baseline, pair by pair."""
    if shutil.which("strace") is None:
        print("slow disk: skipped (needs strace)")
        return
    prefix = ("strace", "-f", "--seccomp-bpf", "-qq", "-o", "/dev/null", "-e", "trace=fsync,fdatasync",
              "-e", f"inject=fsync,fdatasync:delay_exit={int(delay_ms * 1000)}")
    walls: dict[str, list[float]] = {"this": [], "baseline": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(pairs):
            for name, src in (("this", HERE_SRC), ("baseline", baseline / "src")):
                db = Path(tmp) / f"slow-{name}-{i}.db"
                summary, wall_s, _ = _child(src, trace_argv(db, baseline=name == "baseline"), prefix=prefix)
                walls[name].append(wall_s * 1e3 / summary["true_perimeter_mm"])
    ratios = [a / b for a, b in zip(walls["this"], walls["baseline"])]
    print(f"slow disk (every fsync {delay_ms:g} ms longer, strace fault injection), `forcetrace trace` process: "
          f"this {statistics.median(walls['this']):.2f}, baseline {statistics.median(walls['baseline']):.2f} ms/mm; "
          f"ratio median of pairs {statistics.median(ratios):.3f} (min {min(ratios):.3f}, max {max(ratios):.3f})")


def single_trace(baseline: Path | None, pairs: int) -> None:
    """Print wall time per mm of a single trace (and this/baseline ratios with a baseline)."""
    trees = [("this", HERE_SRC)] + ([("baseline", baseline / "src")] if baseline else [])
    runs: dict[str, list[dict]] = {name: [] for name, _ in trees}
    with tempfile.TemporaryDirectory() as tmp:
        uncompiled = {name: source_copy(src, Path(tmp) / name) for name, src in trees}
        for name, src in trees:  # warm-up, untimed: writes the bytecode, fills the disk cache
            _child(src, trace_argv(Path(tmp) / f"{name}-warm-up.db", baseline=name == "baseline"))
        for i in range(pairs):
            for name, src in trees:
                runs[name].append(trace_once(src, uncompiled[name], Path(tmp) / f"{name}-{i}.db",
                                             baseline=name == "baseline"))
                print(f"  ({name} {i + 1}: " + ", ".join(f"{k} {runs[name][-1][k]:.2f}" for k in FIGURES)
                      + f" ms/mm; load {os.getloadavg()[0]:.1f})", flush=True)
    print("single trace: forcetrace trace --shape square --profile paper --seed 0 "
          f"(this tree: {' '.join(OPERATOR_START)}, the start older trees planned; "
          f"{pairs} run(s) per tree; bytecode cached except 'process, compiling'; "
          "medians, ms per mm of true perimeter)")
    print(f"  {'':9s}" + "".join(f"{k:>22s}" for k in FIGURES))
    for name, rows in runs.items():
        print(f"  {name:9s}" + "".join(f"{statistics.median(r[k] for r in rows):22.2f}" for k in FIGURES)
              + f"   ({rows[0]['points']} points, rms {rows[0]['rms_error_mm']!r} mm)")
    if baseline:
        ratios = {k: [a[k] / b[k] for a, b in zip(runs["this"], runs["baseline"])] for k in FIGURES}
        print(f"  {'ratio':9s}" + "".join(f"{statistics.median(ratios[k]):22.3f}" for k in FIGURES)
              + "   (this / baseline, median of the pairs)")
        print(f"  {'min-max':9s}" + "".join(f"{min(ratios[k]):>10.3f}-{max(ratios[k]):<11.3f}" for k in FIGURES))
        sweep_run = [a["loop, no library"] / b["process"] for a, b in zip(runs["this"], runs["baseline"])]
        print(f"  a sweep's run (trace loop, no library, no start-up) / a baseline `forcetrace trace` "
              f"process: median of pairs {statistics.median(sweep_run):.3f} "
              f"(min {min(sweep_run):.3f}, max {max(sweep_run):.3f})")
        same = all(a["rms_error_mm"] == b["rms_error_mm"] and a["points"] == b["points"] and a["same"]
                   for a, b in zip(runs["this"], runs["baseline"]))
        print(f"  same contour figures (points, rms to the last bit) in every run of both trees: {same}")
    searched = [r["process, with search"] for r in runs["this"]]
    print(f"  this tree's default `forcetrace trace` (table search first): process {statistics.median(searched):.2f} "
          "ms/mm (median)" + ("" if not baseline else f"; / baseline process: median of pairs "
          f"{statistics.median(a / b['process'] for a, b in zip(searched, runs['baseline'])):.3f}"))


def sweep_throughput(runs: int, pairs: int) -> None:
    """Print runs per second of one small sweep on 1 and 2 LocalCluster workers, in turn."""
    from forcetrace.sweep.engine import embedded_cluster, sweep
    from forcetrace.sweep.plan import SweepPlan

    plan = SweepPlan.build(shapes=("square", "circle"), seeds=range(runs), profile="paper",
                           algorithms=("paper",))
    rates: dict[int, list[float]] = {1: [], 2: []}
    cores: dict[int, list[float]] = {1: [], 2: []}
    cpu_per_run: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(pairs):
        for workers in (1, 2):
            with embedded_cluster(workers=workers) as client:
                client.run(_warm_up)
                t0 = time.perf_counter()
                rows = list(sweep(client, plan.runs))
                wall_s = time.perf_counter() - t0
            cpu_s = sum(r["cpu_time_s"] for r in rows)
            rates[workers].append(len(rows) / wall_s)
            cores[workers].append(cpu_s / wall_s)
            cpu_per_run[workers].append(cpu_s / len(rows))
            print(f"  ({workers} worker(s): {len(rows)} runs at {rates[workers][-1]:.3f} runs/s, "
                  f"{cores[workers][-1]:.2f} cores busy with runs, load {os.getloadavg()[0]:.1f})",
                  flush=True)
    print(f"sweep throughput: {len(plan.runs)} runs (square, circle x seeds 0-{runs - 1}, paper), "
          f"{pairs} pair(s) of 1 then 2 workers")
    for workers, values in rates.items():
        median = statistics.median(values)
        print(f"  {workers} worker(s): {median:.3f} runs/s, {median / workers:.3f} runs/s per worker, "
              f"{statistics.median(cpu_per_run[workers]):.1f} CPU s per run, "
              f"{statistics.median(cores[workers]):.2f} cores busy "
              f"(runs/s each time: {', '.join(f'{v:.3f}' for v in values)})")
    ratios = [b / a for a, b in zip(rates[1], rates[2])]
    print(f"  2 workers / 1 worker: median of pairs {statistics.median(ratios):.2f}x throughput "
          f"(each pair: {', '.join(f'{r:.2f}' for r in ratios)}); CPU per run 2/1: "
          f"{statistics.median(cpu_per_run[2]) / statistics.median(cpu_per_run[1]):.2f} "
          "(1.0: no per-run cost of running two at once; throughput then scales with the cores "
          "the machine's other work leaves free)")


def _warm_up() -> None:
    """Import the heavy modules (MuJoCo, the tracer) on a worker before the clock starts."""
    import forcetrace.tracing.runner  # noqa: F401
    import forcetrace.sim  # noqa: F401
    import forcetrace.sweep.runone  # noqa: F401


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, help="checkout of an older commit to compare with")
    parser.add_argument("--pairs", type=int, default=3, help="alternations of each measurement")
    parser.add_argument("--runs", type=int, default=4, help="arms (seeds) per shape in the sweep")
    parser.add_argument("--skip-sweep", action="store_true", help="only the single trace")
    parser.add_argument("--skip-single", action="store_true", help="only the sweep throughput")
    parser.add_argument("--fsync-delay-ms", type=float, default=0.0,
                        help="with --baseline, also time both on a slow disk (needs strace)")
    args = parser.parse_args()
    print(f"load average at start: {' '.join(f'{v:.2f}' for v in os.getloadavg())} "
          f"({os.cpu_count()} cores)")
    if not args.skip_single:
        single_trace(args.baseline, args.pairs)
        if args.baseline and args.fsync_delay_ms > 0:
            slow_disk(args.baseline, args.pairs, args.fsync_delay_ms)
    if not args.skip_sweep:
        sweep_throughput(args.runs, args.pairs)
    print(f"load average at end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
