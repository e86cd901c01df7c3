"""`forcetrace analyze`: the paper's error kinds measured on a stored trace.

    forcetrace analyze TRACE_ID [--against TRACE_ID] [--truth NAME|FILE|none]
                       [--truth-place DX,DY,DEG] [--db FILE] [--json] [-o FILE.png]

Measures what the paper's "Analysis Of Results" discusses (`forcetrace.analysis.findings`):
x and y shrink, the broad distortion a rigid fit leaves, jaggedness beside force threshold x
compliance, chatter flips, and the retrace / trace workstation-time ratio (from the latest
retrace stored with the trace, or from the trace named by --against). It reads the truth
(the stored outline, or --truth) and moves nothing. Exit 0, or 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys

from forcetrace.commands.common import add_db_option, output_file, placement, print_summary
from forcetrace.commands.parts import open_existing, parse_trace_id, trace_id_argument
from forcetrace.errors import UsageError
from forcetrace.strictjson import dumps

RETRACE_EVENT = "retrace"
"""Event kind `forcetrace retrace` stores on the trace it replayed (detail: its JSON summary)."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `analyze` subcommand."""
    parser = subparsers.add_parser(
        "analyze", help="the paper's error kinds on a stored trace: shrink, distortion, jaggedness, chatter, time",
        description="Measure the paper's error kinds on a stored trace (reads the truth, moves nothing).")
    trace_id_argument(parser)
    parser.add_argument("--against", default=None, metavar="TRACE_ID",
                        help="a second stored trace: its workstation time over this trace's (e.g. "
                        "the improved algorithm's run of the same part)")
    parser.add_argument("--truth", metavar="NAME|FILE|none", default=None,
                        help="the outline to measure against (default: the one stored with the "
                        "trace; none: measure nothing that needs a truth)")
    parser.add_argument("--truth-place", type=placement, default=None, metavar="DX,DY,DEG",
                        help="where the --truth outline lies on the table (default 0,0,0)")
    add_db_option(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("-o", "--output", type=output_file(".png"), metavar="FILE.png",
                        help="write the analysis figure")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Load, measure, report (see the module doc)."""
    import numpy as np

    from forcetrace.analysis.findings import analyse
    from forcetrace.commands.common import refuse_overwrites
    from forcetrace.contour import TraceStatus
    from forcetrace.store.records import require_sound
    from forcetrace.tracing.config import PAPER_CONFIG

    trace_id = parse_trace_id(args.trace_id)
    against_id = None if args.against is None else parse_trace_id(args.against)
    if args.truth_place is not None and args.truth is None:
        raise UsageError("--truth-place goes with --truth NAME|FILE")
    refuse_overwrites({"-o": args.output}, db=args.db, inputs={"--truth": args.truth})
    with open_existing(args.db) as library:
        record = require_sound(library.trace(trace_id))
        contour = library.contour(trace_id)
        retrace = _latest_retrace(library.events(trace_id))
        against = None if against_id is None else require_sound(library.trace(against_id))
    outline = _outline(args, record)
    f_jam = float(record.parameters.get("f_jam_n", PAPER_CONFIG.f_jam_n))
    band = (0.5 * (float(record.parameters.get("f_contact_min_n", PAPER_CONFIG.f_contact_min_n)) + f_jam),
            f_jam)  # eq 71: the band's lower limit is half way from F_contact_min to F_jam
    findings, deviation = analyse(
        contour, outline, probe_radius_m=record.probe_radius_m, band_n=band,
        stiffness_n_per_mm=_number(record.metrics.get("stiffness_n_per_mm")),
        closed=record.status is TraceStatus.COMPLETE)
    trace_time = _number(record.metrics.get("sim_time_s"))
    retrace_time = None if retrace is None else _number(retrace.get("sim_time_s"))
    against_time = None if against is None else _number(against.metrics.get("sim_time_s"))
    figures = {"trace_id": trace_id, "algorithm": record.algorithm, "profile": record.profile,
               "probe": record.parameters.get("probe"), "trace_status": str(record.status),
               "truth": _truth_name(args, outline), **findings.as_json(),
               "trace_time_s": trace_time, "retrace_time_s": retrace_time,
               "retrace_time_ratio": _ratio(retrace_time, trace_time),
               "against": against_id, "against_algorithm": None if against is None else against.algorithm,
               "against_time_s": against_time, "against_time_ratio": _ratio(against_time, trace_time)}
    if args.json:
        sys.stdout.write(dumps(figures) + "\n")
    else:
        print_summary(f"analysis of trace {trace_id}", figures)
    if args.output:
        from forcetrace.analysis.chart import analysis_figure
        from forcetrace.commands.common import wrote

        force = np.linalg.norm(contour.f_base_n, axis=1)
        figure = analysis_figure(findings, deviation, force, band_n=band,
                                 title=f"trace {trace_id}: {record.shape}, {record.profile} profile, "
                                 f"{record.algorithm} algorithm")
        figure.savefig(args.output, dpi=110)
        wrote(args.output, f"analysis figure of trace {trace_id}")
    return 0


def _outline(args: argparse.Namespace, record):
    """The true outline in the base frame [m]: --truth placed on the trace's table, the stored
    outline, or None (--truth none, or nothing stored)."""
    if args.truth is None:
        return record.outline_base()
    if args.truth.lower() == "none":
        return None
    from forcetrace.commands.common import resolve_truth
    from forcetrace.shapes import NO_PLACEMENT, load_shape, place

    known = place(load_shape(args.truth), args.truth_place or NO_PLACEMENT)
    return resolve_truth(known, record.table_origin_m).outline_base


def _truth_name(args: argparse.Namespace, outline) -> str | None:
    if outline is None:
        return None
    return args.truth if args.truth is not None else "stored outline"


def _latest_retrace(events) -> dict | None:
    """The JSON summary of the latest completed retrace stored with the trace, or None."""
    for event in reversed(events):
        if event.kind != RETRACE_EVENT:
            continue
        try:
            summary = json.loads(event.detail)
        except ValueError:
            continue
        if isinstance(summary, dict) and summary.get("completed"):
            return summary
    return None


def _number(value) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or not b else a / b
