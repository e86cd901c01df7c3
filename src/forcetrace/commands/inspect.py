"""`forcetrace inspect`: is a traced part the shape of its drawing, and where does it deviate?

    forcetrace inspect TRACE_ID --nominal FILE [--layer NAME] [--tolerance MM]
                       [--tolerance-plus MM] [--tolerance-minus MM]
                       [--fit least-squares|minimum-zone|minimax|none|datum]
                       [--nominal-place DX,DY,DEG] [--datums A,B]
                       [--require-full-coverage] [--allow-partial]
                       [--db FILE] [--json] [-o FILE.png|FILE.pdf]

Aligns the nominal outline (a drawing in its own frame: .dxf, .svg, .json or a library name)
with the trace's recorded probe-centre points (a best fit with no prior placement by default;
the drawing as a fixture places it with ``--fit none``; datums with ``--fit datum``) and
measures each point's signed deviation from the nominal offset outwards by the probe radius
(+ outside), with its uncertainty and what of the drawing the probe ball cannot reach.
Exit 0 when the part conforms (ISO 14253-1: inside the zone by more than the uncertainty), 1
when it does not, when that is not decidable, when the trace did not close (unless
--allow-partial) or when --require-full-coverage is not met (the JSON line is printed either
way), 2 bad input.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from forcetrace.commands.common import add_db_option, output_file, placement, print_summary
from forcetrace.commands.parts import open_existing, parse_trace_id, trace_id_argument
from forcetrace.errors import UsageError
from forcetrace.store.records import TraceRecord
from forcetrace.strictjson import dumps

if TYPE_CHECKING:
    from forcetrace.evaluation.inspection import Inspection

DEFAULT_TOLERANCE_MM = 0.5
"""--tolerance's default [mm]: forcetrace.evaluation.inspection.DEFAULT_TOLERANCE_M (a test checks they
agree), written here so building the parser does not import the inspection code (shapely)."""

FIT_CHOICES = ("least-squares", "minimum-zone", "minimax", "none", "datum")
"""--fit's choices: forcetrace.evaluation.inspection.FITS (a test checks they agree)."""

BOOTSTRAP_SEED = 0
"""Seed of the generator drawing the fit's bootstrap (the same trace gives the same U)."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `inspect` subcommand."""
    parser = subparsers.add_parser(
        "inspect", help="inspect a traced part against its drawing (best fit, profile of a line)",
        description="Align a nominal outline with a stored trace (best fit, fixture or datums) and "
        "report the deviations, the two-value profile, their uncertainty U (k = 2) and what the "
        "probe ball cannot reach. Exit 0 when the part conforms (inside the zone by more than U), "
        "1 when it does not, when that is not decidable, or for a partial trace, 2 bad input.")
    trace_id_argument(parser)
    parser.add_argument("--nominal", required=True, metavar="FILE",
                        help="the drawing: a .dxf, .svg or .json outline, or a library shape name")
    parser.add_argument("--layer", default=None, metavar="NAME",
                        help="DXF: the layer whose first closed entity is the nominal outline")
    parser.add_argument("--tolerance", type=_millimetres, default=DEFAULT_TOLERANCE_MM,
                        metavar="MM", help="profile tolerance zone width t [mm] (default "
                        f"{DEFAULT_TOLERANCE_MM:g})")
    parser.add_argument("--tolerance-plus", type=_millimetres, default=None, metavar="MM",
                        help="outward limit +TOL [mm] (default half of --tolerance)")
    parser.add_argument("--tolerance-minus", type=_millimetres, default=None, metavar="MM",
                        help="inward limit -TOL, as a positive number [mm] (default half of --tolerance)")
    parser.add_argument("--fit", choices=FIT_CHOICES, default="least-squares",
                        help="alignment: least-squares (Gaussian best fit, the default), minimum-zone "
                        "(Chebyshev; minimax is its older name), none (the drawing at "
                        "--nominal-place: fixtured inspection) or datum (--datums A,B)")
    parser.add_argument("--nominal-place", type=placement, default=None, metavar="DX,DY,DEG",
                        help="with --fit none: the drawing on the table as the fixture holds it, the "
                        "--place convention (rotate DEG degrees CCW about the table origin, then "
                        "shift DX, DY metres; default 0,0,0: as drawn)")
    parser.add_argument("--datums", default=None, metavar="A,B",
                        help="with --fit datum: primary datum A (a line) and secondary B (a point), "
                        "straight edges of the drawing named E1, E2, ... in its order")
    parser.add_argument("--require-full-coverage", action="store_true",
                        help="exit 1 unless the probe ball reaches all of the drawing and the trace covers it")
    parser.add_argument("--allow-partial", action="store_true",
                        help="judge a trace that did not close (aborted, failed) on what it covers")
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
    """Align, measure, report; exit 0 when the part conforms (see the module doc)."""
    from forcetrace.commands.common import refuse_overwrites
    from forcetrace.contour import TraceStatus
    from forcetrace.store.records import require_sound

    trace_id = parse_trace_id(args.trace_id)
    _check_fit_options(args)
    refuse_overwrites({"-o": args.output}, db=args.db, inputs={"--nominal": args.nominal})
    nominal_m = nominal_outline(args.nominal, layer=args.layer)
    with open_existing(args.db) as library:
        record = require_sound(library.trace(trace_id))
        contour = library.contour(trace_id)
        calibration_mm = (library.calibration_residual_mm(record.calibration_id)
                          if record.calibration_id is not None else None)
    if len(contour) < 3:
        raise UsageError(f"trace {trace_id} has {len(contour)} points; inspection needs at least 3")
    complete = record.status is TraceStatus.COMPLETE
    points_table_m = contour.p_base_m[:, :2] - np.asarray(record.table_origin_m, dtype=float)
    result = _inspect(points_table_m, nominal_m, args, record=record, complete=complete,
                      calibration_m=None if calibration_mm is None else calibration_mm * 1e-3)
    figures = {"trace_id": trace_id, "nominal": args.nominal, "layer": args.layer,
               "trace_status": str(record.status), **result.as_json()}
    judged = complete or args.allow_partial
    if not judged:
        figures["verdict"] = (f"not judged: the trace is {record.status} (it covers "
                              f"{_share(result.covered)} of the nominal); --allow-partial judges what it covers")
    _print(args, figures)
    if args.output:
        _picture(args.output, result, trace_id=trace_id, record=record, nominal=args.nominal)
    if not judged:
        print(f"trace {trace_id} is {record.status}: not judged (exit 1); --allow-partial judges "
              "the part of the nominal it covers", file=sys.stderr)
        return 1
    conforms = result.decision == "conforms"
    return 0 if conforms and (result.fully_covered or not args.require_full_coverage) else 1


