"""One improved TRACE end to end, with the baseline's run figures (`forcetrace.runner`).

Accuracy is added afterwards by `forcetrace.evaluation.score_outcome`: there the main figures
(``rms_error_mm`` ...) are those of the COMPENSATED probe-centre points, ``raw_*`` those of the
uncompensated (calibrated rigid-arm) points, ``outline_*`` the object outline (compensated path
offset inwards by the probe radius) against the true outline. Only `calibrate_on` reads a true
outline here (calibration on a known artefact), through `forcetrace.evaluation`.
"""

from __future__ import annotations

import time
from dataclasses import replace
from functools import partial
from typing import Any

import numpy as np

from forcetrace.improved.compensation import Compliance
from forcetrace.improved.config import IMPROVED_CONFIG, ImprovedConfig
from forcetrace.improved.tracer import ImprovedResult, trace_improved
from forcetrace.kinematics import DEFAULT_GEOMETRY, ArmGeometry
from forcetrace.runner import Approach, TraceOutcome, guard_arm, run_figures
from forcetrace.trace import PAPER_CONFIG, TraceConfig
from forcetrace.units import ozf_to_newtons


def improved_metrics(result: ImprovedResult, *, config: TraceConfig, wall_time_s: float) -> dict[str, Any]:
    """The runner's run figures, plus whether the points were compensated, probes, compliance."""
    m = run_figures(result, config=config, wall_time_s=wall_time_s)
    m.update(compensated=result.compensated is not None, probes=result.events["probe"],
             compliance=result.compliance.as_dict() if result.compliance else None)
    return m


def run_improved(arm, sensor, clock, *, probe_radius_m: float, approach: Approach,
                 config: TraceConfig = PAPER_CONFIG, geometry: ArmGeometry = DEFAULT_GEOMETRY,
                 calibration: ArmGeometry | None = None, compliance: Compliance | None = None,
                 improved: ImprovedConfig = IMPROVED_CONFIG, on_point=None, on_event=None,
                 should_abort=None) -> TraceOutcome:
    """Trace with the improved algorithm (the signature of `runner.run_trace`, plus
    ``calibration``, ``compliance`` (a calibrated tip compliance, see `trace_improved`) and
    ``improved``); the arm goes through the same safety envelope."""
    arm = guard_arm(arm, probe_radius_m=probe_radius_m, geometry=geometry)
    t0 = time.perf_counter()
    result = trace_improved(arm, sensor, clock, start_xy_m=approach.start_xy_m,
                            approach_dir_xy=approach.direction_xy, config=config, geometry=geometry,
                            improved=improved, calibration=calibration, compliance=compliance,
                            on_point=on_point,
                            on_event=on_event, should_abort=should_abort)
    wall = time.perf_counter() - t0
    return TraceOutcome(result=result, metrics=improved_metrics(result, config=config, wall_time_s=wall),
                        wall_time_s=wall)


def improved_runner(calibration: ArmGeometry | None, improved: ImprovedConfig = IMPROVED_CONFIG,
                    compliance: Compliance | None = None):
    """`run_improved` with the calibration bound: a drop-in for `runner.run_trace`."""
    return partial(run_improved, calibration=calibration, compliance=compliance, improved=improved)


def arm_key(profile: str, seed: int) -> str:
    """The part library's key of a simulated arm: profile and seed fix its parametric errors."""
    return f"sim:{profile}:{seed}"


CALIBRATION_FORCES_OZ = (8.0, 13.0)
"""Desired forces of the reference traces [oz]: two levels, so the deflection changes between
them while the kinematics does not and the fit separates compliance from radial scale."""


