"""`forcetrace trace`: learn an object's outline by touch.

    forcetrace trace [--shape NAME|FILE [--place DX,DY,DEG]] [--start X,Y [--toward DX,DY]]
                     [--truth NAME|FILE|none [--truth-place DX,DY,DEG]]
                     [--profile ideal|paper] [--seed N] [--algorithm NAME|PATH.py:FACTORY|MODULE:FACTORY]
                     [--probe compliant|stiff] [--robot sim|serial:PORT --sensor serial:PORT]
                     [--db FILE] [--plot FILE.png] [--video FILE.gif|mp4] [--view] [--json]
                     [--faults dropout,spike,stuck,lockup,slip,serial-noise] [--progress]
                     [--camera overview|top|side|closeup] [--size WxH] [--quiet]

--shape names the object on the *simulated* table (required there, refused over serial);
--place puts it on the table. The trace starts where the operator says (--start, base frame
[m], approaching along --toward, default towards the force-table origin) or, without --start,
where a search of the force table touches the object (`forcetrace.tracing.search`). --truth gives an
outline to measure against (default in the simulator: the simulated object as placed); without
one every accuracy figure is null. Exit 0: the trace closed; 1: it ran but did not close
(failed, aborted, stopped safely, nothing found; the JSON line is still printed); 2: bad input.

Stores the contour in the part library (every point committed as it is recorded) and prints a
summary; with --json one strict JSON object on the last stdout line. --faults injects faults into
the simulated workstation (`forcetrace.sim.faults`, seeded by --seed); --progress prints one JSON
line {"progress": {...}} on stdout, flushed, after each point is committed to the library,
written by a thread of its own (a reader that stalls never holds the probe on the part: past
4096 waiting lines new ones are dropped and the count is said on stderr); if stdout is closed (``trace --progress | head -1``) the trace is aborted, the arm backed off and
lifted, and the command ends quietly. On a terminal a live progress line is drawn on stderr
(`forcetrace.terminal.progress`; --quiet leaves it out). --camera and --size set the view of --video
(default: the close-up, following the probe) and of --view (default: the overview).
"""

from __future__ import annotations

import argparse
import sys

from collections.abc import Callable
from contextlib import ExitStack
from typing import TYPE_CHECKING

from forcetrace.commands.common import (StdoutWatch, add_algorithm_option, chosen_algorithm, add_db_option, add_place_option,
                                        add_profile_options, add_truth_options,
                                        add_workstation_options, check_object_options, is_serial,
                                        open_workstation, output_file,
                                        positive_int, print_summary, refuse_overwrites,
                                        resolve_truth, truth_shape, wrote, xy_direction, xy_pair)
from forcetrace.commands.render import add_camera_options
from forcetrace.contour import TraceStatus
from forcetrace.errors import TraceFailed, UsageError
from forcetrace.sim.part import load_placed_shape
from forcetrace.strictjson import dumps
from forcetrace.terminal.interrupts import Interrupts
from forcetrace.terminal.progress import LineWriter, TraceProgress, add_quiet_option
from forcetrace.tracing.ending import parked_figures

if TYPE_CHECKING:
    from forcetrace.tracing.pipeline import TraceOutcome

