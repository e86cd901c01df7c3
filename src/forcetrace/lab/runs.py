"""Tracing a lab part with a student's code: `lab run` (saved in DIR/runs) and the grader.

`trace_part` opens the workstation for the part (the simulator, or ``--robot/--sensor``
serial devices through the same constructor `forcetrace trace` uses), runs the algorithm in
the one loop behind the safety envelope (`forcetrace.tracing.pipeline.run`), checks the arm ended parked,
optionally retraces the contour to time it, and measures the contour against the part's drawing
afterwards (`forcetrace.evaluation.metrics`: the truth only measures).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from forcetrace.lab.lab_parts import LabPart, report_part
from forcetrace.tracing.approach import Approach
from forcetrace.tracing.strategies import Algorithm
from forcetrace.units import newtons_to_ozf


def trace_part(part: LabPart, algorithm: Algorithm, *, robot: str | None = None, sensor: str | None = None,
               retrace: bool = False) -> dict[str, Any]:
    """Trace `part` with `algorithm`; the run's figures, the truth figures and the points.

    Returns:
        JSON-ready: closed, status, message, stopped_safely, parked, points, moves,
        max_force_oz, reading_band_fraction, sim_time_s, retrace_time_s (None without
        `retrace`), the truth figures (`forcetrace.evaluation.metrics.TRUTH_FIELDS`), the analysis
        figures (`forcetrace.lab.analysis.figures`) and "p_xy_m", "f_oz" per point.
    """
    from forcetrace.arms import default_arm
    from forcetrace.channel import MotionChannel
    from forcetrace.commands.common import open_workstation
    from forcetrace.evaluation.metrics import Truth, truth_metrics
    from forcetrace.lab.analysis import figures
    from forcetrace.tracing.pipeline import run

    devices = argparse.Namespace(robot=robot or "sim", sensor=sensor, arm=default_arm())
    with open_workstation(devices, part.shape, profile=part.profile, seed=part.seed, probe=part.probe) as ws:
        approach = Approach(start_xy_m=np.array(part.start_xy_m), direction_xy=np.array(part.toward_xy))
        outcome = run(ws, algorithm, approach)
        safe_z = float(algorithm.config.safe_p_base_m[2])
        parked = MotionChannel.of(ws).is_parked(lift_z_m=safe_z)
        contour = outcome.result.contour
        retrace_s = _retrace_time(ws, contour, algorithm) if retrace and len(contour) else None
        truth = Truth.of_shape(part.shape, ws.table_origin_m)
        probe_radius_m = ws.probe_radius_m
    summary = {key: outcome.metrics[key] for key in ("closed", "status", "message", "stopped_safely", "points",
                                                     "moves", "max_force_oz", "reading_band_fraction",
                                                     "sim_time_s")}
    summary.update(part=part.name, probe=part.probe, parked=bool(parked), retrace_time_s=retrace_s)
    summary.update(truth_metrics(contour, truth, probe_radius_m=probe_radius_m, moves=outcome.result.moves))
    forces_oz = newtons_to_ozf(np.hypot(contour.f_base_n[:, 0], contour.f_base_n[:, 1])) if len(contour) else np.zeros(0)
    summary.update(figures(contour.p_base_m[:, :2], forces_oz, truth.outline_base,
                           probe_radius_m=probe_radius_m, retrace_time_s=retrace_s,
                           trace_time_s=outcome.result.sim_time_s))
    summary["p_xy_m"] = [[float(v) for v in p[:2]] for p in contour.p_base_m]
    summary["f_oz"] = [float(v) for v in forces_oz]
    return summary


def _retrace_time(ws: Any, contour: Any, algorithm: Algorithm) -> float | None:
    """Replay the stored joint angles (`forcetrace retrace`'s replay); its time [s], or None
    if it did not complete."""
    from forcetrace.commands.retrace import replay_stored
    from forcetrace.safety.guard import GuardedWorkstation

    summary = replay_stored(GuardedWorkstation(ws), contour, safe_p_base_m=algorithm.config.safe_p_base_m)
    return float(summary["sim_time_s"]) if summary["completed"] else None


def run_file(workspace: Path, part: str, probe: str) -> Path:
    """Where `lab run` saves a run: DIR/runs/PART-PROBE.json."""
    return workspace / "runs" / f"{Path(part).stem}-{probe}.json"


def trace_and_save(workspace: Path, *, part: str, probe: str, params: list[str]) -> dict[str, Any]:
    """`lab run`: trace a part with the workspace's tracer (and its kinematics once they pass the
    kinematics checks, else the nominal ones), retrace it, save the run; returns its summary
    without the points (or, if the student's code raised, a failed summary and nothing saved).

    Raises:
        UsageError: not a workspace, a bad part or parameter, or the tracer does not import.
    """
    from forcetrace.errors import UsageError
    from forcetrace.lab.checks_tracer import student_kinematics_ready
    from forcetrace.lab.sandbox import Context, StudentCodeError, last_line, load_student_module
    from forcetrace.lab.student_api import parse_params, student_algorithm

    if not (workspace / "tracer.py").is_file():
        raise UsageError(f"{workspace}: no tracer.py; give a workspace made by `forcetrace lab new`")
    lab_part = report_part(part).with_probe(probe)
    try:
        tracer = load_student_module(workspace / "tracer.py", "tracer")
    except StudentCodeError as error:
        raise UsageError(str(error)) from None
    context = Context(workspace, {})
    kinematics = context.student("kinematics") if student_kinematics_ready(context) else None
    algorithm = student_algorithm(tracer, parse_params(params, getattr(tracer, "PARAMS", {})),
                                  kinematics_module=kinematics)
    try:
        summary = trace_part(lab_part, algorithm, retrace=True)
    except Exception as error:  # the student's code raised: the loop parked the arm; nothing saved
        return {"part": lab_part.name, "probe": probe, "closed": False, "status": "failed",
                "message": f"your code raised {last_line(error)}; the arm was backed off and lifted", "saved": None}
    summary["kinematics"] = "yours" if kinematics is not None else "the nominal ones (yours do not pass yet)"
    out = run_file(workspace, part, probe)
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(summary, allow_nan=False) + "\n", encoding="utf-8")
    figures = {"peak_force_oz": summary["max_force_oz"], "readings_in_band": summary["reading_band_fraction"]}
    return {k: v for k, v in summary.items() if k not in ("p_xy_m", "f_oz")} | figures | {"saved": str(out)}
