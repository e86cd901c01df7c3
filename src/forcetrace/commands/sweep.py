"""`forcetrace sweep`: many arms x parts x algorithms on a Dask cluster, one table row per run.

    forcetrace sweep --shape NAME|FILE [--shape ...] [--place DX,DY,DEG ... | --random-place N
                     [--place-seed S]] [--seeds A-B] [--profile P]
                     [--algorithm NAME|PATH.py:FACTORY|MODULE:FACTORY ...]
                     [--reference SHAPE] [--faults LIST] --out FILE.csv|FILE.parquet [--json]
                     [--workers N | --scheduler tcp://HOST:PORT] [--resume FILE]

Every combination of shape, placement, seed (arm) and algorithm is one run, a pure function of
its arguments: its row holds the figures `forcetrace trace --json` prints for the same ones.
--algorithm takes what `trace --algorithm` takes (a registered name or a plug-in, resolved and
built here before anything runs, and again from its text on the workers); one that uses a
calibration (``improved``, or a plug-in that uses the one it is given) has each arm calibrated
once on --reference, as `forcetrace calibrate` would, and reused. Runs go to an embedded Dask
LocalCluster of --workers processes (default: the cores), or with --scheduler to an existing
`dask scheduler` / `dask worker` cluster (shape files and PATH.py plug-ins must be readable at
the same path on the workers: a PATH.py plug-in's path is made absolute, and a sweep some
worker cannot read a file of is refused before it starts). The plan is bounded (at most
`forcetrace.sweep.plan.MAX_RUNS` runs) and --reference checked before anything runs. The
profile defaults to ``ideal``, as for every other command. A worker that dies costs a retry, a
run that raises is a row with its error; Ctrl-C, SIGTERM or SIGHUP keep the finished rows and
print the summary and how to resume (--resume FILE runs only what FILE lacks and adds it there;
a row cut while it was written is dropped and run again). On a terminal, stderr shows runs
done, failed, rate and time left. --json: one JSON summary on the last stdout line. Exit 0
when every run has a row and closed, 1 when some run failed or did not close (stderr says how
many and why) or the sweep was interrupted, 2 for bad input. Needs ``forcetrace[sweep]``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from forcetrace.commands.common import add_arm_option, output_file, positive_int
from forcetrace.errors import UsageError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `sweep` subcommand."""
    parser = subparsers.add_parser("sweep", help="trace many arms x parts x algorithms on a Dask "
                                   "cluster, one table row per run")
    parser.add_argument("--shape", action="append", required=True, metavar="NAME|FILE",
                        help="a named shape or an outline file (repeatable)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--place", action="append", metavar="DX,DY,DEG",
                       help="a placement on the table, as for trace (repeatable; default 0,0,0)")
    where.add_argument("--random-place", type=positive_int, metavar="N",
                       help="N random placements per shape (DX, DY within 20 mm, any angle)")
    parser.add_argument("--place-seed", type=_non_negative, default=0, metavar="S",
                        help="seed of --random-place (default 0)")
    parser.add_argument("--seeds", default="0", metavar="A-B",
                        help="which arms: seeds A to B inclusive, or one seed (default 0)")
    parser.add_argument("--profile", default="ideal", metavar="P",
                        help="simulated workstation profile, as for trace (default ideal)")
    parser.add_argument("--algorithm", action="append", metavar="SPEC",
                        help="as for trace: paper, improved, an installed plug-in, PATH.py:FACTORY "
                        "or MODULE:FACTORY (repeatable; default paper)")
    add_arm_option(parser)
    parser.add_argument("--reference", default="square", metavar="SHAPE",
                        help="the calibration artefact of the algorithms that use a calibration "
                        "(improved), traced once per arm (default square)")
    parser.add_argument("--faults", default=None, metavar="LIST",
                        help="inject faults in every run, as for trace: dropout,spike,stuck,lockup,"
                        "slip,serial-noise")
    parser.add_argument("--out", type=output_file(".csv", ".parquet"), metavar="FILE.csv|FILE.parquet",
                        help="the table of rows (required unless --resume names it)")
    parser.add_argument("--json", action="store_true", help="print one JSON summary on the last line")
    parser.add_argument("--workers", type=positive_int, default=None, metavar="N",
                        help="worker processes of the embedded cluster (default: the cores)")
    parser.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                        help="run on this existing Dask cluster instead")
    parser.add_argument("--resume", default=None, metavar="FILE",
                        help="continue the sweep in FILE: skip the runs it has, add the others")
    parser.set_defaults(run=run)


