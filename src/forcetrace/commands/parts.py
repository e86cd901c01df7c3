"""`forcetrace parts list|show|export|import|assign|delete`: the part library on the command line.

    forcetrace parts import FILE.csv [--db FILE] [--json]
    forcetrace parts delete TRACE_ID [--db FILE] [--yes]

Names stored in the library are printed with control characters escaped; a damaged row is
listed as damaged; JSON output is strict (null for what has no value).
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from forcetrace.commands.common import MAX_INT, add_arm_option, add_db_option, printable, refuse_overwrites, wrote
from forcetrace.contour import Contour, TraceStatus
from forcetrace.errors import StoreError, UsageError
from forcetrace.store import Library, TraceRecord, export_csv, export_svg
from forcetrace.store.records import require_sound
from forcetrace.strictjson import dumps

if TYPE_CHECKING:  # annotations only (building the parser loads no shapely)
    from shapely.geometry import Polygon


def trace_id_argument(parser: argparse.ArgumentParser) -> None:
    """The positional TRACE_ID, checked by ``parse_trace_id`` (one-line error, exit 2)."""
    parser.add_argument("trace_id", metavar="TRACE_ID", help="trace id (see `forcetrace parts list`)")


def parse_trace_id(text: str) -> int:
    """A trace id typed by the user: a positive whole number (`forcetrace.inputs.numeric`)."""
    from forcetrace.inputs.numeric import whole_number

    value = whole_number(text.strip()) if isinstance(text, str) and len(text) <= 64 else None
    if value is None:
        raise UsageError(f"trace id must be a whole number like 3, got {text!r}")
    if not 1 <= value <= MAX_INT:
        raise UsageError(f"trace id must be from 1 to {MAX_INT}, got {text}")
    return value


def open_existing(path: str | Path, *, readonly: bool = True) -> Library:
    """Open a part library that must already exist (never creates an empty one)."""
    if not Path(path).exists():
        raise StoreError(f"{path}: no such part library (run `forcetrace trace` first or give "
                         "--db FILE)")
    return Library.open(path, readonly=readonly)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `parts` subcommand and its actions."""
    parser = subparsers.add_parser(
        "parts", help="list, show, export, compare, assign (group under a part) or delete stored traces")
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    listing = actions.add_parser("list", help="table of the stored traces")
    listing.add_argument("--part", help="only the traces of this part")
    show = actions.add_parser("show", help="one trace's metadata, metrics and events")
    export = actions.add_parser("export", help="write a trace's points as CSV and/or SVG")
    export.add_argument("--csv", metavar="OUT", help="CSV file (x_m,y_m,z_m,q1_rad..q5_rad,fx_n,fy_n,fz_n,t_s)")
    export.add_argument("--svg", metavar="OUT", help="SVG file (top view in mm, with the true outline)")
    add_dxf_export_options(export)
    compare = add_compare_action(actions)
    assign = actions.add_parser("assign", help="group a trace under a named part")
    delete = actions.add_parser("delete", help="delete a trace with its points and events")
    delete.add_argument("--yes", action="store_true",
                        help="do not ask for confirmation (a terminal is asked by default)")
    importing = actions.add_parser("import", help="store an exported CSV as a new trace")
    importing.add_argument("csv_file", metavar="FILE.csv", help="a CSV written by parts export")
    add_arm_option(importing)
    for action in (show, export, assign, delete):
        trace_id_argument(action)
    assign.add_argument("part", metavar="PART", help="part name")
    for action, run in ((listing, run_list), (show, run_show), (export, run_export),
                        (compare, run_compare), (assign, run_assign), (delete, run_delete),
                        (importing, run_import)):
        add_db_option(action)
        action.set_defaults(run=run)
    for action in (listing, show, importing):
        action.add_argument("--json", action="store_true", help="print JSON instead of a table")


def run_list(args: argparse.Namespace) -> int:
    """Print the traces as a table (or a JSON array)."""
    with open_existing(args.db) as library:
        records = library.traces(part=args.part)
    if args.json:
        print(dumps([record.to_json() for record in records]))
    elif not records:
        print(f"no traces in {args.db}")
    else:
        _console().print(_trace_table(records, title=str(args.db)))
    return 0


def run_show(args: argparse.Namespace) -> int:
    """Print one trace's metadata, metrics and events."""
    trace_id = parse_trace_id(args.trace_id)
    with open_existing(args.db) as library:
        record, events = library.trace(trace_id), library.events(trace_id)
    if args.json:
        data = record.to_json()
        data["events"] = [{"kind": e.kind, "t_s": e.t_s, "detail": e.detail} for e in events]
        print(dumps(data))
        return 0
    console = _console()
    if record.damage:
        console.print(f"trace {record.trace_id} is damaged: {printable(record.damage)}",
                      markup=False)
    console.print(_metadata_table(record))
    if record.metrics:
        console.print(_mapping_table("metrics", record.metrics))
    counts = Counter(event.kind for event in events)
    console.print(_mapping_table("events", dict(sorted(counts.items()))) if counts else "no events")
    return 0


