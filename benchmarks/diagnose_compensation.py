#!/usr/bin/env python3
"""Where the improved algorithm's error comes from: each point against the simulator's truth.

    python benchmarks/diagnose_compensation.py [--profile paper] [--seed 4] [--reference square]
                                               [--shape hidden-31000] [--json out/diagnose.json]

Calibrates on the reference, then traces the shape with the improved algorithm; at the moment
each point is recorded the simulator's true ball centre t, the true rigid-arm tip r (the motor
angles through the true geometry) and the true compliance matrix are read (a diagnostic may read
the truth; the algorithm never does). With p the recorded (calibrated rigid-arm) point and c the
compensated one, the error c - t splits into

    kinematic   p - r          (calibration and encoder quantisation)
    compliance  (r - t) - (p - c)   (true deflection less the model's C F, sign: + = model short)

each projected on the contact normal n = F / |F| (+ = into the object, as the metrics' sign is
- inside). Prints mean (bias) and standard deviation (scatter) of each part in mm, and the
model's and the truth's compliance along n.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from compare import _shape  # noqa: E402


def trace_with_truth(profile: str, seed: int, spec: str, calibration, improved=None, compliance=None) -> dict:
    """Trace `spec` with the improved algorithm, reading the truth at each recorded point."""
    from forcetrace.arm.kinematics import forward
    from forcetrace.improved.parameters import IMPROVED_CONFIG
    from forcetrace.improved.run import run_improved
    from forcetrace.sim import Workstation
    from forcetrace.sim.compliance import tip_compliance_m_per_n
    from forcetrace.tracing.runner import search_start

    shape = _shape(spec)
    truth: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    with Workstation.from_profile(profile, shape=shape, seed=seed) as ws:
        def on_point(point) -> None:
            rigid = forward(ws.plant.motor_rad(), ws.true_geometry)
            c_true = tip_compliance_m_per_n(ws.plant, ws.profile)[:2, :2]
            truth.append((ws.tip_true_base_m(), rigid, c_true))

        search = search_start(ws.arm, ws.sensor, ws.clock, table_origin_m=ws.table_origin_m,
                              probe_radius_m=ws.probe_radius_m, geometry=ws.nominal_geometry)
        if search.approach is None:
            raise RuntimeError(f"{spec}: {search.message}")
        outcome = run_improved(ws.arm, ws.sensor, ws.clock,
                               probe_radius_m=ws.probe_radius_m, approach=search.approach,
                               geometry=ws.nominal_geometry, calibration=calibration, compliance=compliance,
                               improved=improved or IMPROVED_CONFIG, on_point=on_point)
    return {"outcome": outcome, "truth": truth}


def split_errors(outcome, truth) -> dict:
    """Bias and scatter [mm] of the error parts along the contact normal (see module doc)."""
    result = outcome.result
    p = result.as_recorded.p_base_m[:, :2]
    c = result.contour.p_base_m[:, :2]
    f = result.contour.f_base_n[:, :2]
    t = np.array([x[0][:2] for x in truth])
    r = np.array([x[1][:2] for x in truth])
    c_true = np.array([x[2] for x in truth])
    n = f / np.linalg.norm(f, axis=1, keepdims=True)

    def along(v: np.ndarray) -> np.ndarray:
        return np.einsum("ij,ij->i", v, n) * 1e3

    parts = {"total c-t": along(c - t), "kinematic p-r": along(p - r),
             "compliance (r-t)-(p-c)": along((r - t) - (p - c))}
    c_model_n = np.einsum("ij,ij->i", p - c, n) / np.linalg.norm(f, axis=1) * 1e3
    c_true_n = np.einsum("ni,nij,nj->n", n, c_true, n) * 1e3
    true_defl_n = along(r - t) / np.linalg.norm(f, axis=1)
    out = {name: {"mean_mm": float(v.mean()), "std_mm": float(v.std()),
                  "rms_mm": float(np.sqrt(np.mean(v**2)))} for name, v in parts.items()}
    out["c_along_n_mm_per_n"] = {"model": float(c_model_n.mean()),
                                 "truth_static": float(c_true_n.mean()),
                                 "truth_secant": float(true_defl_n.mean())}
    out["force_n"] = {"mean": float(np.linalg.norm(f, axis=1).mean())}
    return out


def main(argv: list[str] | None = None) -> int:
    from compare import calibrate

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--profile", default="paper")
    parser.add_argument("--seed", type=int, default=4)
    parser.add_argument("--reference", default="square")
    parser.add_argument("--shape", default="hidden-31000")
    parser.add_argument("--no-calibration", action="store_true")
    parser.add_argument("--json", default="out/diagnose.json")
    args = parser.parse_args(argv)
    geometry = compliance = None
    if not args.no_calibration:
        fit, _ = calibrate(args.profile, args.seed, args.reference)
        geometry, compliance = fit.gear_trains, fit.compliance
        print(f"calibration: {json.dumps(fit.parameters(), default=float)}")
    run = trace_with_truth(args.profile, args.seed, args.shape, geometry, compliance=compliance)
    m = run["outcome"].metrics
    print(f"{args.shape} seed {args.seed}: rms {m['rms_error_mm']:.3f} max {m['max_error_mm']:.3f} mm, "
          f"time {m['sim_time_s']:.0f} s, compliance {m['compliance']}")
    report = split_errors(run["outcome"], run["truth"])
    for name, v in report.items():
        print(f"  {name}: {v}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"metrics": m, "split": report}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
