"""One TRACE run end to end: behind the envelope, trace, and the run's own figures.

Shared by the `trace` command, the shell and the benchmark suite, so they all do the same
thing. The runner sees only the hardware interfaces and where the operator (or the table
search) says to start: it never reads a true outline. Accuracy against a known outline is added
afterwards by `forcetrace.evaluation.score_outcome`, which this module does not import.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from forcetrace.approach import Approach, approach_from
from forcetrace.contour import Contour, ContourPoint, TraceStatus
from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor
from forcetrace.kinematics import DEFAULT_GEOMETRY, ArmGeometry
from forcetrace.safety import Envelope, guarded
from forcetrace.search import SearchResult, search_table
from forcetrace.trace import PAPER_CONFIG, TraceConfig, TraceResult, trace
from forcetrace.units import newtons_to_ozf

__all__ = ["Approach", "TraceOutcome", "approach_from", "band_fraction", "faults_detected",
           "guard_arm", "nothing_found", "run_figures", "run_trace", "search_start"]


@dataclass
class TraceOutcome:
    """A finished run: the tracer's result, its figures and its place in the library.

    ``metrics`` holds the run's own figures (`run_figures`); `forcetrace.evaluation` adds the
    truth figures (or None for each) afterwards.
    """

    result: TraceResult
    metrics: dict[str, Any]
    wall_time_s: float
    trace_id: int | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def band_fraction(f_base_n: np.ndarray, *, f_low_n: float, f_high_n: float) -> float:
    """Fraction of points whose |F_xy| lies inside the band (f_low, f_high) (eq 71); 0 if none."""
    magnitude = np.hypot(f_base_n[:, 0], f_base_n[:, 1])
    return float(np.mean((magnitude > f_low_n) & (magnitude < f_high_n))) if len(magnitude) else 0.0


def run_figures(result: TraceResult, *, config: TraceConfig, wall_time_s: float) -> dict[str, Any]:
    """The run's own figures as a JSON-ready dict (forces [oz], times [s]); no truth needed."""
    contour = result.contour
    forces = np.hypot(contour.f_base_n[:, 0], contour.f_base_n[:, 1])
    return dict(
        points=len(contour),
        closed=contour.status is TraceStatus.COMPLETE,
        status=str(contour.status),
        message=result.message,
        moves=result.moves,
        contact_losses=result.events["loss"],
        unrecovered_losses=result.events["unrecovered_loss"],
        recoveries=result.events["recovery"],
        band_corrections=result.events["band_correction"],
        jams=result.events["jam"],
        faults_detected=faults_detected(result),
        stopped_safely=result.stopped_safely,
        max_force_oz=float(newtons_to_ozf(result.max_force_n)),
        band_fraction=band_fraction(contour.f_base_n, f_low_n=config.f_band_low_n,
                                    f_high_n=config.f_jam_n),
        mean_force_oz=float(newtons_to_ozf(np.mean(forces))) if len(forces) else None,
        reading_band_fraction=result.readings_in_band / result.readings if result.readings else 0.0,
        sim_time_s=result.sim_time_s,
        wall_time_s=wall_time_s,
    )


def faults_detected(result: TraceResult) -> dict[str, int]:
    """Counts of the faults the tracer detected, by kind ("dropout", "spike", "stuck", ...)."""
    return {kind.removeprefix("fault:"): n for kind, n in sorted(result.events.items())
            if kind.startswith("fault:")}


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


def guard_arm(arm: Arm, *, probe_radius_m: float, geometry: ArmGeometry,
              envelope: Envelope | None = None) -> Arm:
    """The arm behind the safety envelope (default: for this probe radius [m]), once only."""
    return guarded(arm, envelope or Envelope.for_probe(probe_radius_m), geometry=geometry)


def run_trace(arm: Arm, sensor: ForceSensor, clock: Clock, *, probe_radius_m: float,
              approach: Approach, config: TraceConfig = PAPER_CONFIG,
              geometry: ArmGeometry = DEFAULT_GEOMETRY,
              on_point: Callable[[ContourPoint], None] | None = None,
              on_event: Callable[[str, float, str], None] | None = None,
              should_abort: Callable[[], bool] | None = None,
              envelope: Envelope | None = None) -> TraceOutcome:
    """Trace one contour with the paper's algorithm from the given approach.

    The arm is driven through a `forcetrace.safety.GuardedArm` (envelope: the default for the
    probe radius), unless it already is one: reachability is checked set point by set point,
    and a refused one ends the trace safely, keeping its points.

    Args:
        arm, sensor, clock: The workstation's interfaces.
        probe_radius_m: Probe ball radius [m] (the envelope's table clearance).
        approach: Where the approach starts and its direction (base frame).
        config, geometry: Tracer parameters; nominal geometry.
        on_point, on_event, should_abort: The tracer's sinks and abort poll.
        envelope: Safety limits (default: `Envelope.for_probe(probe_radius_m)`).
    """
    arm = guard_arm(arm, probe_radius_m=probe_radius_m, geometry=geometry, envelope=envelope)
    t0 = time.perf_counter()
    result = trace(arm, sensor, clock, start_xy_m=approach.start_xy_m,
                   approach_dir_xy=approach.direction_xy, config=config, geometry=geometry,
                   on_point=on_point, on_event=on_event, should_abort=should_abort)
    wall = time.perf_counter() - t0
    return TraceOutcome(result=result, metrics=run_figures(result, config=config, wall_time_s=wall),
                        wall_time_s=wall)


def search_start(arm: Arm, sensor: ForceSensor, clock: Clock, *, table_origin_m: Any,
                 probe_radius_m: float, config: TraceConfig = PAPER_CONFIG,
                 geometry: ArmGeometry = DEFAULT_GEOMETRY,
                 should_abort: Callable[[], bool] | None = None,
                 envelope: Envelope | None = None) -> SearchResult:
    """Search the force table (`forcetrace.search.search_table`) behind the safety envelope."""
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
    return TraceOutcome(result=result, metrics=run_figures(result, config=config, wall_time_s=0.0),
                        wall_time_s=0.0)