def run_export(args: argparse.Namespace) -> int:
    """Write a trace's points to --csv, --svg and/or --dxf."""
    trace_id = parse_trace_id(args.trace_id)
    if not (args.csv or args.svg or args.dxf):
        raise UsageError("parts export needs --csv OUT, --svg OUT and/or --dxf OUT")
    if args.fit_lines_arcs is not None and not args.dxf:
        raise UsageError("--fit-lines-arcs needs --dxf OUT (the lines and arcs go into the DXF)")
    refuse_overwrites({"--csv": args.csv, "--svg": args.svg, "--dxf": args.dxf}, db=args.db)
    with open_existing(args.db) as library:
        record = require_sound(library.trace(trace_id))
        contour = library.contour(trace_id)
    if args.csv:
        export_csv(contour, args.csv)
        wrote(args.csv, f"{len(contour)} points of trace {trace_id}")
    estimated = estimated_outline_base(contour, record.probe_radius_m)
    if args.svg:
        export_svg(contour, args.svg, outline_base=_truth_base(record), estimated_base=estimated)
        wrote(args.svg, f"top view of trace {trace_id}")
    if args.dxf:
        _export_dxf(args, trace_id, contour, estimated)
    return 0


def add_dxf_export_options(export: argparse.ArgumentParser) -> None:
    """--dxf OUT and --fit-lines-arcs TOL_MM of `parts export`."""
    export.add_argument("--dxf", metavar="OUT", help="DXF drawing in mm: layer CONTOUR (the probe-centre "
                        "points, as the CSV) and OUTLINE (the estimated object outline)")
    export.add_argument("--fit-lines-arcs", type=_tolerance_mm, default=None, metavar="TOL_MM",
                        help="write OUTLINE as lines and arcs within TOL_MM of it (for CAD and CNC)")


def _tolerance_mm(text: str) -> float:
    from forcetrace.inputs.numeric import Range, number_option

    return number_option(Range(0.0, 10.0, unit="mm", low_open=True))(text)


def estimated_outline_base(contour: Contour, probe_radius_m: float) -> Polygon | None:
    """The estimated object outline of a closed trace: its probe-centre polygon offset inwards
    by the probe radius ([m], base frame), or None (trace not closed, too few points)."""
    from forcetrace.errors import ForcetraceError
    from forcetrace.shapes.implied_outline import object_outline

    if contour.status is not TraceStatus.COMPLETE or len(contour) < 3:
        return None
    try:
        return object_outline(contour.p_base_m[:, :2], probe_radius_m)
    except (ForcetraceError, ValueError):
        return None


def _truth_base(record: TraceRecord) -> Polygon | None:
    """The stored true outline in the base frame, or None when the trace stored none."""
    if not record.outline_table_m or len(record.outline_table_m) < 3:
        return None
    return record.outline_base()


def _export_dxf(args: argparse.Namespace, trace_id: int, contour: Contour,
                estimated: Polygon | None) -> None:
    from forcetrace.store import export_dxf

    segments = None
    if args.fit_lines_arcs is not None:
        if estimated is None:
            raise UsageError(f"trace {trace_id} has no estimated outline (it did not close), so "
                             "there is nothing to fit lines and arcs to; drop --fit-lines-arcs")
        from forcetrace.store.segments import fit_lines_arcs

        outline_mm = np.asarray(estimated.exterior.coords)[:-1] * 1000.0
        segments = fit_lines_arcs(outline_mm, args.fit_lines_arcs)
    export_dxf(contour, args.dxf, estimated_base=estimated, outline_segments=segments)
    layers = "CONTOUR" + (" and OUTLINE" if estimated is not None else " (no OUTLINE: the trace did not close)")
    wrote(args.dxf, f"{len(contour)} points of trace {trace_id}, mm, layers {layers}")
    if segments is not None:
        print(f"OUTLINE as {_entity_counts(segments)} within {args.fit_lines_arcs:g} mm")


def _entity_counts(segments: list) -> str:
    """"4 lines and 0 arcs", "6 lines and 1 arc (R 3.02 mm)": the lines and arcs of OUTLINE."""
    radii = sorted(segment.radius for segment in segments if segment.is_arc)
    lines = len(segments) - len(radii)
    text = f"{lines} line{'s' * (lines != 1)} and {len(radii)} arc{'s' * (len(radii) != 1)}"
    return text + (f" (R {', '.join(f'{r:.4g}' for r in radii)} mm)" if radii else "")


