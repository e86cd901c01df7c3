"""Per-call cost of a trace's per-move Python paths, this tree against a baseline commit.

The paths: the force reading (TraceIO.read -> ForceMonitor.read -> SimForceSensor.read), the
record (TraceIO.record), the nominal kinematics (NominalKinematics.command / measure), the
controller's checks and conversions (check_limits, ArmGeometry.to_controller /
from_controller) and a whole move (SimArm.move: mostly MuJoCo). Each tree runs one trace
(square, paper profile, seed 0, from 0.264,0 towards +x: the benchmarks/sweep.py start) in its
own process with those functions wrapped by a timer (inclusive wall time; ~0.3 us per wrapped
call of overhead, nested wrappers count in their callers); the two trees alternate, --pairs
times. Prints per path the calls, the median us per call and the median share of the trace
loop's wall time for both trees, and the loop's wall time. The baseline's sources come from
`git archive REV src`. Both trees must record the same contour to the last bit (points, forces
and times hashed): the script says so, or exits 1.

    PYTHONPATH=src python benchmarks/hot_path.py [--baseline-rev 6548cb6] [--pairs 3]
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import io
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]

PATHS = [("forcetrace.tracing.io", "TraceIO", "read"),
         ("forcetrace.safety.monitor", "ForceMonitor", "read"),
         ("forcetrace.sim.sensor", "SimForceSensor", "read"),
         ("forcetrace.tracing.io", "TraceIO", "record"),
         ("forcetrace.tracing.paper", "NominalKinematics", "command"),
         ("forcetrace.tracing.paper", "NominalKinematics", "measure"),
         ("forcetrace.sim.controller", None, "check_limits"),
         ("forcetrace.arm.kinematics", "ArmGeometry", "to_controller"),
         ("forcetrace.arm.kinematics", "ArmGeometry", "from_controller"),
         ("forcetrace.sim.controller", "SimArm", "move")]
"""(module, class or None for a module-level name, attribute) of each timed path."""


def _timed(fn: Callable[..., Any], totals: list[float]) -> Callable[..., Any]:
    """fn, adding 1 to totals[0] and its wall time [s] to totals[1] on each call."""
    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            totals[0] += 1
            totals[1] += time.perf_counter() - start
    return wrapper


def child() -> None:
    """One timed trace of the tree on PYTHONPATH; prints one JSON line."""
    import importlib

    import numpy as np

    from forcetrace.shapes import load_shape
    from forcetrace.sim import Workstation
    from forcetrace.tracing.approach import Approach
    from forcetrace.tracing.runner import run_trace

    totals: dict[str, list[float]] = {}
    for module_name, class_name, name in PATHS:
        module = importlib.import_module(module_name)
        owner = getattr(module, class_name) if class_name else module
        key = f"{class_name}.{name}" if class_name else name
        totals[key] = [0, 0.0]
        setattr(owner, name, _timed(getattr(owner, name), totals[key]))
    shape = load_shape("square")
    with Workstation.from_profile("paper", shape=shape, seed=0) as ws:
        approach = Approach(start_xy_m=np.array([0.264, 0.0]), direction_xy=np.array([1.0, 0.0]))
        start = time.perf_counter()
        outcome = run_trace(ws.arm, ws.sensor, ws.clock, probe_radius_m=ws.probe_radius_m,
                            approach=approach, geometry=ws.nominal_geometry)
        loop_s = time.perf_counter() - start
    contour = outcome.result.contour
    digest = hashlib.sha256()
    for array in (contour.q_rad, contour.p_base_m, contour.f_base_n,
                  np.array([p.t_s for p in contour.points])):
        digest.update(np.ascontiguousarray(array).tobytes())
    print(json.dumps({"loop_s": loop_s, "points": len(contour), "sha": digest.hexdigest()[:16],
                      "paths": {key: [int(n), t] for key, (n, t) in totals.items()}}))


def run_tree(src: Path) -> dict[str, Any]:
    """The child's JSON line for the tree whose sources are in src."""
    done = subprocess.run([sys.executable, __file__, "--child"], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(src)}, check=True)
    result: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def baseline_src(rev: str, into: Path) -> Path:
    """The src directory of commit rev, extracted under into."""
    archive = subprocess.run(["git", "-C", str(REPO), "archive", rev, "src"], capture_output=True,
                             check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    return into / "src"


def report(runs: dict[str, list[dict[str, Any]]]) -> None:
    """Print the table of per-call medians and loop shares."""
    def median_us(tree: str, key: str) -> float:
        return statistics.median(1e6 * r["paths"][key][1] / max(r["paths"][key][0], 1)
                                 for r in runs[tree])

    def median_share(tree: str, key: str) -> float:
        return statistics.median(100 * r["paths"][key][1] / r["loop_s"] for r in runs[tree])

    for tree in ("baseline", "this"):
        loops = ", ".join(f"{r['loop_s']:.2f}" for r in runs[tree])
        print(f"{tree:8s} loop wall time [s]: {loops} (points {runs[tree][0]['points']})")
    print(f"{'path':28s} {'calls':>6s} {'base us':>8s} {'this us':>8s} {'ratio':>6s} "
          f"{'base %':>7s} {'this %':>7s}")
    for key, (calls, _) in runs["this"][0]["paths"].items():
        base, this = median_us("baseline", key), median_us("this", key)
        print(f"{key:28s} {calls:6d} {base:8.1f} {this:8.1f} {this / base:6.2f} "
              f"{median_share('baseline', key):7.2f} {median_share('this', key):7.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-rev", default="6548cb6", help="commit to compare against")
    parser.add_argument("--pairs", type=int, default=3, help="baseline/this runs, alternating")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child()
        return
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"baseline": baseline_src(args.baseline_rev, Path(tmp)), "this": REPO / "src"}
        runs: dict[str, list[dict[str, Any]]] = {"baseline": [], "this": []}
        for _ in range(args.pairs):
            for name, src in trees.items():
                runs[name].append(run_tree(src))
    report(runs)
    hashes = {r["sha"] for tree in runs.values() for r in tree}
    if len(hashes) != 1:
        print(f"the contours differ between the trees (hashes {sorted(hashes)})")
        sys.exit(1)
    print("both trees recorded the same contour (q, p, F and t of every point, bit for bit)")


if __name__ == "__main__":
    main()
