"""Starting a trace without an operator's start (the table search), the outcome when nothing is
found, `locate_and_run` (the search if there is no start, then `forcetrace.tracing.pipeline.run`: what
`forcetrace trace` and a sweep's run do), and `run_trace`, the paper's algorithm through
`forcetrace.tracing.pipeline.run` for callers that hold an arm, a sensor and a clock.

The runner sees only the hardware interfaces and where the operator (or the table search) says
to start: it never reads a true outline. Accuracy against a known outline is added afterwards by
`forcetrace.evaluation.metrics.score_outcome`, which this module does not import.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from typing import Any

from forcetrace.arm.kinematics import ArmGeometry
from forcetrace.contour import Contour, ContourPoint, TraceStatus
from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor
from forcetrace.tracing.approach import Approach, approach_from
from forcetrace.tracing.pipeline import (NO_SINKS, Sinks, TraceOutcome, band_fraction, faults_detected,
                            guard_arm, run, run_figures)
from forcetrace.hardware.workstation import Devices, Workstation
from forcetrace.safety import Envelope
from forcetrace.tracing.config import PAPER_CONFIG, TraceConfig
from forcetrace.tracing.paper import paper_algorithm
from forcetrace.tracing.result import TraceResult
from forcetrace.tracing.search import SearchResult, search_table
from forcetrace.tracing.strategies import Algorithm

__all__ = ["Approach", "TraceOutcome", "approach_from", "band_fraction", "faults_detected",
           "guard_arm", "locate_and_run", "nothing_found", "run_figures", "run_trace", "search_start"]


def check_tall_enough(height_m: float, probe_radius_m: float, *,
                      config: TraceConfig = PAPER_CONFIG) -> None:
    """Raise UsageError, before anything moves, if the part is lower than the probe ball's top
    at the tracing height (the probe would pass over it or only graze its edge).

    Args:
        height_m: The part's height above the table top [m].
        probe_radius_m: Probe ball radius [m].
        config: Its ``z_m`` is the tracing height of the ball centre [m].
    """
    from forcetrace.errors import UsageError

    least_m = config.z_m + probe_radius_m
    if not height_m >= least_m:
        raise UsageError(f"the part is {1e3 * height_m:.1f} mm tall, but the probe traces with its "
                         f"centre at {1e3 * config.z_m:.0f} mm (ball radius {1e3 * probe_radius_m:.0f} "
                         f"mm) and would pass over it; valid: height_m >= {1e3 * least_m:.0f} mm")


def run_trace(arm: Arm, sensor: ForceSensor, clock: Clock, *, probe_radius_m: float,
              approach: Approach, config: TraceConfig = PAPER_CONFIG,
              geometry: ArmGeometry,
              on_point: Callable[[ContourPoint], None] | None = None,
              on_event: Callable[[str, float, str], None] | None = None,
              should_abort: Callable[[], bool] | None = None,
              envelope: Envelope | None = None) -> TraceOutcome:
    """Trace one contour with the paper's algorithm from the given approach: `forcetrace.tracing.pipeline.run`
    on these devices (behind the envelope, unless the arm already is).

    Args:
        arm, sensor, clock: The workstation's interfaces.
        probe_radius_m: Probe ball radius [m] (the envelope's table clearance).
        approach: Where the approach starts and its direction (base frame).
        config, geometry: Tracer parameters; nominal geometry.
        on_point, on_event, should_abort: The tracer's sinks and abort poll.
        envelope: Safety limits (default: `Envelope.for_probe(probe_radius_m, geometry=geometry)`).
    """
    devices = Devices(arm, sensor, clock, probe_radius_m=probe_radius_m, nominal_geometry=geometry)
    return run(devices, paper_algorithm(geometry=geometry, config=config), approach,
               Sinks(on_point, on_event, should_abort), envelope=envelope)


def search_start(arm: Arm, sensor: ForceSensor, clock: Clock, *, table_origin_m: Any,
                 probe_radius_m: float, config: TraceConfig = PAPER_CONFIG,
                 geometry: ArmGeometry,
                 should_abort: Callable[[], bool] | None = None,
                 envelope: Envelope | None = None) -> SearchResult:
    """Search the force table (`forcetrace.tracing.search.search_table`) behind the safety envelope."""
    arm = guard_arm(arm, probe_radius_m=probe_radius_m, geometry=geometry, envelope=envelope)
    return search_table(arm, sensor, clock, table_origin_m=table_origin_m,
                        probe_radius_m=probe_radius_m, config=config, geometry=geometry,
                        should_abort=should_abort)


def nothing_found(search: SearchResult, *, config: TraceConfig = PAPER_CONFIG) -> TraceOutcome:
    """The outcome of a search that found no object (or was stopped): failed or aborted, 0
    points, the search's message; the arm is at SAFE."""
    status = TraceStatus.ABORTED if search.aborted else TraceStatus.FAILED
    result = TraceResult(Contour(status=status), moves=search.moves, message=search.message,
                         sim_time_s=search.sim_time_s, max_force_n=search.max_force_n)
    metrics = run_figures(result, config=config, wall_time_s=0.0)
    metrics["faults_detected"] = dict(sorted(search.faults.items()))
    return TraceOutcome(result=result, metrics=metrics, wall_time_s=0.0)


def locate_and_run(ws: Workstation, algorithm: Algorithm, approach: Approach | None, *,
                   config: TraceConfig, sinks: Sinks = NO_SINKS, traced: Workstation | None = None,
                   on_search: Callable[[SearchResult], None] | None = None
                   ) -> tuple[TraceOutcome, dict[str, Any]]:
    """The table search if there is no `approach`, then the trace: `forcetrace trace`'s run.

    Args:
        ws: The open workstation (the search runs on it).
        algorithm: A fresh algorithm for this trace.
        approach: The operator's start (base frame), or None to search the force table first;
            nothing found: `nothing_found`'s outcome, the arm at SAFE.
        config: The parameters of the outcome when nothing is found (the search itself steps and
            senses contact with the algorithm's own config: a plug-in's approach step and
            contact threshold shape it).
        sinks: The trace's sinks; their abort poll also stops the search.
        traced: The workstation the trace runs on (default `ws`; e.g. its sensor seen through
            a peak log).
        on_search: Called with the search's result when there was one.

    Returns:
        The outcome and its ``start`` record: ``{"from": "operator"}`` or ``{"from": "search",
        ...the search's figures}``, with ``start_xy_m`` and ``toward`` when a trace ran.
    """
    start: dict[str, Any] = {"from": "operator"}
    if approach is None:
        search = search_start(ws.arm, ws.sensor, ws.clock, table_origin_m=ws.table_origin_m,
                              probe_radius_m=ws.probe_radius_m, config=algorithm.config,
                              geometry=ws.nominal_geometry, should_abort=sinks.should_abort)
        start = {"from": "search", **search.as_dict()}
        if on_search is not None:
            on_search(search)
        if search.approach is None:
            return nothing_found(search, config=config), start
        approach = search.approach
    start.update(start_xy_m=[float(v) for v in approach.start_xy_m],
                 toward=[float(v) for v in approach.direction_xy])
    outcome = run(traced or ws, algorithm, approach, sinks)
    if search_faults := start.get("faults_detected"):  # the run's faults_detected counts them too
        both = Counter(outcome.metrics.get("faults_detected") or {}) + Counter(search_faults)
        outcome.metrics["faults_detected"] = dict(sorted(both.items()))
    return outcome, start
