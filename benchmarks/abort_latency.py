"""How long a Ctrl-C takes to stop a trace: wall time from SIGINT to the process's exit, and
how long the trace goes between two looks at the abort flag.

Run: PYTHONPATH=src python benchmarks/abort_latency.py [--runs 5] [--points 40] [--profile paper]
         [--src DIR] [--no-polls]

(--src: the forcetrace source tree the timed traces run from, default this checkout's src;
point it at another checkout's src to compare two versions side by side.)

Signals: each run starts ``forcetrace trace --shape square --profile PROFILE --seed 0 --json --progress``
on a fresh library, waits for the POINTS-th progress line, waits a further random 0-50 ms (a
seeded numpy Generator: the signal lands anywhere inside a point, not just after a record), sends
SIGINT, and times until the JSON line is printed and until the process exits. It prints each
run's figures (the points the trace kept, its exit code and ``stopped_safely``) and the medians.

Polls: one uninterrupted trace of the same command in this process, with the abort poll
(`forcetrace.terminal.interrupts.Interrupts.should_abort`) timed. A signal waits for the next poll before
the stop begins, so the gaps between polls bound the tracer's share of the latency: it prints
their count, median, 99th percentile and largest, and the mean wait of a signal arriving at a
uniformly random moment (sum of gap^2 / (2 x sum of gaps)). The rest of the latency (back off
and lift, scoring, storing, closing MuJoCo, exiting) is the same for any stop.
Wall times depend on the machine and its load: compare figures taken side by side.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SRC = Path(__file__).resolve().parents[1] / "src"


def one_run(*, src: Path, profile: str, points: int, delay_s: float) -> dict:
    """One trace interrupted after `points` progress lines and `delay_s` [s]; its timings."""
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "PYTHONPATH": str(src)}
        process = subprocess.Popen(
            [sys.executable, "-m", "forcetrace.cli", "trace", "--shape", "square", "--profile",
             profile, "--seed", "0", "--json", "--progress", "--quiet", "--db",
             str(Path(tmp) / "lib.db")],
            env=env, text=True, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        assert process.stdout is not None
        for _ in range(points):
            process.stdout.readline()
        time.sleep(delay_s)
        sent = time.perf_counter()
        process.send_signal(signal.SIGINT)
        last = ""
        for line in process.stdout:
            if not line.startswith('{"progress"'):
                last, printed = line, time.perf_counter()
        process.wait()
        exited = time.perf_counter()
    summary = json.loads(last)
    return {"to_json_s": printed - sent, "to_exit_s": exited - sent, "code": process.returncode,
            "points": summary["points"], "status": summary["status"],
            "stopped_safely": summary["stopped_safely"]}


def poll_gaps(*, profile: str) -> np.ndarray:
    """Wall time between successive abort polls of one whole trace (search included) [s]."""
    import contextlib
    import io

    from forcetrace import cli
    from forcetrace.terminal.interrupts import Interrupts

    polls: list[float] = []
    original = Interrupts.should_abort

    def timed(self: Interrupts) -> bool:
        polls.append(time.perf_counter())
        return original(self)

    Interrupts.should_abort = timed  # type: ignore[method-assign]
    try:
        with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(io.StringIO()):
            cli.main(["trace", "--shape", "square", "--profile", profile, "--seed", "0",
                      "--json", "--quiet", "--db", str(Path(tmp) / "lib.db")])
    finally:
        Interrupts.should_abort = original  # type: ignore[method-assign]
    return np.diff(np.array(polls))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--points", type=int, default=40, help="progress lines before the signal")
    parser.add_argument("--profile", default="paper")
    parser.add_argument("--src", type=Path, default=SRC, help="source tree to time (default: this one)")
    parser.add_argument("--no-polls", action="store_true", help="skip the in-process poll timing")
    args = parser.parse_args()
    if not args.no_polls:
        gaps = poll_gaps(profile=args.profile)
        print(f"polls: {len(gaps) + 1}, gap median {1e3 * np.median(gaps):.2f} ms, p99 "
              f"{1e3 * np.percentile(gaps, 99):.1f} ms, largest {1e3 * gaps.max():.1f} ms; mean wait "
              f"of a random signal {1e3 * (gaps ** 2).sum() / (2 * gaps.sum()):.1f} ms", flush=True)
    rng = np.random.default_rng(0)
    runs = []
    for i in range(args.runs):
        run = one_run(src=args.src, profile=args.profile, points=args.points, delay_s=float(rng.uniform(0, 0.05)))
        runs.append(run)
        print(f"run {i + 1}: SIGINT -> JSON line {run['to_json_s']:.3f} s, -> exit "
              f"{run['to_exit_s']:.3f} s; exit {run['code']}, {run['status']}, "
              f"{run['points']} points, stopped_safely {run['stopped_safely']}", flush=True)
    if not runs:
        return
    print(f"median over {len(runs)} runs: SIGINT -> JSON line "
          f"{statistics.median(r['to_json_s'] for r in runs):.3f} s, -> exit "
          f"{statistics.median(r['to_exit_s'] for r in runs):.3f} s")


if __name__ == "__main__":
    main()
