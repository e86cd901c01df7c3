"""One TRACE run end to end: plan the approach, check reach, trace, record, measure.

Shared by the `trace` command, the shell and the benchmark suite, so they all do the same
thing. Only this layer knows about the part library and the ground truth; the tracer itself
sees only the hardware interfaces.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from shapely.geometry import Polygon

from forcetrace.contour import ContourPoint, TraceStatus
from forcetrace.errors import Unreachable
from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor
from forcetrace.kinematics import DEFAULT_GEOMETRY, ArmGeometry, inverse
from forcetrace.metrics import contour_metrics
from forcetrace.safety import Envelope, guarded
from forcetrace.trace import PAPER_CONFIG, TraceConfig, TraceResult, trace
from forcetrace.truth import probe_centre_path
from forcetrace.units import newtons_to_ozf

APPROACH_CLEARANCE_M = 0.008
"""Gap between the probe ball and the object at the start of the approach [m]."""


@dataclass(frozen=True)
class Approach:
    """Where the approach starts and which way it goes.

    Attributes:
        start_xy_m: Start point of the probe centre, shape (2,), in [m] in the base frame.
        direction_xy: Unit approach direction, shape (2,), in the base frame.
    """

    start_xy_m: np.ndarray
    direction_xy: np.ndarray


def plan_approach(outline_base: Polygon, probe_radius_m: float, *,
                  clearance_m: float = APPROACH_CLEARANCE_M) -> Approach:
    """Approach along +x (away from the robot) at the outline's centroid y.

    Args:
        outline_base: Object outline in [m] in the base frame.
        probe_radius_m: Probe tip radius [m].
        clearance_m: Gap between ball surface and object at the start [m].
    """
    x_min = outline_base.bounds[0]
    start = np.array([x_min - probe_radius_m - clearance_m, outline_base.centroid.y])
    return Approach(start_xy_m=start, direction_xy=np.array([1.0, 0.0]))


def check_reachable(outline_base: Polygon, probe_radius_m: float, approach: Approach, *,
                    config: TraceConfig = PAPER_CONFIG,
                    geometry: ArmGeometry = DEFAULT_GEOMETRY) -> None:
    """Raise Unreachable, before anything moves, if the trace would leave the workspace.

    Checks the SAFE position, the start above and at tracing height, and the true probe path
    offset outwards by a further 3 mm of margin, all at the tracing height.
    """
    path = probe_centre_path(outline_base, probe_radius_m + 0.003)
    xy = np.vstack([np.asarray(path.coords), approach.start_xy_m])
    points = np.column_stack([xy, np.full(len(xy), config.z_m)])
    try:
        inverse(np.asarray(config.safe_p_base_m), geometry)
        inverse(np.array([*approach.start_xy_m, config.safe_p_base_m[2]]), geometry)
        inverse(points, geometry)
    except Unreachable as error:
        raise Unreachable(f"the object is outside the arm's reachable workspace: {error}") from None


@dataclass
class TraceOutcome:
    """A finished run: the tracer's result, its metrics and its place in the library."""

    result: TraceResult
    metrics: dict
    wall_time_s: float
    trace_id: int | None = None
    extra: dict = field(default_factory=dict)


def measure(result: TraceResult, *, outline_base: Polygon, probe_radius_m: float,
            config: TraceConfig, wall_time_s: float) -> dict:
    """All metrics of a run as a JSON-ready dict (lengths [mm], forces [oz], times [s])."""
    m = contour_metrics(result.contour, outline_base=outline_base, probe_radius_m=probe_radius_m,
                        f_low_n=config.f_band_low_n, f_high_n=config.f_jam_n).as_dict()
    perimeter_mm = m["true_perimeter_mm"]
    m.update(
        closed=result.contour.status is TraceStatus.COMPLETE,
        status=str(result.contour.status),
        message=result.message,
        moves=result.moves,
        moves_per_mm=result.moves / perimeter_mm if perimeter_mm else float("nan"),
        contact_losses=result.events["loss"],
        unrecovered_losses=result.events["unrecovered_loss"],
        recoveries=result.events["recovery"],
        band_corrections=result.events["band_correction"],
        jams=result.events["jam"],
        faults_detected=faults_detected(result),
        stopped_safely=result.stopped_safely,
        max_force_oz=float(newtons_to_ozf(result.max_force_n)),
        reading_band_fraction=result.readings_in_band / result.readings if result.readings else 0.0,
        sim_time_s=result.sim_time_s,
        wall_time_s=wall_time_s,
    )
    return m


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


def prepare_approach(outline_base: Polygon, probe_radius_m: float, *,
                     config: TraceConfig = PAPER_CONFIG,
                     geometry: ArmGeometry = DEFAULT_GEOMETRY) -> Approach:
    """Plan the approach and check the whole trace is reachable (raises Unreachable)."""
    approach = plan_approach(outline_base, probe_radius_m)
    check_reachable(outline_base, probe_radius_m, approach, config=config, geometry=geometry)
    return approach


def guard_arm(arm: Arm, *, probe_radius_m: float, geometry: ArmGeometry,
              envelope: Envelope | None = None) -> Arm:
    """The arm behind the safety envelope (default: for this probe radius [m]), once only."""
    return guarded(arm, envelope or Envelope.for_probe(probe_radius_m), geometry=geometry)


def run_trace(arm: Arm, sensor: ForceSensor, clock: Clock, *, outline_base: Polygon,
              probe_radius_m: float, approach: Approach, config: TraceConfig = PAPER_CONFIG,
              geometry: ArmGeometry = DEFAULT_GEOMETRY,
              on_point: Callable[[ContourPoint], None] | None = None,
              on_event: Callable[[str, float, str], None] | None = None,
              should_abort: Callable[[], bool] | None = None,
              envelope: Envelope | None = None) -> TraceOutcome:
    """Trace and measure one contour of the object whose true outline is given.

    The outline is only used to measure the result (and, through `prepare_approach`, to plan
    where the approach starts): the tracer itself learns the contour by touch. The arm is
    driven through a `forcetrace.safety.GuardedArm` (envelope: the default for the probe
    radius), unless it already is one.
    """
    arm = guard_arm(arm, probe_radius_m=probe_radius_m, geometry=geometry, envelope=envelope)
    t0 = time.perf_counter()
    result = trace(arm, sensor, clock, start_xy_m=approach.start_xy_m,
                   approach_dir_xy=approach.direction_xy, config=config, geometry=geometry,
                   on_point=on_point, on_event=on_event, should_abort=should_abort)
    wall = time.perf_counter() - t0
    metrics = measure(result, outline_base=outline_base, probe_radius_m=probe_radius_m,
                      config=config, wall_time_s=wall)
    return TraceOutcome(result=result, metrics=metrics, wall_time_s=wall)