def _share(value: float | None) -> str:
    return "an unknown share" if value is None else f"{100.0 * value:.0f} %"


def _check_fit_options(args: argparse.Namespace) -> None:
    """--nominal-place only with --fit none, --datums only (and always) with --fit datum."""
    if args.nominal_place is not None and args.fit != "none":
        raise UsageError("--nominal-place places the drawing without a fit: it needs --fit none")
    if args.datums is not None and args.fit != "datum":
        raise UsageError("--datums names the datums of --fit datum; add --fit datum")
    if args.fit == "datum" and not args.datums:
        raise UsageError("--fit datum needs --datums A,B (straight edges of the drawing, e.g. E1,E2)")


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
             record: TraceRecord, complete: bool, calibration_m: float | None) -> Inspection:
    from forcetrace.evaluation.alignment import AlignmentError, RigidTransform
    from forcetrace.evaluation.inspection import Floors, Limits, inspect_points
    from forcetrace.metrology.uncertainty import workstation_floors_m

    half = args.tolerance / 2.0
    limits = Limits(plus_m=(args.tolerance_plus or half) * 1e-3, minus_m=(args.tolerance_minus or half) * 1e-3)
    place = args.nominal_place
    placement = None if place is None else RigidTransform(math.radians(place.angle_deg), place.dx_m, place.dy_m)
    # an imported trace's workstation is not known (the import names a profile it did not use),
    # nor is a serial trace's (its profile is stored as unknown)
    profile = None if record.algorithm == "imported" else record.profile
    encoder_m, force_m = workstation_floors_m(profile) if profile is not None else (None, None)
    try:
        return inspect_points(points_table_m, nominal_m, probe_radius_m=record.probe_radius_m,
                              limits=limits, fit=args.fit, placement=placement, datums=args.datums,
                              rng=np.random.default_rng(BOOTSTRAP_SEED), trace_complete=complete,
                              floors=Floors(encoder_m=encoder_m, force_noise_m=force_m,
                                            calibration_m=calibration_m))
    except AlignmentError as error:
        raise UsageError(f"cannot inspect trace {args.trace_id} against {args.nominal}: {error}") from None


def _print(args: argparse.Namespace, figures: dict) -> None:
    if args.json:
        sys.stdout.write(dumps(figures) + "\n")
        return
    u = figures["uncertainty_mm"]
    beside = "" if u is None else f" (U = {u:.3f} mm, k = 2)"
    print_summary(f"trace {figures['trace_id']} against {args.nominal}: {figures['verdict']}{beside}",
                  {key: _short(value) for key, value in figures.items() if value is not None})


def _short(value: object) -> object:
    """Lists of stretches as their count (the JSON has them in full)."""
    if isinstance(value, list) and value and isinstance(value[0], dict):
        return f"{len(value)} stretches (see --json)"
    return value


def _picture(path: str, result: Inspection, *, trace_id: int, record: TraceRecord, nominal: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from forcetrace.plot.deviation_map import inspection_figure, inspection_report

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
