"""Cost of one `check_set_point` call on the set points of a real trace, old against new.

Runs one trace (square, paper profile, seed 0, the approach of benchmarks/sweep.py) with the
guard's check wrapped to record every (envelope, q, q_prev, geometry) it is given, then times
this tree's `check_set_point` and the one of a baseline commit (its envelope module loaded from
`git show REV:src/forcetrace/safety/envelope.py`) on those calls, interleaved, best of
--repeats; prints us per call for both and the ratio new/old. Both must agree on every call
(same refusals, same messages): the script says so, or exits 1.

    PYTHONPATH=src python benchmarks/envelope.py [--baseline-rev a24c2df] [--repeats 7]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

import forcetrace.safety.guard as guard
from forcetrace import cli
from forcetrace.errors import SafetyViolation

ENVELOPE_PATH = "src/forcetrace/safety/envelope.py"
TRACE_ARGS = ["trace", "--shape", "square", "--profile", "paper", "--seed", "0",
              "--start", "0.264,0", "--toward", "1,0", "--json"]

Call = tuple[Any, Any, Any, Any]
"""One recorded call: envelope, q (5,) [rad], q_prev (5,) [rad] or None, geometry."""


def record_calls() -> list[Call]:
    """The check_set_point calls of one trace, in order (the trace's output is discarded)."""
    calls: list[Call] = []
    real = guard.check_set_point

    def recording(envelope: Any, q: np.ndarray, q_prev: np.ndarray | None, *, geometry: Any) -> None:
        calls.append((envelope, q.copy(), None if q_prev is None else q_prev.copy(), geometry))
        real(envelope, q, q_prev, geometry=geometry)

    setattr(guard, "check_set_point", recording)  # what GuardedArm.move calls
    try:
        with tempfile.TemporaryDirectory() as tmp, open(os.devnull, "w") as null:
            stdout, sys.stdout = sys.stdout, null
            try:
                cli.main([*TRACE_ARGS, "--db", str(Path(tmp) / "lib.db")])
            finally:
                sys.stdout = stdout
    finally:
        setattr(guard, "check_set_point", real)
    return calls


def baseline_module(rev: str) -> ModuleType:
    """The envelope module as it was at git revision `rev` (imported under another name)."""
    root = Path(__file__).resolve().parents[1]
    source = subprocess.run(["git", "show", f"{rev}:{ENVELOPE_PATH}"], cwd=root, check=True,
                            capture_output=True, text=True).stdout
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as file:
        file.write(source)
    spec = importlib.util.spec_from_file_location("envelope_baseline", file.name)
    if spec is None or spec.loader is None:
        raise SystemExit(f"cannot load the envelope of {rev}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look themselves up there
    spec.loader.exec_module(module)
    os.unlink(file.name)
    return module


def outcome(check: Callable[..., None], call: Call) -> str | None:
    """The refusal's message of one call (None if accepted)."""
    envelope, q, q_prev, geometry = call
    try:
        check(envelope, q, q_prev, geometry=geometry)
    except SafetyViolation as error:
        return f"{error} {error.args}"
    return None


def time_per_call_us(check: Callable[..., None], calls: list[Call]) -> float:
    """Mean wall time of one call over all `calls` [us]."""
    start = time.perf_counter()
    for envelope, q, q_prev, geometry in calls:
        try:
            check(envelope, q, q_prev, geometry=geometry)
        except SafetyViolation:
            pass
    return 1e6 * (time.perf_counter() - start) / len(calls)


def main() -> int:
    """Record, check agreement, time; print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-rev", default="a24c2df",
                        help="git revision of the old envelope (default: a24c2df)")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    from forcetrace.safety import envelope

    old, new = baseline_module(args.baseline_rev).check_set_point, envelope.check_set_point
    calls = record_calls()
    differ = sum(outcome(old, call) != outcome(new, call) for call in calls)
    refused = sum(outcome(new, call) is not None for call in calls)
    old_us, new_us = [], []
    for _ in range(args.repeats):
        old_us.append(time_per_call_us(old, calls))
        new_us.append(time_per_call_us(new, calls))
    print(f"{len(calls)} calls of one square trace ({refused} refused), outcomes differ: {differ}")
    print(f"old ({args.baseline_rev}): {min(old_us):.1f} us/call, new: {min(new_us):.1f} us/call, "
          f"new/old {min(new_us) / min(old_us):.3f} (best of {args.repeats})")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