def _non_negative(text: str) -> int:
    from forcetrace.commands.common import non_negative_int

    return non_negative_int(text)


def run(args: argparse.Namespace) -> int:
    """Plan, run on the cluster, write rows as they finish, summarise."""
    from forcetrace.sweep import require_sweep_extra

    require_sweep_extra()
    from forcetrace.sweep.plan import SweepPlan, absolute_plugin, files_of, parse_seeds
    from forcetrace.sweep.table import TableWriter, drop_partial_row, read_rows, table_format

    out = _out_path(args)
    table_format(out)
    plan = SweepPlan.build(shapes=args.shape, seeds=parse_seeds(args.seeds), profile=_profile(args),
                           algorithms=[absolute_plugin(a) for a in args.algorithm or ["paper"]],
                           places=args.place or ["0,0,0"],
                           random_places=args.random_place or 0, place_seed=args.place_seed,
                           reference=args.reference, faults=_faults(args), arm=args.arm)
    if args.resume and (dropped := drop_partial_row(out)):
        print(f"forcetrace sweep: {out}: dropped its last row, cut while it was written "
              f"({dropped} bytes); that run runs again", file=sys.stderr)
    kept = read_rows(out) if args.resume else []
    have = {row["run"] for row in kept}
    todo = [spec for spec in plan.runs if spec.key not in have]
    logging.getLogger("distributed").setLevel(logging.ERROR)
    progress = _Progress(len(todo), enabled=sys.stderr.isatty())
    t0 = time.perf_counter()
    interrupted = False
    rows = list(kept)
    with _StopSignals() as signals:
        try:
            with _client(args) as client:
                from forcetrace.sweep.engine import check_workers_read, sweep

                check_workers_read(client, files_of(plan))  # before the table is touched
                with TableWriter(out, keep=kept) as writer:
                    rows = writer.rows
                    for row in sweep(client, todo):
                        writer.add(row)
                        progress.done(failed=row["exit"] != 0)
        except KeyboardInterrupt:
            interrupted = True
    progress.end()
    wall_s = time.perf_counter() - t0
    ran = len(rows) - len(kept)
    if interrupted:
        calibrated = any(spec.reference is not None for spec in plan.runs)
        print(f"forcetrace sweep: interrupted by {signals.name}; {ran} of {len(todo)} runs finished "
              f"and are in {out}; resume with: {_resume_command(args, out, calibrated=calibrated)}",
              file=sys.stderr)
    failed = _report(args, rows, plan_runs=len(plan.runs), ran=ran, wall_s=wall_s, out=out,
                     interrupted=interrupted)
    return 1 if interrupted or failed else 0


def _out_path(args: argparse.Namespace) -> str:
    """The table file: --out, or --resume's file; checked against inputs and existing files."""
    if args.resume:
        if args.out and Path(args.out).resolve() != Path(args.resume).resolve():
            raise UsageError(f"--resume {args.resume} continues that file; leave out --out or give "
                             "the same file")
        out = args.resume
        if not Path(out).is_file():
            raise UsageError(f"--resume {out!r}: no such file")
    elif args.out:
        out = args.out
        if Path(out).exists():
            raise UsageError(f"--out {out!r} exists; give --resume {out} to continue that sweep, "
                             "or another --out")
    else:
        raise UsageError("give --out FILE.csv|FILE.parquet (or --resume FILE)")
    inputs = [Path(s) for s in [*args.shape, args.reference] if Path(s).is_file()]
    if any(Path(out).resolve() == p.resolve() for p in inputs):
        raise UsageError(f"--out {out!r} is an input shape file; give another file")
    return out


def _profile(args: argparse.Namespace) -> str:
    from forcetrace.sim.profile import PROFILE_NAMES

    if args.profile not in PROFILE_NAMES:
        raise UsageError(f"--profile {args.profile!r}: valid: {', '.join(PROFILE_NAMES)}")
    return args.profile


def _faults(args: argparse.Namespace) -> tuple[str, ...]:
    if args.faults is None:
        return ()
    from forcetrace.sim.faults import parse_faults

    return parse_faults(args.faults)


def _client(args: argparse.Namespace):
    """The Dask client: --scheduler's cluster, or an embedded LocalCluster."""
    from forcetrace.sweep.engine import connected, embedded_cluster

    if args.scheduler:
        if args.workers:
            raise UsageError("--workers sizes the embedded cluster; with --scheduler the cluster "
                             "has its own workers")
        return connected(args.scheduler)
    return embedded_cluster(workers=args.workers or os.cpu_count() or 1)