def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `trace` subcommand."""
    parser = subparsers.add_parser("trace", help="trace an object's contour by touch (TRACE)")
    parser.add_argument("--shape", default=None, help="the object on the simulated table: a named "
                        "shape or a .json/.svg/.dxf outline file (required with --robot sim; "
                        "refused over serial)")
    parser.add_argument("--layer", default=None, metavar="NAME",
                        help="DXF files: the layer whose first closed entity is the outline")
    add_place_option(parser)
    parser.add_argument("--start", type=xy_pair, default=None, metavar="X,Y",
                        help="start the approach here, base frame [m], at tracing height "
                        "(default: search the force table)")
    parser.add_argument("--toward", type=xy_direction, default=None, metavar="DX,DY",
                        help="approach direction with --start (default: towards the table origin)")
    add_truth_options(parser)
    add_profile_options(parser)
    add_algorithm_option(parser)
    parser.add_argument("--probe", choices=("compliant", "stiff"), default=None,
                        help="probe type (default: the profile's)")
    add_workstation_options(parser)
    add_db_option(parser)
    parser.add_argument("--plot", metavar="FILE.png", type=output_file(".png", ".svg", ".pdf"),
                        help="write the outline plot here")
    parser.add_argument("--video", metavar="FILE.gif|FILE.mp4", type=output_file(".gif", ".mp4"),
                        help="write a video of the trace")
    parser.add_argument("--video-every", type=positive_int, default=5, metavar="N",
                        help="one video frame every N recorded points (default 5)")
    parser.add_argument("--view", action="store_true",
                        help="show the trace live in MuJoCo's viewer (needs a display)")
    add_camera_options(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    parser.add_argument("--faults", type=_fault_list, default=(), metavar="LIST",
                        help="inject faults, comma-separated: dropout,spike,stuck,lockup,slip,"
                        "serial-noise (simulated workstation only)")
    parser.add_argument("--progress", action="store_true",
                        help="print one JSON line per point on stdout after it is committed")
    add_quiet_option(parser)
    parser.set_defaults(run=run)


def _fault_list(text: str) -> tuple[str, ...]:
    """argparse type: --faults LIST (one-line usage error for an unknown name)."""
    from forcetrace.sim.faults import parse_faults

    try:
        return parse_faults(text)
    except UsageError as error:
        raise argparse.ArgumentTypeError(str(error).removeprefix("--faults: ")) from None


def run(args: argparse.Namespace) -> int:
    """Trace on the chosen workstation, store, measure, report."""
    from functools import partial

    from forcetrace.algorithms import arm_key_for
    from forcetrace.algorithms import build_for_arm
    from forcetrace.evaluation.metrics import score_outcome
    from forcetrace.jobs.session import trace_and_store
    from forcetrace.store import Library
    from forcetrace.tracing.approach import approach_from
    from forcetrace.tracing.config import PAPER_CONFIG
    from forcetrace.tracing.runner import check_tall_enough

    check_object_options(args)
    if args.toward is not None and args.start is None:
        raise UsageError("--toward goes with --start X,Y")
    if args.toward is not None and args.toward == (0.0, 0.0):
        raise UsageError("--toward must be a non-zero direction DX,DY")
    refuse_overwrites({"--plot": args.plot, "--video": args.video}, db=args.db,
                      inputs={"--shape": args.shape, "--truth": args.truth})
    shape = None if args.shape is None else load_placed_shape(
        args.shape, args.place, profile=args.profile, probe=args.probe, layer=args.layer,
        geometry=args.arm.geometry)
    known = truth_shape(args, shape)
    config = PAPER_CONFIG
    if args.probe == "stiff":  # the first touch of a hard probe must stay under the jam
        from forcetrace.tracing.chatter import for_hard_probe

        config = for_hard_probe(config)
    stdout = StdoutWatch()
    with ExitStack() as stack:
        interrupts = stack.enter_context(Interrupts())  # SIGINT/TERM/HUP: stop, back off, lift
        library = stack.enter_context(Library.open(args.db))
        ws = stack.enter_context(open_workstation(args, shape, profile=args.profile, seed=args.seed,
                                                  probe=args.probe))
        ws, injected = _with_faults(stack, ws, args)
        if shape is not None:  # a simulated part lower than the probe: exit 2 before it moves
            check_tall_enough(shape.height_m, ws.probe_radius_m, config=config)
        truth = resolve_truth(known, ws.table_origin_m)
        approach = None if args.start is None else approach_from(
            args.start, args.toward, table_origin_m=ws.table_origin_m)
        algorithm, calibration_id = build_for_arm(
            chosen_algorithm(args), library, arm_key=arm_key_for(args.robot, args.profile, args.seed, args.arm),
            geometry=ws.nominal_geometry, config=config)
        watchers, video = _watchers(stack, ws, args)
        label = shape.name if shape is not None else "the part on the table"
        progress = stack.enter_context(TraceProgress(f"trace {label}", quiet=args.quiet))
        lines = stack.enter_context(LineWriter(stdout.write)) if args.progress else None
        try:
            outcome = trace_and_store(
                ws, library, approach=approach, algorithm=algorithm, config=config,
                profile=None if is_serial(args) else args.profile,  # over serial: unknown (null)
                probe=args.probe, seed=args.seed,
                shape=shape.name if shape is not None else (truth.name if truth else None),
                outline_table_m=truth.vertices_table_m() if truth else None,
                on_point=_sinks(_progress(lines), progress.on_point), on_recorded=watchers,
                should_abort=lambda: interrupts.should_abort() or stdout.is_closed(),
                measure=partial(score_outcome, truth=truth, probe_radius_m=ws.probe_radius_m),
                faults_injected=injected if args.faults else None,
                calibration_id=calibration_id, arm=args.arm.record())
        except TraceFailed as error:
            return _trace_failed(args, error, ws, config)
        _check_stop(outcome, ws, config, interrupts)
    if lines is not None and lines.dropped:
        print(f"forcetrace: warning: {lines.dropped} progress lines dropped (stdout's reader fell "
              "behind)", file=sys.stderr)
    if video is not None and video.written is not None:
        wrote(video.written, f"video of trace {outcome.trace_id}, {video.frames} frames")
    outcome.metrics["algorithm"] = algorithm.name
    if calibration_id is not None or algorithm.name == "improved":
        outcome.metrics["calibration_id"] = calibration_id
    if args.faults:
        outcome.metrics["faults_injected"] = dict(sorted(injected.items()))
    _report(args, outcome, ws)
    if args.plot and outcome.trace_id is not None:
        _plot(args.plot, args.db, outcome.trace_id)
    return 0 if outcome.result.contour.status is TraceStatus.COMPLETE else 1


def _trace_failed(args: argparse.Namespace, error: TraceFailed, ws, config) -> int:
    """Exit 1 with the JSON line (and the reason on stderr) when the part library or the
    workstation failed mid-trace: the arm moved, so it is a trace that did not finish, not bad
    input; ``stopped_safely`` says whether the arm answers, lifted and unloaded."""
    print(f"forcetrace: error: {error}", file=sys.stderr)
    summary = {"trace_id": error.trace_id, "closed": False, "status": TraceStatus.ABORTED.value,
               "points": error.points, "message": str(error), **parked_figures(ws, config, ended_early=True)}
    if args.json:
        print(dumps(summary), flush=True)
    return 1


def _check_stop(outcome: TraceOutcome, ws, config, interrupts: Interrupts) -> None:
    """``parked`` and ``stopped_safely`` as measured (`forcetrace.tracing.ending.parked_figures`)."""
    ended_early = outcome.result.contour.status is not TraceStatus.COMPLETE
    outcome.metrics.update(parked_figures(ws, config, ended_early=ended_early))
    if interrupts.received is not None:
        outcome.metrics["interrupted_by"] = interrupts.name


def _parked(ws, config) -> bool:
    """Whether the arm now answers, stands at SAFE's height and nothing presses on the probe."""
    from forcetrace.channel import MotionChannel

    return MotionChannel.of(ws).is_parked(lift_z_m=config.safe_p_base_m[2])


