"""`forcetrace plot TRACE_ID -o FILE.png [--kind outline|force|error|all]`: plot a stored trace."""

from __future__ import annotations

import argparse

from forcetrace.commands.common import add_db_option
from forcetrace.commands.parts import open_existing, parse_trace_id, trace_id_argument
from forcetrace.errors import UsageError
from forcetrace.plot.kinds import KINDS
from forcetrace.units import newtons_to_ozf

PAPER_BAND_OZ = {"f_contact_min": 5.0, "f_jam": 15.0}
"""F_contact_min and F_jam of the paper (eqs 70-71) [oz], used when the trace did not store them."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `plot` subcommand."""
    parser = subparsers.add_parser(
        "plot", help="plot a stored trace: outline vs truth, force band, x/y error",
        description="Plot a stored trace. The force band comes from the trace's parameters "
        "f_contact_min_n and f_jam_n if it stored them, else the paper's 5 oz and 15 oz.")
    trace_id_argument(parser)
    add_db_option(parser)
    parser.add_argument("-o", "--output", required=True, help="image file to write (.png, .svg, .pdf)")
    parser.add_argument("--kind", choices=KINDS, default="all", help="which plot (default all)")
    parser.add_argument("--dpi", type=int, default=120, help="resolution of raster output (default 120)")
    parser.set_defaults(run=run)


def band_oz(parameters: dict) -> dict[str, float]:
    """F_contact_min and F_jam [oz] from a trace's stored parameters (``*_n`` keys in [N])."""
    band = dict(PAPER_BAND_OZ)
    for name in band:
        if f"{name}_n" in parameters:
            band[name] = float(newtons_to_ozf(float(parameters[f"{name}_n"])))
    return band


def run(args: argparse.Namespace) -> int:
    """Read the trace, build the figure, write it."""
    import matplotlib

    matplotlib.use("Agg")
    from forcetrace.plot.combined import trace_figure

    trace_id = parse_trace_id(args.trace_id)
    with open_existing(args.db) as library:
        record, contour = library.trace(trace_id), library.contour(trace_id)
    band = band_oz(record.parameters)
    title = f"trace {trace_id}: {record.shape}, {record.profile} profile, {record.status}"
    figure = trace_figure(args.kind, contour, record.outline_base(), record.probe_radius_m,
                          f_contact_min_oz=band["f_contact_min"], f_jam_oz=band["f_jam"],
                          title=title if args.kind == "all" else None)
    try:
        figure.savefig(args.output, dpi=args.dpi)
    except (OSError, ValueError) as error:
        raise UsageError(f"cannot write {args.output}: {error}") from error
    print(f"wrote {args.output}")
    return 0