def _resume_command(args: argparse.Namespace, out: str, *, calibrated: bool) -> str:
    """The command line that continues this sweep in `out` (with --reference if an algorithm
    uses a calibration)."""
    words = ["forcetrace", "sweep"]
    for shape in args.shape:
        words += ["--shape", shape]
    for place in args.place or []:
        words += ["--place", place]
    if args.random_place:
        words += ["--random-place", str(args.random_place), "--place-seed", str(args.place_seed)]
    words += ["--seeds", args.seeds, "--profile", args.profile]
    for algorithm in args.algorithm or ["paper"]:
        words += ["--algorithm", algorithm]
    if calibrated:
        words += ["--reference", args.reference]
    if args.faults:
        words += ["--faults", args.faults]
    words += ["--scheduler", args.scheduler] if args.scheduler else (
        ["--workers", str(args.workers)] if args.workers else [])
    words += ["--resume", out] + (["--json"] if args.json else [])
    return shlex.join(words)


def _report(args: argparse.Namespace, rows: list[dict[str, Any]], *, plan_runs: int, ran: int,
            wall_s: float, out: str, interrupted: bool) -> int:
    """Print the summary (one JSON line with --json, else a few lines) and, on stderr, how many
    runs failed and why; return how many failed."""
    from forcetrace.sweep.table import dumps_summary, failure_reasons, summary

    mine = [r for r in rows if r["run"]]
    by_shape = summary(mine)
    reasons = failure_reasons(mine)
    failed = sum(reasons.values())
    result: dict[str, Any] = {"runs": len(mine), "failed": failed,
              "wall_time_s": wall_s, "runs_per_s": ran / wall_s if wall_s > 0 else None,
              "ran": ran, "planned": plan_runs, "finished": not interrupted, "out": out,
              "failures": reasons, "by_shape": by_shape}
    if failed:
        why = "; ".join(f"{n} x {reason}" for reason, n in list(reasons.items())[:3])
        more = f"; and {len(reasons) - 3} other reasons" if len(reasons) > 3 else ""
        print(f"forcetrace sweep: {failed} of {len(mine)} runs failed or did not close: {why}{more}",
              file=sys.stderr)
    if args.json:
        sys.stdout.write(dumps_summary(result) + "\n")
        return failed
    print(f"{result['runs']} runs in {out} ({result['failed']} failed); ran {ran} in {wall_s:.1f} s")
    for shape, algorithms in by_shape.items():
        for algorithm, figures in algorithms.items():
            rms = figures["rms_error_mm"]
            text = (f"rms error median {rms['median']:.4f} mm, p95 {rms['p95']:.4f}, max {rms['max']:.4f}"
                    if rms else "no error figures")
            print(f"  {shape:12s} {algorithm:9s} {figures['runs']:4d} runs  {text}")
    return failed


class _StopSignals:
    """SIGINT, SIGTERM and SIGHUP end the sweep at once as Ctrl-C does (KeyboardInterrupt: the
    finished rows stay, the summary and the resume command are printed); ``name`` is the
    signal's."""

    def __init__(self) -> None:
        self.name = "SIGINT"
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> _StopSignals:
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            from forcetrace.terminal.interrupts import SIGNALS

            self._previous = {n: signal.signal(n, self._stop) for n in SIGNALS}
        return self

    def __exit__(self, *exc: object) -> None:
        import signal

        for number, handler in self._previous.items():
            signal.signal(number, handler)

    def _stop(self, number: int, frame: Any) -> None:
        import signal

        self.name = signal.Signals(number).name
        raise KeyboardInterrupt


class _Progress:
    """Runs done, failed, rate and time left on one stderr line (a terminal only)."""

    def __init__(self, total: int, *, enabled: bool) -> None:
        self.total, self.enabled = total, enabled
        self.count = self.failed = 0
        self.t0 = time.perf_counter()

    def done(self, *, failed: bool) -> None:
        self.count += 1
        self.failed += int(failed)
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.t0
        rate = self.count / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.count) / rate if rate > 0 else float("nan")
        eta = time.strftime("%H:%M:%S", time.gmtime(left)) if left == left else "?"
        sys.stderr.write(f"\rsweep: {self.count}/{self.total} runs done, {self.failed} failed, "
                         f"{rate:.2f} runs/s, about {eta} left ")
        sys.stderr.flush()

    def end(self) -> None:
        if self.enabled and self.count:
            sys.stderr.write("\n")