def add_compare_action(actions: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """`parts compare A B [--json]`: repeatability of two traces of one part."""
    compare = actions.add_parser("compare", help="repeatability of two traces of one part (after "
                                 "a best fit): rms and max distance")
    compare.add_argument("trace_a", metavar="A", help="trace id")
    compare.add_argument("trace_b", metavar="B", help="trace id")
    compare.add_argument("--json", action="store_true", help="print one JSON object")
    return compare


def run_compare(args: argparse.Namespace) -> int:
    """Fit B onto A and print the rms and max distance between them [mm]."""
    from forcetrace.commands.common import print_summary
    from forcetrace.evaluation.inspection import compare_contours

    ids = parse_trace_id(args.trace_a), parse_trace_id(args.trace_b)
    with open_existing(args.db) as library:
        tables = [_table_points(library, trace_id) for trace_id in ids]
    figures = {"a": ids[0], "b": ids[1], **compare_contours(*tables).as_json()}
    if args.json:
        print(dumps(figures))
    else:
        print_summary(f"trace {ids[1]} fitted onto trace {ids[0]}", figures)
    return 0


def _table_points(library: Library, trace_id: int) -> np.ndarray:
    """A trace's probe-centre points in its force-table frame, (n, 2) [m]; at least 3."""
    record = require_sound(library.trace(trace_id))
    contour = library.contour(trace_id)
    if len(contour) < 3:
        raise UsageError(f"trace {trace_id} has {len(contour)} points; a comparison needs at least 3")
    return contour.p_base_m[:, :2] - np.asarray(record.table_origin_m, dtype=float)


def run_assign(args: argparse.Namespace) -> int:
    """Put a trace under a named part."""
    trace_id = parse_trace_id(args.trace_id)
    with open_existing(args.db, readonly=False) as library:
        library.assign_part(trace_id, args.part)
    print(f"trace {trace_id} belongs to part {args.part!r}")
    return 0


def run_delete(args: argparse.Namespace) -> int:
    """Delete a trace with its points and events; on a terminal, ask first (unless --yes)."""
    trace_id = parse_trace_id(args.trace_id)
    with open_existing(args.db, readonly=False) as library:
        record = library.trace(trace_id)
        if not args.yes and sys.stdin.isatty() and not _confirm(record, args.db):
            print(f"kept trace {trace_id}")
            return 1
        library.delete_trace(trace_id)
    print(f"deleted trace {trace_id} ({record.points} points) from {printable(args.db)}")
    return 0


def _confirm(record: TraceRecord, db: str) -> bool:
    """Ask on the terminal whether to delete the trace; True for y/yes."""
    question = (f"delete trace {record.trace_id} ({printable(record.shape)}, {record.status}, "
                f"{record.points} points) from {printable(db)}? [y/N] ")
    try:
        answer = input(question)
    except EOFError:
        return False
    return answer.strip().lower() in ("y", "yes")


def run_import(args: argparse.Namespace) -> int:
    """Store an exported CSV (`parts export --csv`) as a new trace."""
    from forcetrace.store.importing import import_csv, store_imported

    refuse_overwrites({"--db": args.db}, inputs={"FILE.csv": args.csv_file})
    contour = import_csv(args.csv_file, geometry=args.arm.geometry)
    with Library.open(args.db) as library:
        trace_id = store_imported(library, contour, source=Path(args.csv_file).name)
    if args.json:
        print(dumps({"trace_id": trace_id, "points": len(contour), "source": args.csv_file}))
    else:
        print(f"imported {len(contour)} points from {printable(args.csv_file)} as trace "
              f"{trace_id} in {printable(args.db)}")
    return 0


def _console():
    from rich.console import Console

    return Console(soft_wrap=False, width=140)


def _trace_table(records: list[TraceRecord], *, title: str):
    from rich.markup import escape
    from rich.table import Table

    table = Table(title=escape(printable(title)))
    for name in ("id", "part", "shape", "profile", "algorithm", "status", "points", "started (UTC)",
                 "rms_error_mm"):
        table.add_column(name, justify="right" if name in ("id", "points", "rms_error_mm") else "left")
    for r in records:
        rms = r.metrics.get("rms_error_mm")
        status = "incomplete" if r.status is TraceStatus.RUNNING else str(r.status)  # running or killed
        if r.damage:
            status = f"damaged: {r.damage}"
        cells = (r.trace_id, r.part or "", r.shape, r.profile or "unknown", r.algorithm, status, r.points,
                 _short_time(r.started_utc), "" if not isinstance(rms, (int, float)) else _number(rms))
        table.add_row(*(escape(printable(cell)) for cell in cells))
    return table


def _metadata_table(record: TraceRecord):
    fields = {"trace id": record.trace_id, "part": record.part or "", "shape": record.shape,
              "profile": record.profile, "algorithm": record.algorithm, "seed": record.seed,
              "status": str(record.status), "points": record.points,
              "started (UTC)": record.started_utc, "finished (UTC)": record.finished_utc or "",
              "table origin [m]": list(record.table_origin_m),
              "probe radius [m]": record.probe_radius_m,
              "outline vertices": len(record.outline_table_m or []),
              "faults injected": dumps(record.faults_injected),
              "calibration id": record.calibration_id,
              "parameters": dumps(record.parameters, sort_keys=True)}
    return _mapping_table(f"trace {record.trace_id}", fields)


def _mapping_table(title: str, mapping: dict):
    from rich.markup import escape
    from rich.table import Table

    table = Table(title=escape(printable(title)), show_header=False)
    table.add_column("name", style="bold")
    table.add_column("value", overflow="fold")
    for name, value in mapping.items():
        table.add_row(escape(printable(name)), escape(printable(_number(value))))
    return table


def _number(value: object) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _short_time(iso_utc: str) -> str:
    return iso_utc[:19].replace("T", " ")