def _with_faults(stack: ExitStack, ws, args):
    """The workstation with --faults injected (behind the serial emulator for serial-noise)."""
    from forcetrace.sim.faults import with_faults

    return stack.enter_context(with_faults(ws, args.faults, seed=args.seed))


def _progress(lines: LineWriter | None) -> Callable | None:
    """With --progress, a point sink printing {"progress": {...}} per committed point, flushed,
    by the writer thread of `lines` (a stalled reader never holds the arm on the part; the
    writer's `StdoutWatch` notes a closed pipe instead of raising)."""
    if lines is None:
        return None
    count = iter(range(1, 1 << 62))

    def report(point) -> None:
        line = {"point": next(count), "t_s": float(point.t_s),
                "p_base_m": [float(v) for v in point.p_base_m]}
        lines.put(dumps({"progress": line}) + "\n")
    return report


def _sinks(*sinks: Callable | None) -> Callable | None:
    """One point sink calling each given one in turn (None if there are none)."""
    chosen = [sink for sink in sinks if sink is not None]
    if not chosen:
        return None
    return lambda point: [sink(point) for sink in chosen]


def _watchers(stack: ExitStack, ws, args):
    """Point sinks for --video and --view (simulated workstation only), or None; and the
    VideoRecorder (None without --video)."""
    if not (args.video or args.view):
        return None, None
    if ws.scene is None:
        raise UsageError("--video and --view need the simulated workstation (--robot sim)")
    from forcetrace.render import LiveViewer, VideoRecorder
    from forcetrace.render.offscreen import parse_size
    from forcetrace.render.video import DEFAULT_VIDEO_CAMERA, DEFAULT_VIDEO_SIZE

    size = parse_size(args.size) if args.size else None
    sinks, video = [], None
    if args.video:
        video = stack.enter_context(VideoRecorder(
            ws.scene, args.video, every=args.video_every, camera=args.camera or DEFAULT_VIDEO_CAMERA,
            size=size or DEFAULT_VIDEO_SIZE, quiet=args.quiet))
        sinks.append(video.on_point)
    if args.view:
        sinks.append(stack.enter_context(LiveViewer(ws.scene, camera=args.camera)).on_point)
    return (lambda point: [sink(point) for sink in sinks]), video


def _report(args, outcome: TraceOutcome, ws) -> None:
    summary = {
        "trace_id": outcome.trace_id,
        **outcome.metrics,
        "points": len(outcome.result.contour),
        "probe_radius_m": ws.probe_radius_m,
        "table_origin_m": [float(v) for v in ws.table_origin_m],
    }
    if args.json:
        sys.stdout.write(dumps(summary) + "\n")
    else:
        print_summary(f"trace {outcome.trace_id} of {args.shape or 'the part on the table'} "
                      f"({args.profile})", summary)


def _plot(path: str, db: str, trace_id: int) -> None:
    """Write the stored trace's plots (all kinds in one figure)."""
    from forcetrace.commands.plot import stored_figure
    from forcetrace.store import Library

    with Library.open(db, readonly=True) as library:
        stored_figure(library, trace_id, "all").savefig(path, dpi=110)
    wrote(path, f"plot of trace {trace_id}")