def calibrate_on(ws, shape, *, approach: Approach | None = None, config: TraceConfig = PAPER_CONFIG,
                 improved: ImprovedConfig = IMPROVED_CONFIG,
                 forces_oz: tuple[float, ...] = CALIBRATION_FORCES_OZ, on_point=None, on_event=None,
                 should_abort=None):
    """Trace the reference `shape` (known outline, known table position) at each desired force
    and fit the geometry and the tip compliance together (`calibrate_with_compliance`).

    The start is the operator's `approach` or, if None, the table search's: even here the known
    outline only measures (the fit, and the reference trace's scores), it does not steer.

    Args:
        ws: An open workstation (``arm``, ``sensor``, ``clock``, ``table_origin_m``,
            ``probe_radius_m``, ``nominal_geometry``).
        shape: The reference artefact on the table (placed; outline in the table frame).
        approach: Where the reference traces start, or None to search the table.
        forces_oz: Desired contact force of each reference trace [oz]; one level gives the
            geometry-only fit (`calibrate`) with the probe-measured compliance.
        should_abort: Polled by each reference trace; True ends it (aborted, parked).

    Returns:
        (Calibration, TraceOutcome of the first reference trace).

    Raises:
        CalibrationError: a reference trace did not close or gave too few points.
    """
    from forcetrace.evaluation import Truth, score_outcome
    from forcetrace.improved.calibration import CalibrationError, calibrate, calibrate_with_compliance
    from forcetrace.runner import search_start

    from forcetrace.runner import check_tall_enough

    check_tall_enough(shape.height_m, ws.probe_radius_m, config=config)
    if approach is None:
        search = search_start(ws.arm, ws.sensor, ws.clock, table_origin_m=ws.table_origin_m,
                              probe_radius_m=ws.probe_radius_m, config=config,
                              geometry=ws.nominal_geometry)
        if search.approach is None:
            raise CalibrationError(f"the reference {shape.name} was not found: {search.message}")
        approach = search.approach
    truth = Truth.of_shape(shape, ws.table_origin_m)
    outcomes = []
    for force_oz in forces_oz:
        level = replace(improved, f_desired_n=float(ozf_to_newtons(force_oz)))
        outcome = run_improved(ws.arm, ws.sensor, ws.clock, probe_radius_m=ws.probe_radius_m,
                               approach=approach, config=config, geometry=ws.nominal_geometry,
                               improved=level, on_point=on_point, on_event=on_event,
                               should_abort=should_abort)
        score_outcome(outcome, truth, probe_radius_m=ws.probe_radius_m)
        if not outcome.metrics["closed"] or outcome.result.compliance is None:
            raise CalibrationError(f"the reference trace of {shape.name} at {force_oz:g} oz did not "
                                   f"close: {outcome.result.message}")
        outcomes.append(outcome)
    first = outcomes[0].result
    q = np.vstack([o.result.contour.q_rad for o in outcomes])
    kwargs = dict(outline_base=truth.outline_base, probe_radius_m=ws.probe_radius_m,
                  nominal=ws.nominal_geometry)
    if len(outcomes) == 1:
        deflection = first.contour.p_base_m[:, :2] - first.compensated.p_base_m[:, :2]
        fit = calibrate(q, deflection, **kwargs)
    else:
        f = np.vstack([o.result.contour.f_base_n[:, :2] for o in outcomes])
        fit = calibrate_with_compliance(q, f, prior=first.compliance, **kwargs)
    fit.extra.update(reference_shape=shape.name, forces_oz=list(forces_oz),
                     probe_compliance=first.compliance.as_dict(),
                     reference_sim_time_s=float(sum(o.result.sim_time_s for o in outcomes)))
    return fit, outcomes[0]


def arm_key_for(robot: str, profile: str, seed: int) -> str:
    """The arm's key in the part library: f"sim:{profile}:{seed}" for the simulator (profile and
    seed fix its parametric errors), else the robot port ("serial:/dev/ttyUSB0")."""
    return arm_key(profile, seed) if robot == "sim" else robot


def library_runner(library, *, key: str, nominal: ArmGeometry,
                   improved: ImprovedConfig = IMPROVED_CONFIG):
    """`run_improved` with the newest calibration stored for arm `key`, and what it used.

    Returns:
        (runner, {"calibration_id": id or None}); without a stored calibration the nominal
        geometry is used.
    """
    from forcetrace.improved.calibration import compliance_from_parameters, geometry_from_parameters

    stored = library.latest_calibration(key)
    if stored is None:
        return improved_runner(None, improved), {"calibration_id": None}
    geometry = geometry_from_parameters(stored["parameters"], nominal)
    compliance = compliance_from_parameters(stored["parameters"])
    return improved_runner(geometry, improved, compliance), {"calibration_id": stored["id"]}
