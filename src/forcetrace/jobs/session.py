"""A TRACE or RETRACE run on an open workstation with the part library: shared by the `trace`
and `retrace` subcommands and the interactive shell, so they record and replay the same way.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict
from typing import Any

import numpy as np

from forcetrace.algorithms import resolve
from forcetrace.arm.kinematics import ArmGeometry, forward, inverse
from forcetrace.arm.parking import BACK_OFF_M, backed_off, park_path
from forcetrace.arm.paths import joint_path, line_path
from forcetrace.contour import Contour, ContourPoint, TraceStatus
from forcetrace.errors import ForcetraceError, RecordingFailed, StoreError, TraceFailed
from forcetrace.hardware.interfaces import ForceSensor
from forcetrace.hardware.workstation import Devices, Workstation
from forcetrace.store.recorder import TraceRecorder
from forcetrace.tracing.approach import Approach
from forcetrace.tracing.config import PAPER_CONFIG, TraceConfig
from forcetrace.tracing.ending import one_peak_figure
from forcetrace.tracing.peaks import PEAK_EVENT, PeakLog, peak_detail
from forcetrace.tracing.pipeline import Sinks, TraceOutcome
from forcetrace.tracing.runner import locate_and_run
from forcetrace.tracing.strategies import Algorithm, AlgorithmSetup

UNKNOWN_SHAPE = "unknown"
"""The shape name stored for a part nobody named (a real table, no --truth)."""


def trace_and_store(ws: Workstation, library: Any, *, approach: Approach | None,
                    algorithm: Algorithm | str = "paper", config: TraceConfig | None = None,
                    profile: str | None, probe: str | None, seed: int,
                    shape: str | None = None, outline_table_m: list[list[float]] | None = None,
                    on_point: Callable[[ContourPoint], None] | None = None,
                    on_recorded: Callable[[ContourPoint], None] | None = None,
                    should_abort: Callable[[], bool] | None = None,
                    measure: Callable[[TraceOutcome], None] | None = None,
                    faults_injected: Mapping[str, int] | None = None,
                    calibration_id: int | None = None, arm: Mapping[str, Any] | None = None) -> TraceOutcome:
    """Find the start (or take the operator's), trace, and commit every point and event.

    Nothing here reads a true outline: the start is the operator's `approach` or, when it is
    None, the table search's (`forcetrace.tracing.search`); a known outline is only stored and handed
    to `measure`.

    Every point and event is committed as it is recorded, by a `TraceRecorder` (its own
    transaction, written while the arm makes its next move; all of them are on disk before
    the trace is finished). Every force peak above F_jam between points is stored as a
    ``force_peak`` event (`forcetrace.tracing.peaks`).

    Args:
        ws: An open workstation (``arm``, ``sensor``, ``clock``, ``table_origin_m``,
            ``probe_radius_m``, ``nominal_geometry``).
        library: An open, writable `forcetrace.store.Library`.
        approach: Where the approach starts and its direction (base frame), or None to search
            the force table first. Nothing found: the trace is stored as failed with 0 points
            and "no object found on the force table", the arm at SAFE.
        algorithm: The algorithm for this trace (a fresh one, `forcetrace.algorithms`), or a
            registered name built for the workstation's nominal geometry and `config`. Its
            name is stored as the trace's algorithm.
        config: The search's (and a named algorithm's) parameters; default the algorithm's.
        profile, probe, seed: Stored as the trace's metadata.
        shape: The name stored with the trace (default UNKNOWN_SHAPE).
        outline_table_m: The known outline stored with the trace (vertices [m], table frame),
            or None: the library then stores no truth.
        on_point: Also called with each point after it is committed (e.g. progress): on the
            next point or when the trace ends, so the arm has moved on by then.
        on_recorded: Also called with each point as it is recorded, the arm still there (e.g.
            a video frame or a live view of the arm at the point), maybe before it is committed.
        should_abort: Polled by the tracer; True ends the trace as aborted (kept in the library).
        measure: Adds accuracy figures to the outcome's metrics before they are stored (e.g.
            `forcetrace.evaluation.metrics.score_outcome` bound to a truth), or None.
        faults_injected: The live count of injected faults {kind: count} (stored with the
            trace when it ends), or None if no faults were asked for.
        calibration_id: The arm calibration the runner uses (stored with the trace), or None.
        arm: The arm's description as `forcetrace.arms.ArmDescription.record` gives it, stored in
            the trace's parameters as ``arm`` (None: not recorded, as before arms were data).

    Raises:
        TraceFailed: a workstation error ended the trace once it had begun (e.g. the serial
            line lost), or, as RecordingFailed, the part library failed (the trace ended backed
            off and lifted if the arm still answered; it stays ``running`` in the library when
            it could not even be closed).

    Returns:
        The outcome with ``trace_id`` set and ``metrics["start"]`` saying where the trace began
        (``"operator"`` or ``"search"``, with the search's figures); the trace is finished with
        the tracer's status, or as aborted if anything (an exception, Ctrl-C) interrupts it.
        One trace id per trace: every point is committed as recorded, and when the algorithm
        finished them (the improved algorithm's compensated points) the trace's Cartesian
        points become the finished ones as it is closed, joint angles kept (RETRACE replays
        those); export, plot and inspection then show the contour whose figures are printed.
    """
    if isinstance(algorithm, str):
        config = config or PAPER_CONFIG
        algorithm = resolve(algorithm).build(AlgorithmSetup(geometry=ws.nominal_geometry, config=config))
    config = config or algorithm.config
    trace_id = library.begin_trace(
        shape=shape or UNKNOWN_SHAPE, outline_table_m=outline_table_m,
        table_origin_m=tuple(float(v) for v in ws.table_origin_m[:2]),
        probe_radius_m=ws.probe_radius_m, profile=profile, algorithm=algorithm.name,
        parameters={**asdict(config), "probe": probe, **({} if arm is None else {"arm": dict(arm)})}, seed=seed,
        faults_injected=None if faults_injected is None else dict(faults_injected),
        calibration_id=calibration_id)
    injected = (lambda: None if faults_injected is None else dict(sorted(faults_injected.items())))
    recorder = TraceRecorder(library)
    try:
        with recorder:
            peaks = PeakLog(ws.sensor, threshold_n=config.f_jam_n, on_peak=lambda t_s, f_n: recorder.add_event(
                trace_id, PEAK_EVENT, t_s=t_s, detail=peak_detail(f_n)))
            outcome, start = _locate_and_trace(ws, recorder, trace_id, approach, algorithm, sensor=peaks,
                                               config=config, on_point=on_point,
                                               on_recorded=on_recorded,
                                               should_abort=should_abort)
            peaks.flush()
        one_peak_figure(outcome.metrics, peaks)
        outcome.metrics["start"] = start
        if measure is not None:
            measure(outcome)
    except BaseException as error:
        try:
            library.finish_trace(trace_id, TraceStatus.ABORTED, {"message": "interrupted"},
                                 faults_injected=injected())
        except StoreError:
            pass  # the library failing again must not hide what stopped the trace; it stays
            # "running" in the file, which `parts list` shows as incomplete
        if isinstance(error, (ForcetraceError, OSError)) and not isinstance(error, TraceFailed):
            # OSError: a device or a file that failed under the trace (a dying serial peer
            # whose driver let pyserial's own error through): the arm moved, so exit 1
            failed = RecordingFailed if isinstance(error, StoreError) else TraceFailed
            raise failed(f"{error}; trace {trace_id} stopped (aborted) with "
                         f"{recorder.committed_points} points committed", trace_id=trace_id,
                         points=recorder.committed_points) from error
        raise
    finished = outcome.result.contour if outcome.result.recorded is not None else None
    library.finish_trace(trace_id, outcome.result.contour.status, outcome.metrics,
                         faults_injected=injected(),
                         positions_m=None if finished is None else finished.p_base_m)
    outcome.trace_id = trace_id
    return outcome


def _locate_and_trace(ws: Workstation, recorder: TraceRecorder, trace_id: int, approach: Approach | None,
                      algorithm: Algorithm, *, sensor: ForceSensor, config: TraceConfig,
                      on_point: Callable[[ContourPoint], None] | None,
                      on_recorded: Callable[[ContourPoint], None] | None,
                      should_abort: Callable[[], bool] | None) -> tuple[TraceOutcome, dict[str, Any]]:
    """The search (if there is no approach, stored as a ``search`` event), then the trace
    reading `sensor` (the workstation's, through the peak log); and the ``start`` record."""
    def record(point: ContourPoint) -> None:
        recorder.add_point(trace_id, point, then=on_point)
        if on_recorded is not None:  # while the point is being committed, the arm still there
            on_recorded(point)

    sinks = Sinks(on_point=record,
                  on_event=lambda kind, t_s, detail: recorder.add_event(trace_id, kind, t_s=t_s, detail=detail),
                  should_abort=should_abort)
    through_peaks = Devices(ws.arm, sensor, ws.clock, probe_radius_m=ws.probe_radius_m,
                            nominal_geometry=ws.nominal_geometry, table_origin_m=ws.table_origin_m,
                            scene=ws.scene)
    return locate_and_run(ws, algorithm, approach, config=config, sinks=sinks, traced=through_peaks,
                          on_search=lambda search: recorder.add_event(
                              trace_id, "search", t_s=ws.clock.now(), detail=search.message))


RETRACE_CLEARANCE_M = BACK_OFF_M
"""The retrace comes down this far from the first point, against its recorded force [m]
(`forcetrace.arm.parking.BACK_OFF_M`: where a park after a trace backs off to)."""


def retrace_waypoints(contour: Contour, safe_p_base_m, geometry: ArmGeometry,
                      q_now_rad: np.ndarray) -> dict:
    """Short-step paths onto the first stored point and off the last one, for `retrace`.

    On: straight up from where the arm is to SAFE's height, joint-space steps to above a point
    RETRACE_CLEARANCE_M beside the first contact (against its recorded force), straight down
    there; the replay's first move then goes into contact. Off: back off the last point against
    its force, straight up, joint steps to SAFE. (Single long moves curve and can sweep through
    the object, see `forcetrace.arm.paths`.)

    Args:
        contour: The stored contour (at least one point).
        safe_p_base_m: The SAFE position, shape (3,), in [m] in the base frame.
        geometry: Nominal geometry.
        q_now_rad: Where the arm is now, shape (5,), in [rad].

    Returns:
        ``{"approach_q_rad": (k, 5), "lift_q_rad": (m, 5)}`` in [rad], keyword arguments of
        `retrace`.
    """
    safe = np.asarray(safe_p_base_m, dtype=float)
    here = forward(q_now_rad, geometry)
    up_here = np.array([*here[:2], max(here[2], safe[2])])
    beside_first = beside_point(contour.points[0], geometry)
    over_first = np.array([*beside_first[:2], safe[2]])
    climb = inverse(line_path(here, up_here), geometry)
    approach = np.vstack([climb, joint_path(climb[-1], inverse(over_first, geometry)),
                          inverse(line_path(over_first, beside_first), geometry)])
    last = contour.points[-1]
    lift_line = inverse(park_path(forward(last.q_rad, geometry), last.f_base_n, lift_z_m=safe[2],
                                  distance_m=RETRACE_CLEARANCE_M), geometry)
    lift = np.vstack([lift_line, joint_path(lift_line[-1], inverse(safe, geometry))])
    return {"approach_q_rad": approach, "lift_q_rad": lift}


def beside_point(point: ContourPoint, geometry: ArmGeometry) -> np.ndarray:
    """Where to come down for a replay: RETRACE_CLEARANCE_M from a recorded point, against its
    force, from its joint angles by nominal forward kinematics, (3,) [m] in the base frame."""
    return backed_off(forward(point.q_rad, geometry), point.f_base_n, distance_m=RETRACE_CLEARANCE_M)
