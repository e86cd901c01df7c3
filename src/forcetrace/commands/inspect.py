"""`forcetrace inspect`: is a traced part the shape of its drawing, and where does it deviate?

    forcetrace inspect TRACE_ID --nominal FILE [--layer NAME] [--tolerance MM]
                       [--fit least-squares|minimax] [--db FILE] [--json] [-o FILE.png|FILE.pdf]

Best-fits the nominal outline (a drawing in its own frame: .dxf, .svg, .json or a library
name) onto the trace's recorded probe-centre points, with no prior placement, and measures each
point's signed deviation from the nominal offset outwards by the probe radius (+ outside).
Exit 0 within the profile tolerance, 1 outside it (the JSON line is printed either way),
2 bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from forcetrace.commands.common import add_db_option, output_file, print_summary
from forcetrace.commands.parts import open_existing, parse_trace_id, trace_id_argument
from forcetrace.errors import UsageError
from forcetrace.store.records import TraceRecord
from forcetrace.strictjson import dumps

if TYPE_CHECKING:
    from forcetrace.inspection import Inspection

DEFAULT_TOLERANCE_MM = 0.5
"""--tolerance's default [mm]: forcetrace.inspection.DEFAULT_TOLERANCE_M (a test checks they
agree), written here so building the parser does not import the inspection code (shapely)."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `inspect` subcommand."""
    parser = subparsers.add_parser(
        "inspect", help="inspect a traced part against its drawing (best fit, profile of a line)",
        description="Best-fit a nominal outline onto a stored trace and report the deviations. "
        "Exit 0 within tolerance, 1 outside, 2 bad input.")
    trace_id_argument(parser)
    parser.add_argument("--nominal", required=True, metavar="FILE",
                        help="the drawing: a .dxf, .svg or .json outline, or a library shape name")
    parser.add_argument("--layer", default=None, metavar="NAME",
                        help="DXF: the layer whose first closed entity is the nominal outline")
    parser.add_argument("--tolerance", type=_millimetres, default=DEFAULT_TOLERANCE_MM,
                        metavar="MM", help="profile tolerance zone width t [mm] (default "
                        f"{DEFAULT_TOLERANCE_MM:g})")
    parser.add_argument("--fit", choices=("least-squares", "minimax"), default="least-squares",
                        help="best-fit criterion (default least-squares)")
    add_db_option(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("-o", "--output", type=output_file(".png", ".pdf"), metavar="FILE.png|FILE.pdf",
                        help="write the deviation map (.png) or a one-page report (.pdf)")
    parser.set_defaults(run=run)


def _millimetres(text: str) -> float:
    """argparse type: a positive, finite length in mm (0 < t <= 100)."""
    from forcetrace.inputs.numeric import Range, number_option

    return number_option(Range(0.0, 100.0, unit="mm", low_open=True))(text)


def run(args: argparse.Namespace) -> int:
    """Fit, measure, report; exit 0 within tolerance, 1 outside."""
    from forcetrace.commands.common import refuse_overwrites
    from forcetrace.store.records import require_sound

    trace_id = parse_trace_id(args.trace_id)
    refuse_overwrites({"-o": args.output}, db=args.db, inputs={"--nominal": args.nominal})
    nominal_m = nominal_outline(args.nominal, layer=args.layer)
    with open_existing(args.db) as library:
        record = require_sound(library.trace(trace_id))
        contour = library.contour(trace_id)
    if len(contour) < 3:
        raise UsageError(f"trace {trace_id} has {len(contour)} points; inspection needs at least 3")
    points_table_m = contour.p_base_m[:, :2] - np.asarray(record.table_origin_m, dtype=float)
    result = _inspect(points_table_m, nominal_m, args, probe_radius_m=record.probe_radius_m)
    figures = {"trace_id": trace_id, "nominal": args.nominal, "layer": args.layer,
               "trace_status": str(record.status), **result.as_json()}
    _print(args, figures)
    if args.output:
        _picture(args.output, result, trace_id=trace_id, record=record, nominal=args.nominal)
    return 0 if result.within_tolerance else 1


def nominal_outline(spec: str, *, layer: str | None) -> np.ndarray:
    """The nominal outline's vertices (k, 2) [m] in its drawing's frame.

    A .dxf drawing is read as drawn, without the force-table checks (its origin may be far
    from the part); other specs go through `forcetrace.shapes.load_shape`.
    """
    from shapely.geometry import Polygon

    from forcetrace.errors import ShapeError
    from forcetrace.shapes.shape import check_part_detail

    if Path(spec).suffix.lower() != ".dxf":
        from forcetrace.shapes import load_shape

        return check_part_detail(load_shape(spec, layer=layer).vertices_m, f"--nominal {spec!r}",
                                 use="for an inspection")
    from forcetrace.shapes.dxf import read_dxf_outline

    vertices = check_part_detail(read_dxf_outline(spec, layer=layer).vertices_m,
                                 f"--nominal {spec!r}", use="for an inspection")
    if not Polygon(vertices).is_valid:
        raise ShapeError(f"the outline in {spec!r} crosses itself; valid: a simple closed outline")
    return vertices


def _inspect(points_table_m: np.ndarray, nominal_m: np.ndarray, args: argparse.Namespace, *,
             probe_radius_m: float) -> Inspection:
    from forcetrace.alignment import AlignmentError
    from forcetrace.inspection import inspect_points

    try:
        return inspect_points(points_table_m, nominal_m, probe_radius_m=probe_radius_m,
                              tolerance_m=args.tolerance * 1e-3, fit=args.fit)
    except AlignmentError as error:
        raise UsageError(f"cannot inspect trace {args.trace_id} against {args.nominal}: {error}") from None


def _print(args: argparse.Namespace, figures: dict) -> None:
    if args.json:
        sys.stdout.write(dumps(figures) + "\n")
        return
    word = "within" if figures["within_tolerance"] else "OUT OF"
    print_summary(f"trace {figures['trace_id']} against {args.nominal}: {word} tolerance",
                  {key: value for key, value in figures.items() if value is not None})


def _picture(path: str, result: Inspection, *, trace_id: int, record: TraceRecord, nominal: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from forcetrace.plot.inspection import inspection_figure, inspection_report

    title = f"trace {trace_id} ({record.shape}, {record.profile}, {record.algorithm}) against {Path(nominal).name}"
    if path.lower().endswith(".pdf"):
        facts = {"trace": f"{trace_id} ({record.status}, {record.points} points)",
                 "shape / part": f"{record.shape} / {record.part or '-'}",
                 "profile, algorithm": f"{record.profile}, {record.algorithm}",
                 "traced (UTC)": record.started_utc[:19].replace("T", " "),
                 "nominal": nominal}
        figure = inspection_report(result, title=title, facts=facts)
    else:
        figure = inspection_figure(result, title=title)
    figure.savefig(path, dpi=120)
    print(f"wrote {path}", file=sys.stderr)
