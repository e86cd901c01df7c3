"""One improved TRACE end to end, measured like the baseline (`forcetrace.runner`).

The accuracy figures (``rms_error_mm`` ...) are those of the COMPENSATED probe-centre points
against the true probe-centre path, by the same metric code as the baseline; ``raw_*`` are the
uncompensated (calibrated rigid-arm) points, ``outline_*`` the object outline (compensated path
offset inwards by the probe radius) against the true outline.
"""

from __future__ import annotations

import time
from dataclasses import replace
from functools import partial

import numpy as np
from shapely.geometry import Polygon

from forcetrace.errors import ForcetraceError
from forcetrace.improved.compensation import Compliance, object_outline, outline_errors_m
from forcetrace.improved.config import IMPROVED_CONFIG, ImprovedConfig
from forcetrace.improved.tracer import ImprovedResult, trace_improved
from forcetrace.kinematics import DEFAULT_GEOMETRY, ArmGeometry
from forcetrace.runner import Approach, TraceOutcome, guard_arm, measure
from forcetrace.trace import PAPER_CONFIG, TraceConfig
from forcetrace.units import ozf_to_newtons


def improved_metrics(result: ImprovedResult, *, outline_base: Polygon, probe_radius_m: float,
                     config: TraceConfig, wall_time_s: float) -> dict:
    """The runner's metrics of the compensated points, plus raw and outline figures [mm]."""
    raw = measure(result, outline_base=outline_base, probe_radius_m=probe_radius_m, config=config,
                  wall_time_s=wall_time_s)
    if result.compensated is None:
        return {**raw, "compensated": False}
    result.contour, kept = result.compensated, result.contour
    try:
        m = measure(result, outline_base=outline_base, probe_radius_m=probe_radius_m, config=config,
                    wall_time_s=wall_time_s)
    finally:
        result.contour = kept
    m.update(compensated=True, raw_rms_error_mm=raw["rms_error_mm"], raw_max_error_mm=raw["max_error_mm"],
             probes=result.events["probe"], **_outline_figures(result, outline_base, probe_radius_m))
    m["compliance"] = result.compliance.as_dict() if result.compliance else None
    return m


def _outline_figures(result: ImprovedResult, outline_base: Polygon, probe_radius_m: float) -> dict:
    xy = result.compensated.p_base_m[:, :2]
    try:
        errors = outline_errors_m(object_outline(xy, probe_radius_m), outline_base) if len(xy) >= 3 else None
    except ForcetraceError:
        errors = None
    if errors is None:
        return {"outline_rms_error_mm": float("nan"), "outline_max_error_mm": float("nan")}
    return {"outline_rms_error_mm": float(np.sqrt(np.mean(errors**2)) * 1e3),
            "outline_max_error_mm": float(np.max(errors) * 1e3)}


def run_improved(arm, sensor, clock, *, outline_base: Polygon, probe_radius_m: float,
                 approach: Approach, config: TraceConfig = PAPER_CONFIG,
                 geometry: ArmGeometry = DEFAULT_GEOMETRY, calibration: ArmGeometry | None = None,
                 compliance: Compliance | None = None,
                 improved: ImprovedConfig = IMPROVED_CONFIG, on_point=None, on_event=None,
                 should_abort=None) -> TraceOutcome:
    """Trace with the improved algorithm and measure (the signature of `runner.run_trace`, plus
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
    metrics = improved_metrics(result, outline_base=outline_base, probe_radius_m=probe_radius_m,
                               config=config, wall_time_s=wall)
    return TraceOutcome(result=result, metrics=metrics, wall_time_s=wall)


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


def calibrate_on(ws, shape, *, config: TraceConfig = PAPER_CONFIG,
                 improved: ImprovedConfig = IMPROVED_CONFIG,
                 forces_oz: tuple[float, ...] = CALIBRATION_FORCES_OZ, on_point=None, on_event=None,
                 should_abort=None):
    """Trace the reference `shape` (known outline, known table position) at each desired force
    and fit the geometry and the tip compliance together (`calibrate_with_compliance`).

    Args:
        ws: An open workstation (``arm``, ``sensor``, ``clock``, ``table_origin_m``,
            ``probe_radius_m``, ``nominal_geometry``).
        shape: The reference artefact on the table.
        forces_oz: Desired contact force of each reference trace [oz]; one level gives the
            geometry-only fit (`calibrate`) with the probe-measured compliance.
        should_abort: Polled by each reference trace; True ends it (aborted, parked).

    Returns:
        (Calibration, TraceOutcome of the first reference trace).

    Raises:
        CalibrationError: a reference trace did not close or gave too few points.
    """
    from forcetrace.improved.calibration import CalibrationError, calibrate, calibrate_with_compliance
    from forcetrace.runner import prepare_approach

    from forcetrace.runner import check_tall_enough

    check_tall_enough(shape.height_m, ws.probe_radius_m, config=config)
    outline = shape.placed(ws.table_origin_m)
    approach = prepare_approach(outline, ws.probe_radius_m, config=config, geometry=ws.nominal_geometry)
    outcomes = []
    for force_oz in forces_oz:
        level = replace(improved, f_desired_n=float(ozf_to_newtons(force_oz)))
        outcome = run_improved(ws.arm, ws.sensor, ws.clock, outline_base=outline,
                               probe_radius_m=ws.probe_radius_m, approach=approach, config=config,
                               geometry=ws.nominal_geometry, improved=level, on_point=on_point,
                               on_event=on_event, should_abort=should_abort)
        if not outcome.metrics["closed"] or outcome.result.compliance is None:
            raise CalibrationError(f"the reference trace of {shape.name} at {force_oz:g} oz did not "
                                   f"close: {outcome.result.message}")
        outcomes.append(outcome)
    first = outcomes[0].result
    q = np.vstack([o.result.contour.q_rad for o in outcomes])
    kwargs = dict(outline_base=outline, probe_radius_m=ws.probe_radius_m, nominal=ws.nominal_geometry)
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
