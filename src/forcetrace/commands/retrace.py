"""`forcetrace retrace TRACE_ID [--shape NAME|FILE [--place DX,DY,DEG]] [--robot sim|serial:PORT --sensor serial:PORT] [--db FILE] [--json]`: replay a stored contour (RETRACE).

The workstation is rebuilt as the trace had it (shape, profile, seed, probe), so the simulated
arm is the same arm; the stored joint angles are replayed without force control. A trace that
carries no outline (a contour brought in with ``parts import``) names the object on the
simulated table with --shape (and --place): the part the contour was learnt on, or a similar
one (the paper's deburring use). --shape also replaces a stored outline; over serial it is
refused (the part is wherever it stands).

Before the arm moves, the whole path (down beside the first point, every stored point, up and
back to SAFE) is checked against the safety envelope with the full tool pose: a contour that
would put the probe into the table or the turret is refused (exit 2). The force sensor is
biased at the safe height, and every set point is watched for force: a replay that presses on
something, jams or is interrupted (Ctrl-C, SIGTERM, SIGHUP) stops, backs off and lifts, prints
its JSON line and exits 1.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from forcetrace.commands.common import (SHAPE_OVER_SERIAL, add_db_option, add_place_option,
                                        add_workstation_options, is_serial, non_negative_int,
                                        open_workstation, print_summary)
from forcetrace.arm.kinematics import inverse, tool_pose
from forcetrace.arm.parking import park_path
from forcetrace.channel import MotionChannel
from forcetrace.contour import Contour
from forcetrace.errors import ForcetraceError, UsageError
from forcetrace.safety import GuardedWorkstation, check_path
from forcetrace.strictjson import dumps
from forcetrace.terminal.interrupts import Interrupts
from forcetrace.terminal.progress import CountProgress, add_quiet_option
from forcetrace.tracing.replay import RetraceResult, retrace
from forcetrace.units import newtons_to_ozf


CONTOUR_WATCH_EVERY = 2
"""Along the stored contour the force is read after every second point (see `retrace`)."""


UNKNOWN_PROFILE_AS = "ideal"
"""The profile a trace of unknown profile (made over serial devices, stored as null) is
retraced with: over serial only its probe radius is read, the same in every shipped profile."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `retrace` subcommand."""
    parser = subparsers.add_parser("retrace", help="replay a stored contour (RETRACE)")
    parser.add_argument("trace_id", type=non_negative_int, metavar="TRACE_ID")
    parser.add_argument("--shape", default=None, help="the object on the simulated table: a named "
                        "shape or a .json/.svg/.dxf outline file (default: the outline stored with "
                        "the trace; needed for an imported contour)")
    add_place_option(parser)
    add_workstation_options(parser)
    add_db_option(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    add_quiet_option(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Load the trace, rebuild its workstation, replay, report time and moves."""
    from forcetrace.shapes import shape_from_outline
    from forcetrace.store import Library
    from forcetrace.store.records import require_sound
    from forcetrace.tracing.config import PAPER_CONFIG

    with Library.open(args.db, readonly=True) as library:
        record = require_sound(library.trace(args.trace_id))
        contour = library.contour(args.trace_id)
    if len(contour) == 0:
        raise ForcetraceError(f"trace {args.trace_id} has no recorded points to retrace")
    if args.shape is None and not args.place.is_identity:
        raise UsageError("--place goes with --shape NAME|FILE (it places the simulated part)")
    shape = _retraced_shape(args, record) if args.shape is not None else (
        shape_from_outline(record.shape, record.outline_table_m) if record.outline_table_m else None)
    if shape is None and not is_serial(args):
        raise UsageError(f"trace {args.trace_id} carries no outline of its part (an imported "
                         "contour): give --shape NAME|FILE [--place DX,DY,DEG] to put the object "
                         "on the simulated table")
    _check_arm(args, record)
    safe = record.parameters.get("safe_p_base_m", PAPER_CONFIG.safe_p_base_m)
    with Interrupts() as interrupts, open_workstation(
            args, shape, profile=record.profile or UNKNOWN_PROFILE_AS, seed=record.seed or 0,
            probe=record.parameters.get("probe"), table_origin_m=record.table_origin_m) as ws, \
            CountProgress(f"retrace {args.trace_id}", total=len(contour), unit="moves",
                          quiet=args.quiet) as progress:
        summary = replay_stored(GuardedWorkstation(ws), contour, safe_p_base_m=safe,
                                should_abort=interrupts.should_abort, progress=progress)
    summary = {"trace_id": args.trace_id, **summary,
               "trace_sim_time_s": record.metrics.get("sim_time_s")}
    if interrupts.received is not None:
        summary["interrupted_by"] = interrupts.name
    _keep_with_trace(args.db, args.trace_id, summary)
    if args.json:
        sys.stdout.write(dumps(summary) + "\n")
    else:
        print_summary(f"retrace of trace {args.trace_id}", summary)
    return 0 if summary["completed"] else 1


def _check_arm(args: argparse.Namespace, record) -> None:
    """Joint angles recorded on one arm replay elsewhere on another: refuse an --arm other than
    the trace's (a trace stored before arms were data was made on the default arm, nnk).

    Raises:
        UsageError: naming both arms and what to give.
    """
    stored = (record.parameters or {}).get("arm")
    key = stored.get("key") if isinstance(stored, dict) else None
    if key is not None and key != args.arm.key:
        raise UsageError(f"trace {args.trace_id} was recorded on arm {key}; --arm names {args.arm.key}: "
                         f"give --arm with that arm's name or file (`forcetrace arms show`)")


def _retraced_shape(args: argparse.Namespace, record):
    """The --shape placed by --place for the simulator, checked within reach (exit 2 over
    serial: the real part is wherever it stands)."""
    from forcetrace.sim.part import load_placed_shape

    if is_serial(args):
        raise UsageError(SHAPE_OVER_SERIAL)
    return load_placed_shape(args.shape, args.place, profile=record.profile or UNKNOWN_PROFILE_AS,
                             probe=record.parameters.get("probe"), table_origin_m=record.table_origin_m,
                             geometry=args.arm.geometry)


def _keep_with_trace(db: str, trace_id: int, summary: dict) -> None:
    """Store the replay's summary as a ``retrace`` event of the trace (`forcetrace analyze`
    reads its time); a library that cannot take it is said on stderr, the replay stands."""
    from forcetrace.errors import StoreError
    from forcetrace.store import Library

    try:
        with Library.open(db) as library:
            library.add_event(trace_id, "retrace", t_s=float(summary.get("sim_time_s") or 0.0),
                              detail=dumps(summary))
    except StoreError as error:
        print(f"forcetrace: the retrace was not kept with trace {trace_id}: {error}", file=sys.stderr)


def replay_stored(ws, contour: Contour, *, safe_p_base_m, should_abort=None,
                  progress: CountProgress | None = None) -> dict:
    """Check the whole path, bias the sensor at the safe height, replay watched, stop safely.

    Args:
        ws: An open workstation whose arm is guarded (`forcetrace.safety.GuardedWorkstation`).
        contour: The stored contour (at least one point).
        safe_p_base_m: The SAFE position, (3,) [m] in the base frame.
        should_abort: Polled before each set point.
        progress: Told of each move of the replay (its total set to the path's length).

    Returns:
        The JSON-ready summary: moves, sim_time_s, completed, stopped_safely, message,
        max_force_oz.

    Raises:
        SafetyViolation: some set point of the path leaves the envelope (nothing moved).
    """
    from forcetrace.jobs.session import retrace_waypoints

    channel = MotionChannel(ws.arm, ws.sensor, geometry=ws.nominal_geometry)
    g, safe_z = ws.nominal_geometry, float(safe_p_base_m[2])
    lift = _lift_first(channel, safe_z)
    paths = retrace_waypoints(contour, safe_p_base_m, g, lift[-1] if len(lift) else channel.joints())
    path = np.vstack([lift, paths["approach_q_rad"], contour.q_rad, paths["lift_q_rad"]])
    check_path(ws.arm, path)  # the whole replay, full tool pose, before anything moves
    for q in lift:
        channel.send(q)
    _bias_if_needed(channel)
    channel.peak_n = 0.0
    on_move = None
    if progress is not None:
        progress.total = len(path) - len(lift)
        on_move = lambda: progress.step(t_s=ws.clock.now())  # noqa: E731
    result = retrace(channel, ws.clock, contour, should_abort=should_abort, watched=True,
                     watch_every=CONTOUR_WATCH_EVERY, on_move=on_move, **paths)
    peak_oz = float(newtons_to_ozf(channel.peak_n))
    summary = {"moves": result.moves, "sim_time_s": result.sim_time_s,
               "completed": result.completed, "stopped_safely": False,
               "message": result.message or "completed", "max_force_oz": peak_oz}
    if not result.completed:
        summary.update(_stopped(channel, result, safe_z, peak_oz=peak_oz))
    return summary


def _lift_first(channel: MotionChannel, safe_z_m: float) -> np.ndarray:
    """Set points straight up to the safe height if the probe is below it (the sensor is then
    biased with nothing on the probe), shape (k, 5) [rad]; none if it is already up there."""
    tip = tool_pose(channel.joints(), channel.geometry).tip_m
    if tip[2] >= safe_z_m - 1e-3:
        return np.zeros((0, 5))
    return inverse(park_path(tip, None, lift_z_m=safe_z_m), channel.geometry)


def _bias_if_needed(channel: MotionChannel) -> None:
    """Initialise and bias the sensor unless it already reads (the probe is at the safe height)."""
    if not channel.watch_armed:
        channel.sensor.initialise()
        channel.sensor.bias()


def _stopped(channel: MotionChannel, result: RetraceResult, safe_z_m: float, *,
             peak_oz: float) -> dict:
    """Stop safely after an early end; what to add to the summary."""
    report = channel.stop_safely(lift_z_m=safe_z_m, f_hint_n=result.f_stop_n)
    print(f"retrace stopped: {result.message}; {report.text}", file=sys.stderr)
    return {"stopped_safely": report.parked,
            "message": f"{result.message}; {report.text}",
            "max_force_oz": max(float(newtons_to_ozf(report.force_n)), peak_oz)}
