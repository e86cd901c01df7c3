"""`forcetrace trace`: learn an object's outline by touch on the simulated workstation.

    forcetrace trace --shape NAME|FILE [--profile ideal|paper] [--seed N] [--algorithm paper|improved]
                     [--probe compliant|stiff] [--robot sim|serial:PORT --sensor serial:PORT]
                     [--db FILE] [--plot FILE.png] [--video FILE.gif|mp4] [--view] [--json]
                     [--faults dropout,spike,stuck,lockup,slip,serial-noise] [--progress]

Stores the contour in the part library (every point committed as it is recorded) and prints a
summary; with --json one JSON object on the last stdout line. --faults injects faults into the
simulated workstation (`forcetrace.sim.faults`, seeded by --seed); --progress prints one JSON
line {"progress": {...}} on stdout, flushed, after each point is committed to the library.
"""

from __future__ import annotations

import argparse
import sys

from collections.abc import Callable
from contextlib import ExitStack

from forcetrace.commands.common import (add_db_option, add_place_option, add_profile_options,
                                        add_workstation_options, load_placed_shape, open_workstation,
                                        output_file, positive_int, print_summary, refuse_overwrites)
from forcetrace.errors import UsageError
from forcetrace.runner import TraceOutcome
from forcetrace.session import trace_and_store
from forcetrace.strictjson import dumps
from forcetrace.trace import PAPER_CONFIG

ALGORITHMS = ("paper", "improved")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `trace` subcommand."""
    parser = subparsers.add_parser("trace", help="trace an object's contour by touch (TRACE)")
    parser.add_argument("--shape", required=True, help="a named shape or a .json/.svg/.dxf outline file")
    parser.add_argument("--layer", default=None, metavar="NAME",
                        help="DXF files: the layer whose first closed entity is the outline")
    add_place_option(parser)
    add_profile_options(parser)
    parser.add_argument("--algorithm", default="paper", choices=ALGORITHMS, help="tracing algorithm")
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
    parser.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    parser.add_argument("--faults", type=_fault_list, default=(), metavar="LIST",
                        help="inject faults, comma-separated: dropout,spike,stuck,lockup,slip,"
                        "serial-noise (simulated workstation only)")
    parser.add_argument("--progress", action="store_true",
                        help="print one JSON line per point on stdout after it is committed")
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
    from forcetrace.store import Library

    refuse_overwrites({"--plot": args.plot, "--video": args.video}, db=args.db,
                      inputs={"--shape": args.shape})
    shape = load_placed_shape(args.shape, args.place, profile=args.profile, probe=args.probe,
                              layer=args.layer)
    config = PAPER_CONFIG
    with ExitStack() as stack:
        library = stack.enter_context(Library.open(args.db))
        ws = stack.enter_context(open_workstation(args, shape, profile=args.profile, seed=args.seed,
                                                  probe=args.probe))
        ws, injected = _with_faults(stack, ws, args)
        outline_base = shape.placed(ws.table_origin_m)
        runner, used = _runner(args, library, ws)
        outcome = trace_and_store(ws, library, shape=shape, outline_base=outline_base,
                                  config=config, profile=args.profile, algorithm=args.algorithm,
                                  probe=args.probe, seed=args.seed,
                                  on_point=_sinks(_watchers(stack, ws, args), _progress(args)),
                                  runner=runner, faults_injected=injected if args.faults else None,
                                  calibration_id=used.get("calibration_id"))
    outcome.metrics.update(used)
    if args.faults:
        outcome.metrics["faults_injected"] = dict(sorted(injected.items()))
    _report(args, outcome, ws)
    if args.plot:
        _plot(args.plot, outcome, outline_base, ws.probe_radius_m)
    return 0


def _runner(args, library, ws):
    """The run function of --algorithm and what it used: the paper's `run_trace`, or the
    improved tracer with the newest calibration in the library for this arm (``calibration_id``
    in the JSON; None if the arm has none)."""
    if args.algorithm == "paper":
        from forcetrace.runner import run_trace

        return run_trace, {}
    from forcetrace.improved.run import arm_key_for, library_runner

    key = arm_key_for(args.robot, args.profile, args.seed)
    return library_runner(library, key=key, nominal=ws.nominal_geometry)


def _with_faults(stack: ExitStack, ws, args):
    """The workstation with --faults injected (behind the serial emulator for serial-noise)."""
    from forcetrace.sim.faults import with_faults

    return stack.enter_context(with_faults(ws, args.faults, seed=args.seed))


def _progress(args) -> Callable | None:
    """With --progress, a point sink printing {"progress": {...}} per committed point, flushed."""
    if not args.progress:
        return None
    count = iter(range(1, 1 << 62))

    def report(point) -> None:
        line = {"point": next(count), "t_s": float(point.t_s),
                "p_base_m": [float(v) for v in point.p_base_m]}
        sys.stdout.write(dumps({"progress": line}) + "\n")
        sys.stdout.flush()
    return report


def _sinks(*sinks: Callable | None) -> Callable | None:
    """One point sink calling each given one in turn (None if there are none)."""
    chosen = [sink for sink in sinks if sink is not None]
    if not chosen:
        return None
    return lambda point: [sink(point) for sink in chosen]


def _watchers(stack: ExitStack, ws, args) -> Callable | None:
    """Point sinks for --video and --view (simulated workstation only), or None."""
    if not (args.video or args.view):
        return None
    if ws.scene is None:
        raise UsageError("--video and --view need the simulated workstation (--robot sim)")
    from forcetrace.render import LiveViewer, VideoRecorder

    sinks = []
    if args.video:
        sinks.append(stack.enter_context(VideoRecorder(ws.scene, args.video, every=args.video_every)).on_point)
    if args.view:
        sinks.append(stack.enter_context(LiveViewer(ws.scene)).on_point)
    return lambda point: [sink(point) for sink in sinks]


def _report(args, outcome: TraceOutcome, ws) -> None:
    summary = {
        "trace_id": outcome.trace_id,
        "points": len(outcome.result.contour),
        **outcome.metrics,
        "probe_radius_m": ws.probe_radius_m,
        "table_origin_m": [float(v) for v in ws.table_origin_m],
    }
    if args.json:
        sys.stdout.write(dumps(summary) + "\n")
    else:
        print_summary(f"trace {outcome.trace_id} of {args.shape} ({args.profile})", summary)


def _plot(path: str, outcome: TraceOutcome, outline_base, probe_radius_m: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from forcetrace.plot.combined import trace_figure

    figure = trace_figure("all", outcome.result.contour, outline_base, probe_radius_m)
    figure.savefig(path, dpi=110)
    print(f"wrote {path}", file=sys.stderr)
