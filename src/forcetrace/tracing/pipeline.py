"""`run`: one trace end to end on a workstation, with an algorithm, from a start, into sinks.

    outcome = run(workstation, algorithm, start, sinks)

`algorithm` is a fresh `Algorithm` for this trace (`forcetrace.tracing.strategies`), built by a
factory from `forcetrace.algorithms` (a registered one or a plug-in). `run` puts the arm behind
the safety envelope (`forcetrace.safety`) and runs the one tracing loop, whose moves and reads
pass the force monitor and the watchdog and whose points and events go to the sinks; none of
that is the algorithm's to change. The outcome's ``metrics`` are the run's own figures
(`run_figures`, plus the algorithm's ``extras``). Nothing here reads a true outline: accuracy is
added afterwards by `forcetrace.evaluation.metrics.score_outcome`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry
from forcetrace.contour import TraceStatus
from forcetrace.hardware.interfaces import Arm
from forcetrace.hardware.workstation import Workstation
from forcetrace.safety import Envelope, guarded
from forcetrace.tracing.approach import Approach
from forcetrace.tracing.config import TraceConfig
from forcetrace.tracing.io import EventSink, PointSink
from forcetrace.tracing.loop import run_algorithm
from forcetrace.tracing.result import TraceResult
from forcetrace.tracing.stiffness import chatter_predicted
from forcetrace.tracing.strategies import Algorithm
from forcetrace.units import newtons_to_ozf


@dataclass(frozen=True)
class Sinks:
    """Where a trace's points and events go, and whether to stop.

    Attributes:
        on_point: Called with each point as it is recorded (e.g. the library commits it).
        on_event: Called with (kind, t_s, detail) for every counted event.
        should_abort: Polled before each set point and each point; True ends the trace as aborted.
    """

    on_point: PointSink | None = None
    on_event: EventSink | None = None
    should_abort: Callable[[], bool] | None = None


NO_SINKS = Sinks()
"""Nothing recorded, never aborted."""


def run(workstation: Workstation, algorithm: Algorithm, start: Approach, sinks: Sinks = NO_SINKS, *,
        envelope: Envelope | None = None) -> TraceOutcome:
    """Trace one contour with `algorithm` from `start` on `workstation`.

    Args:
        workstation: The open workstation.
        algorithm: A fresh algorithm for this trace.
        start: Where the approach starts and its direction (base frame).
        sinks: Point and event sinks and the abort poll.
        envelope: Safety limits (default: `Envelope.for_probe` of the workstation's probe):
            reachability is checked set point by set point, and a refused one ends the trace
            safely, keeping its points.

    Returns:
        The outcome: ``result.contour`` the algorithm's finished points (``result.recorded``
        the points as recorded, if the finisher changed them) and the run's figures.
    """
    arm = guard_arm(workstation.arm, probe_radius_m=workstation.probe_radius_m,
                    geometry=workstation.nominal_geometry, envelope=envelope)
    t0 = time.perf_counter()
    result = run_algorithm(algorithm, arm, workstation.sensor, workstation.clock,
                           start_xy_m=start.start_xy_m, approach_dir_xy=start.direction_xy,
                           start_known_clear=start.known_clear,
                           on_point=sinks.on_point, on_event=sinks.on_event,
                           should_abort=sinks.should_abort)
    wall = time.perf_counter() - t0
    metrics = run_figures(result, config=algorithm.config, wall_time_s=wall)
    metrics.update(result.extras)
    return TraceOutcome(result=result, metrics=metrics, wall_time_s=wall)


@dataclass
class TraceOutcome:
    """A finished run: the tracer's result, its figures and its place in the library.

    ``metrics`` holds the run's own figures (`run_figures`); `forcetrace.evaluation.metrics` adds the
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
        chatter_flips=result.chatter_flips,
        sim_time_s=result.sim_time_s,
        wall_time_s=wall_time_s,
        stiffness_n_per_mm=None if result.stiffness_n_per_m is None else result.stiffness_n_per_m / 1e3,
        stiffness_is_lower_bound=result.stiffness_is_bound,
        chatter_predicted=chatter_predicted(result.stiffness_n_per_m, config),
    )

def faults_detected(result: TraceResult) -> dict[str, int]:
    """Counts of the faults the tracer detected, by kind ("dropout", "spike", "stuck", ...)."""
    return {kind.removeprefix("fault:"): n for kind, n in sorted(result.events.items())
            if kind.startswith("fault:")}

def guard_arm(arm: Arm, *, probe_radius_m: float, geometry: ArmGeometry,
              envelope: Envelope | None = None) -> Arm:
    """The arm behind the safety envelope (default: for this probe radius [m]), once only."""
    return guarded(arm, envelope or Envelope.for_probe(probe_radius_m, geometry=geometry), geometry=geometry)
