"""Kinematics speed and the fixed/float error bound.

Prints poses/s for vectorised float IK, scalar float IK (a loop of single poses) and
fixed-point IK; the ratio of vectorised IK time to the time numpy needs for the
transcendental calls IK cannot avoid (3 x arctan2, hypot, sqrt) on arrays of the same size
and values, both timed in the same run, best of several repeats, interleaved; and the
fixed-point inverse read back through float forward, max error over a dense grid of the
tracing workspace (x 0.22-0.38 m, |y| <= 0.08 m, z 0.005-0.04 m).

    PYTHONPATH=src python benchmarks/kinematics.py [--n 100000] [--repeats 15]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from forcetrace import fixedpoint
from forcetrace.arm import kinematics

WORKSPACE_M = ((0.22, 0.38), (-0.08, 0.08), (0.005, 0.04))


def workspace_points(n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform random tip positions in the tracing workspace, shape (n, 3), in [m]."""
    return np.stack([rng.uniform(lo, hi, n) for lo, hi in WORKSPACE_M], axis=-1)


def unavoidable_arguments(p: np.ndarray) -> list[tuple]:
    """The arguments of the transcendental calls of `inverse` on p, as contiguous arrays."""
    g = kinematics.DEFAULT_GEOMETRY
    x, y, z = (np.ascontiguousarray(c) for c in p.T)
    k1, k2 = np.hypot(x, y) - g.l4, z - g.l1 + g.l5
    c3 = (k1 * k1 + k2 * k2 - g.l2**2 - g.l3**2) / (2 * g.l2 * g.l3)
    s3 = -np.sqrt(1 - c3 * c3)
    k3 = (g.l2 + g.l3 * c3) / (g.l3 * s3)
    return [
        (np.arctan2, y, x),
        (np.arctan2, s3, c3),
        (np.arctan2, k1 - k2 * k3, -k2 - k1 * k3),
        (np.hypot, x, y),
        (np.sqrt, 1 - c3 * c3),
    ]


def best_times(jobs: dict, repeats: int) -> dict:
    """Best wall time [s] of each job, the jobs interleaved repeat by repeat."""
    best = dict.fromkeys(jobs, np.inf)
    for _ in range(repeats):
        for name, job in jobs.items():
            start = time.perf_counter()
            job()
            best[name] = min(best[name], time.perf_counter() - start)
    return best


def fixed_float_bound_m(step_tenths: int = 4) -> tuple[float, int]:
    """Max |float_forward(fixed_inverse(p)) - p| [m] over a grid, and the number of points."""
    (x0, x1), (y0, y1), (z0, z1) = (
        (round(lo * 1e4), round(hi * 1e4)) for lo, hi in WORKSPACE_M
    )
    worst, count = 0.0, 0
    for z in range(z0, z1 + 1, 25):
        x, y = np.meshgrid(np.arange(x0, x1 + 1, step_tenths), np.arange(y0, y1 + 1, step_tenths))
        p = np.stack([x, y, np.full_like(x, z)], axis=-1)
        q = fixedpoint.inverse(p)
        error = np.linalg.norm(kinematics.forward(q / fixedpoint.SCALE) - p * 1e-4, axis=-1)
        worst, count = max(worst, float(error.max())), count + error.size
    return worst, count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000, help="poses per vectorised call")
    parser.add_argument("--scalar-n", type=int, default=2_000, help="poses in the scalar loop")
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    p = workspace_points(args.n, np.random.default_rng(args.seed))
    p_tenths = np.rint(p * 1e4).astype(np.int64)
    singles = list(p[: args.scalar_n])
    calls = unavoidable_arguments(p)

    def transcendentals():
        for f, *xs in calls:
            f(*xs)

    def scalar_loop():
        for point in singles:
            kinematics.inverse(point)

    t = best_times(
        {"float": lambda: kinematics.inverse(p), "transcendentals": transcendentals}, args.repeats
    )
    t["fixed"] = best_times({"fixed": lambda: fixedpoint.inverse(p_tenths)}, args.repeats)["fixed"]
    t_scalar = best_times({"scalar": scalar_loop}, max(3, args.repeats // 5))["scalar"]
    print(f"poses per vectorised call: {args.n}, best of {args.repeats} repeats")
    print(f"vectorised float IK:  {args.n / t['float']:12,.0f} poses/s  ({t['float'] * 1e3:.2f} ms)")
    print(f"scalar float IK:      {args.scalar_n / t_scalar:12,.0f} poses/s  (loop of single poses)")
    print(f"fixed-point IK:       {args.n / t['fixed']:12,.0f} poses/s  ({t['fixed'] * 1e3:.2f} ms)")
    print(
        f"numpy 3 x arctan2 + hypot + sqrt on the same arrays: {t['transcendentals'] * 1e3:.2f} ms;"
        f" IK / transcendentals = {t['float'] / t['transcendentals']:.2f}x (goal <= 2x, at most 4x)"
    )
    worst, count = fixed_float_bound_m()
    print(
        f"fixed inverse -> float forward: max error {worst * 1e3:.4f} mm over {count:,} grid points"
        f" 0.4 mm apart in x, y and 2.5 mm in z (bound 0.2 mm, goal 0.1 mm)"
    )


if __name__ == "__main__":
    main()
