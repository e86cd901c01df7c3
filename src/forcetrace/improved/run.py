"""The improved algorithm for callers that hold an arm, a sensor and a clock (`run_improved`,
through `forcetrace.tracing.pipeline.run`), and its calibration on a known artefact (`calibrate_on`; at several places
`trace_reference` then `fit_references`).

Accuracy is added afterwards by `forcetrace.evaluation.metrics.score_outcome`: there the main figures
(``rms_error_mm`` ...) are those of the COMPENSATED probe-centre points, ``raw_*`` those of the
uncompensated (calibrated rigid-arm) points, ``outline_*`` the object outline (compensated path
offset inwards by the probe radius) against the true outline. Only `calibrate_on` reads a true
outline here (calibration on a known artefact), through `forcetrace.evaluation.metrics`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry
from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor
from forcetrace.hardware.workstation import Devices, Workstation
from forcetrace.improved.algorithm import CompensationFinisher, improved_algorithm
from forcetrace.improved.calibration import Calibration
from forcetrace.improved.compensation import Compliance
from forcetrace.improved.gear_trains import GearTrains
from forcetrace.improved.parameters import IMPROVED_CONFIG, ImprovedConfig
from forcetrace.tracing.approach import Approach
from forcetrace.tracing.config import PAPER_CONFIG, TraceConfig
from forcetrace.tracing.io import EventSink, PointSink
from forcetrace.tracing.pipeline import Sinks, TraceOutcome, run
from forcetrace.tracing.strategies import Algorithm
from forcetrace.units import ozf_to_newtons


def run_improved(arm: Arm, sensor: ForceSensor, clock: Clock, *, probe_radius_m: float,
                 approach: Approach, config: TraceConfig = PAPER_CONFIG,
                 geometry: ArmGeometry, calibration: ArmGeometry | GearTrains | None = None,
                 compliance: Compliance | None = None, improved: ImprovedConfig = IMPROVED_CONFIG,
                 on_point: PointSink | None = None, on_event: EventSink | None = None,
                 should_abort: Callable[[], bool] | None = None) -> TraceOutcome:
    """The improved algorithm through `forcetrace.tracing.pipeline.run` on these devices (the signature of
    `runner.run_trace`, plus ``calibration``, ``compliance`` (a calibrated tip compliance) and
    ``improved``). ``result.contour`` is the compensated contour, ``result.recorded`` the
    points as recorded."""
    algorithm = improved_algorithm(geometry=geometry, calibration=calibration, compliance=compliance,
                                   config=config, improved=improved)
    devices = Devices(arm, sensor, clock, probe_radius_m=probe_radius_m, nominal_geometry=geometry)
    return run(devices, algorithm, approach, Sinks(on_point, on_event, should_abort))


CALIBRATION_FORCES_OZ = (6.0, 16.0)
"""Desired forces of the reference traces [oz]: two levels, so the deflection changes between
them while the kinematics does not and the fit separates compliance from radial scale. The wider
the spread the better the compliance's change with the radius is pinned (its force-proportional
radial shift of the whole square): 6 and 16 oz instead of 8 and 13 took the improved algorithm's
mean rms on random parts (part_families seed 0, arm seeds 4 and 11, re-read offline) from 0.037 to
0.032 mm; with the wider gear-ratio prior (`calibration.PRIOR_SCALE`) 0.028 traced. A third level
(6, 11, 16) did not help (arm seed 11 worse); 5 oz and 18 oz stopped safely on the square."""


REFERENCE_PLACES = ("0,0,0", "-0.025,0,45", "0.025,0,45")
"""Where to set the square for the several-place calibration (`forcetrace calibrate --shape
square --place ... --place ...`), DX,DY,DEG in the table frame: at the table centre square-on,
then turned 45 degrees 25 mm toward the base and 25 mm away from it. The arm's radial error
follows the radius alone (shoulder, elbow and wrist-pitch gears, `calibration.ECCENTRIC_JOINTS`)
and a face sees it only along its normal's radial part: square-on, the square shows it at two
radii; turned, each face shows it along its whole length, and the two shifts stretch that over
the 110 mm of radius that parts placed anywhere on the table span. On ten parts 25-55 mm from the
centre (arm seeds 4 and 11, paper profile) the worst rms after the centre square alone was
0.068-0.073 mm, after these three places 0.027 mm."""


@dataclass(frozen=True)
class ReferenceTraces:
    """The reference artefact traced at each calibration force at one place on the table.

    Attributes:
        name: The reference shape's name.
        outline_base: Its true outline in the base frame [m] (known: an artefact).
        q_rad: Joint sensor angles of every recorded point of every force level, shape (n, 5) [rad].
        f_xy_n: Force of the probe on the object at each point, shape (n, 2), [N] base frame.
        deflection_xy_m: Deflection the first trace's finisher removed, shape (m, 2) [m] (the
            geometry-only fit's input when there is one force level).
        compliance: The first trace's probe-measured compliance.
        outcomes: The traces, one per force level.
        forces_oz: The desired force of each trace [oz].
    """

    name: str
    outline_base: Any
    q_rad: np.ndarray
    f_xy_n: np.ndarray
    deflection_xy_m: np.ndarray
    compliance: Compliance
    outcomes: tuple[TraceOutcome, ...]
    forces_oz: tuple[float, ...]

    @property
    def sim_time_s(self) -> float:
        """Workstation time of its traces [s]."""
        return float(sum(o.result.sim_time_s for o in self.outcomes))


def trace_reference(ws: Workstation, shape: Any, *, approach: Approach | None = None,
                    config: TraceConfig = PAPER_CONFIG, improved: ImprovedConfig = IMPROVED_CONFIG,
                    forces_oz: tuple[float, ...] = CALIBRATION_FORCES_OZ, on_point=None, on_event=None,
                    should_abort=None) -> ReferenceTraces:
    """Trace the reference `shape` (known outline, known table position) with the improved
    tracer at each desired force.

    The start is the operator's `approach` or, if None, the table search's: even here the known
    outline only measures (the fit, and the reference trace's scores), it does not steer.

    Args:
        ws: An open workstation (``arm``, ``sensor``, ``clock``, ``table_origin_m``,
            ``probe_radius_m``, ``nominal_geometry``).
        shape: The reference artefact on the table (placed; outline in the table frame).
        approach: Where the reference traces start, or None to search the table.
        forces_oz: Desired contact force of each reference trace [oz].
        should_abort: Polled by each reference trace; True ends it (aborted, parked).

    Raises:
        CalibrationError: the reference was not found, or a trace did not close.
    """
    from forcetrace.evaluation.metrics import Truth, score_outcome
    from forcetrace.improved.calibration import CalibrationError
    from forcetrace.tracing.runner import check_tall_enough

    check_tall_enough(shape.height_m, ws.probe_radius_m, config=config)
    approach = approach or _found(ws, shape, config)
    truth = Truth.of_shape(shape, ws.table_origin_m)
    outcomes, compliances = [], []
    for force_oz in forces_oz:
        level = replace(improved, f_desired_n=float(ozf_to_newtons(force_oz)))
        algorithm = improved_algorithm(geometry=ws.nominal_geometry, config=config, improved=level)
        outcome = run(ws, algorithm, approach, Sinks(on_point, on_event, should_abort))
        score_outcome(outcome, truth, probe_radius_m=ws.probe_radius_m)
        compliance = probed_compliance(algorithm)
        if not outcome.metrics["closed"] or compliance is None or outcome.result.recorded is None:
            raise CalibrationError(f"the reference trace of {shape.name} at {force_oz:g} oz did not "
                                   f"close: {outcome.result.message}")
        outcomes.append(outcome)
        compliances.append(compliance)
    recorded = [o.result.as_recorded for o in outcomes]
    first = outcomes[0].result
    return ReferenceTraces(name=shape.name, outline_base=truth.outline_base,
                           q_rad=np.vstack([contour.q_rad for contour in recorded]),
                           f_xy_n=np.vstack([contour.f_base_n[:, :2] for contour in recorded]),
                           deflection_xy_m=recorded[0].p_base_m[:, :2] - first.contour.p_base_m[:, :2],
                           compliance=compliances[0], outcomes=tuple(outcomes),
                           forces_oz=tuple(forces_oz))


def fit_references(references: list[ReferenceTraces], *, nominal: ArmGeometry,
                   probe_radius_m: float) -> Calibration:
    """Fit the geometry, gear eccentricity and tip compliance to reference traces: jointly
    (`calibrate_with_compliance`) when each was traced at several forces, the geometry alone
    with the probe-measured compliance (`calibrate`) for one reference at one force.

    Args:
        references: The reference at one or more places (the compliance prior is the first's).
        nominal: The controller's nominal geometry.
        probe_radius_m: Probe tip radius [m].

    Raises:
        CalibrationError: no reference, or several references traced at one force each.
    """
    from forcetrace.improved.calibration import CalibrationError, calibrate, calibrate_with_compliance

    if not references:
        raise CalibrationError("no reference traces to fit")
    levels = {len(ref.outcomes) for ref in references}
    if levels == {1}:
        if len(references) > 1:
            raise CalibrationError("several reference places need two force levels each")
        only = references[0]
        fit = calibrate(only.q_rad, only.deflection_xy_m, outline_base=only.outline_base,
                        probe_radius_m=probe_radius_m, nominal=nominal)
    else:
        index = np.concatenate([np.full(len(ref.q_rad), i) for i, ref in enumerate(references)])
        fit = calibrate_with_compliance(np.vstack([ref.q_rad for ref in references]),
                                        np.vstack([ref.f_xy_n for ref in references]),
                                        outline_base=[ref.outline_base for ref in references],
                                        reference_index=index, prior=references[0].compliance,
                                        probe_radius_m=probe_radius_m, nominal=nominal)
    fit.extra.update(reference_shape=references[0].name, forces_oz=list(references[0].forces_oz),
                     references=len(references),
                     probe_compliance=references[0].compliance.as_dict(),
                     reference_sim_time_s=float(sum(ref.sim_time_s for ref in references)))
    return fit


def calibrate_on(ws: Workstation, shape: Any, *, approach: Approach | None = None, config: TraceConfig = PAPER_CONFIG,
                 improved: ImprovedConfig = IMPROVED_CONFIG,
                 forces_oz: tuple[float, ...] = CALIBRATION_FORCES_OZ, on_point=None, on_event=None,
                 should_abort=None):
    """Trace the reference `shape` at one place at each desired force (`trace_reference`) and
    fit the geometry and the tip compliance together (`fit_references`).

    Args: as `trace_reference`; one force level gives the geometry-only fit (`calibrate`) with
        the probe-measured compliance.

    Returns:
        (Calibration, TraceOutcome of the first reference trace).

    Raises:
        CalibrationError: a reference trace did not close or gave too few points.
    """
    reference = trace_reference(ws, shape, approach=approach, config=config, improved=improved,
                                forces_oz=forces_oz, on_point=on_point, on_event=on_event,
                                should_abort=should_abort)
    fit = fit_references([reference], nominal=ws.nominal_geometry, probe_radius_m=ws.probe_radius_m)
    return fit, reference.outcomes[0]


def calibrate_geometry_on(ws: Workstation, shape: Any, algorithm: Algorithm, *,
                          approach: Approach | None = None, on_point: PointSink | None = None,
                          should_abort: Callable[[], bool] | None = None
                          ) -> tuple[Calibration, TraceOutcome]:
    """Trace the reference `shape` once with any `algorithm` (e.g. a plug-in) and fit the
    geometry only (`calibrate`), from its joint angles and the deflection its finisher removed
    (recorded minus finished points; none for an algorithm that does not compensate, which
    then leaves the compliance shrink to the fit).

    Raises:
        CalibrationError: the reference was not found or its trace did not close.
    """
    from forcetrace.evaluation.metrics import Truth, score_outcome
    from forcetrace.improved.calibration import CalibrationError, calibrate

    approach = approach or _found(ws, shape, algorithm.config)
    truth = Truth.of_shape(shape, ws.table_origin_m)
    outcome = run(ws, algorithm, approach, Sinks(on_point, None, should_abort))
    score_outcome(outcome, truth, probe_radius_m=ws.probe_radius_m)
    if not outcome.metrics["closed"]:
        raise CalibrationError(f"the reference trace of {shape.name} with {algorithm.name} did not "
                               f"close: {outcome.result.message}")
    recorded = outcome.result.as_recorded
    deflection = recorded.p_base_m[:, :2] - outcome.result.contour.p_base_m[:, :2]
    fit = calibrate(recorded.q_rad, deflection, outline_base=truth.outline_base,
                    probe_radius_m=ws.probe_radius_m, nominal=ws.nominal_geometry)
    fit.extra.update(reference_shape=shape.name, algorithm=algorithm.name)
    return fit, outcome


def _found(ws: Workstation, shape: Any, config: TraceConfig) -> Approach:
    """The table search's start on the reference (CalibrationError if it finds nothing)."""
    from forcetrace.improved.calibration import CalibrationError
    from forcetrace.tracing.runner import search_start

    search = search_start(ws.arm, ws.sensor, ws.clock, table_origin_m=ws.table_origin_m,
                          probe_radius_m=ws.probe_radius_m, config=config, geometry=ws.nominal_geometry)
    if search.approach is None:
        raise CalibrationError(f"the reference {shape.name} was not found: {search.message}")
    return search.approach


def probed_compliance(algorithm: Algorithm) -> Compliance | None:
    """The compliance an improved algorithm's stiffness probes estimated (None: none, or not
    the improved algorithm)."""
    finisher = algorithm.finisher
    return finisher.state.compliance if isinstance(finisher, CompensationFinisher) else None
