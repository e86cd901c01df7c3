"""`forcetrace retrace TRACE_ID [--robot sim|serial:PORT --sensor serial:PORT] [--db FILE] [--json]`: replay a stored contour (RETRACE).

The workstation is rebuilt as the trace had it (shape, profile, seed, probe), so the simulated
arm is the same arm; the stored joint angles are replayed without force control.
"""

from __future__ import annotations

import argparse
import sys

from forcetrace.strictjson import dumps
from forcetrace.commands.common import (add_db_option, add_workstation_options, non_negative_int,
                                        open_workstation, print_summary)
from forcetrace.errors import ForcetraceError
from forcetrace.progress import CountProgress, add_quiet_option
from forcetrace.retrace import retrace
from forcetrace.session import retrace_waypoints
from forcetrace.trace import PAPER_CONFIG


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `retrace` subcommand."""
    parser = subparsers.add_parser("retrace", help="replay a stored contour (RETRACE)")
    parser.add_argument("trace_id", type=non_negative_int, metavar="TRACE_ID")
    add_workstation_options(parser)
    add_db_option(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    add_quiet_option(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Load the trace, rebuild its workstation, replay, report time and moves."""
    from forcetrace.safety import GuardedWorkstation
    from forcetrace.shapes import shape_from_outline
    from forcetrace.store import Library

    with Library.open(args.db, readonly=True) as library:
        record, contour = library.trace(args.trace_id), library.contour(args.trace_id)
    if len(contour) == 0:
        raise ForcetraceError(f"trace {args.trace_id} has no recorded points to retrace")
    shape = shape_from_outline(record.shape, record.outline_table_m)
    with open_workstation(args, shape, profile=record.profile, seed=record.seed or 0,
                          probe=record.parameters.get("probe"),
                          table_origin_m=record.table_origin_m) as ws:
        safe = record.parameters.get("safe_p_base_m", PAPER_CONFIG.safe_p_base_m)
        paths = retrace_waypoints(contour, safe, ws.nominal_geometry, ws.arm.joints())
        moves = len(paths["approach_q_rad"]) + len(contour) + len(paths["lift_q_rad"])
        with CountProgress(f"retrace {args.trace_id}", total=moves, unit="moves",
                           quiet=args.quiet) as progress:
            arm = _Counted(GuardedWorkstation(ws).arm, lambda: progress.step(t_s=ws.clock.now()))
            result = retrace(arm, ws.clock, contour, **paths)
    summary = {"trace_id": args.trace_id, "moves": result.moves, "sim_time_s": result.sim_time_s,
               "completed": result.completed, "trace_sim_time_s": record.metrics.get("sim_time_s")}
    if args.json:
        sys.stdout.write(dumps(summary) + "\n")
    else:
        print_summary(f"retrace of trace {args.trace_id}", summary)
    return 0


class _Counted:
    """An arm whose every move (after it is done) calls `then`, e.g. a progress step; joints and
    reset are the wrapped arm's."""

    def __init__(self, arm, then):
        self._arm, self._then = arm, then

    def move(self, q) -> None:
        """Move, then report."""
        self._arm.move(q)
        self._then()

    def joints(self):
        """The wrapped arm's joint reading [rad]."""
        return self._arm.joints()

    def reset(self) -> None:
        """Reset the wrapped arm."""
        self._arm.reset()
