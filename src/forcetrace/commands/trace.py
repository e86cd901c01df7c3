"""`forcetrace trace`: learn an object's outline by touch on the simulated workstation.

    forcetrace trace --shape NAME|FILE [--profile ideal|paper] [--seed N] [--algorithm paper]
                     [--probe compliant|stiff] [--robot sim|serial:PORT --sensor serial:PORT]
                     [--db FILE] [--plot FILE.png] [--video FILE.gif|mp4] [--view] [--json]

Stores the contour in the part library (every point committed as it is recorded) and prints a
summary; with --json one JSON object on the last stdout line.
"""

from __future__ import annotations

import argparse
import json
import sys

from collections.abc import Callable
from contextlib import ExitStack

from forcetrace.commands.common import (add_db_option, add_workstation_options, non_negative_int,
                                        open_workstation, positive_int, print_summary)
from forcetrace.errors import UsageError
from forcetrace.runner import TraceOutcome
from forcetrace.session import trace_and_store
from forcetrace.trace import PAPER_CONFIG

ALGORITHMS = ("paper",)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `trace` subcommand."""
    parser = subparsers.add_parser("trace", help="trace an object's contour by touch (TRACE)")
    parser.add_argument("--shape", required=True, help="a named shape or a .json/.svg outline file")
    parser.add_argument("--profile", default="ideal", choices=("ideal", "paper"),
                        help="simulated workstation conditions (default ideal)")
    parser.add_argument("--seed", type=non_negative_int, default=0,
                        help="seed of noise and parametric errors (default 0)")
    parser.add_argument("--algorithm", default="paper", choices=ALGORITHMS, help="tracing algorithm")
    parser.add_argument("--probe", choices=("compliant", "stiff"), default=None,
                        help="probe type (default: the profile's)")
    add_workstation_options(parser)
    add_db_option(parser)
    parser.add_argument("--plot", metavar="FILE.png", help="write the outline plot here")
    parser.add_argument("--video", metavar="FILE.gif|FILE.mp4", help="write a video of the trace")
    parser.add_argument("--video-every", type=positive_int, default=5, metavar="N",
                        help="one video frame every N recorded points (default 5)")
    parser.add_argument("--view", action="store_true",
                        help="show the trace live in MuJoCo's viewer (needs a display)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Trace on the chosen workstation, store, measure, report."""
    from forcetrace.shapes import load_shape
    from forcetrace.store import Library

    shape = load_shape(args.shape)
    config = PAPER_CONFIG
    with ExitStack() as stack:
        library = stack.enter_context(Library.open(args.db))
        ws = stack.enter_context(open_workstation(args, shape, profile=args.profile, seed=args.seed,
                                                  probe=args.probe))
        outline_base = shape.placed(ws.table_origin_m)
        outcome = trace_and_store(ws, library, shape=shape, outline_base=outline_base,
                                  config=config, profile=args.profile, algorithm=args.algorithm,
                                  probe=args.probe, seed=args.seed,
                                  on_point=_watchers(stack, ws, args))
    _report(args, outcome, ws)
    if args.plot:
        _plot(args.plot, outcome, outline_base, ws.probe_radius_m)
    return 0


def _watchers(stack: ExitStack, ws, args) -> Callable | None:
    """Point sinks for --video and --view (simulated workstation only), or None."""
    if not (args.video or args.view):
        return None
    if not hasattr(ws, "model"):
        raise UsageError("--video and --view need the simulated workstation (--robot sim)")
    from forcetrace.render import LiveViewer, VideoRecorder

    sinks = []
    if args.video:
        sinks.append(stack.enter_context(VideoRecorder(ws, args.video, every=args.video_every)).on_point)
    if args.view:
        sinks.append(stack.enter_context(LiveViewer(ws)).on_point)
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
        sys.stdout.write(json.dumps(summary) + "\n")
    else:
        print_summary(f"trace {outcome.trace_id} of {args.shape} ({args.profile})", summary)


def _plot(path: str, outcome: TraceOutcome, outline_base, probe_radius_m: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from forcetrace.plot.combined import trace_figure

    figure = trace_figure("all", outcome.result.contour, outline_base, probe_radius_m)
    figure.savefig(path, dpi=110)
    print(f"wrote {path}", file=sys.stderr)
