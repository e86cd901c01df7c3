"""`forcetrace plot TRACE_ID -o FILE.png [--kind outline|force|error|all]`: plot a stored trace.

The force plot shows |F_xy| of every recorded point and of every peak between points (stored as
``force_peak`` events, `forcetrace.tracing.peaks`) against workstation time; the paper's force band
shaded from (F_contact_min + F_jam) / 2 to F_jam (10-15 oz with the paper's 5 and 15 oz), the
contact threshold F_contact_min, and the simulator's jam (lock-up) force of the trace's profile
(40 oz in the shipped profiles), which is not the paper's F_jam.
"""

from __future__ import annotations

import argparse

from forcetrace.commands.common import add_db_option, wrote
from forcetrace.commands.parts import open_existing, parse_trace_id, trace_id_argument
from forcetrace.errors import UsageError
from forcetrace.inputs.numeric import Range, number_option
from forcetrace.inputs.outputs import refuse_overwrites
from forcetrace.plot.kinds import KINDS
from forcetrace.units import newtons_to_ozf

DPI_RANGE = Range(10, 600, unit="dpi", integer=True)
"""--dpi accepted (a 12 x 9 in figure at 600 dpi is 7200 x 5400 px, about 155 MB to draw)."""

PAPER_BAND_OZ = {"f_contact_min": 5.0, "f_jam": 15.0}
"""F_contact_min and F_jam of the paper (eqs 70-71) [oz], used when the trace did not store them."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `plot` subcommand."""
    parser = subparsers.add_parser(
        "plot", help="plot a stored trace: outline vs truth, forces and the paper's band, x/y error",
        description="Plot a stored trace. The force plot shows every recorded force and every "
        "peak between points (approach, corners) against workstation time, the paper's force "
        "band shaded from (F_contact_min + F_jam)/2 to F_jam (10 to 15 oz with the paper's "
        "F_contact_min = 5 oz and F_jam = 15 oz, or the trace's stored f_contact_min_n and "
        "f_jam_n), and the simulator's jam (lock-up) force, where its controller locks up.")
    trace_id_argument(parser)
    add_db_option(parser)
    parser.add_argument("-o", "--output", required=True, help="image file to write (.png, .svg, .pdf)")
    parser.add_argument("--kind", choices=KINDS, default="all", help="which plot (default all)")
    parser.add_argument("--dpi", type=number_option(DPI_RANGE), default=120,
                        help=f"resolution of raster output, {DPI_RANGE.describe()} (default 120)")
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
    trace_id = parse_trace_id(args.trace_id)
    refuse_overwrites({"-o": args.output}, db=args.db)
    with open_existing(args.db) as library:
        figure = stored_figure(library, trace_id, args.kind)
    try:
        figure.savefig(args.output, dpi=args.dpi)
    except (OSError, ValueError) as error:
        raise UsageError(f"cannot write {args.output}: {error}") from error
    wrote(args.output, f"{args.kind} plot of trace {trace_id}")
    return 0


def stored_figure(library, trace_id: int, kind: str):
    """The figure of one kind of a trace as the library holds it (points, peaks, parameters)."""
    import matplotlib

    matplotlib.use("Agg")
    from forcetrace.plot.combined import trace_figure
    from forcetrace.tracing.peaks import PEAK_EVENT, parse_peak_detail

    record, contour = library.trace(trace_id), library.contour(trace_id)
    peaks = [(event.t_s, f_n) for event in library.events(trace_id)
             if event.kind == PEAK_EVENT and (f_n := parse_peak_detail(event.detail)) is not None]
    band = band_oz(record.parameters)
    profile = f"{record.profile} profile" if record.profile is not None else "profile unknown"
    title = f"trace {trace_id}: {record.shape}, {profile}, {record.status}"
    truth = record.outline_base()  # None: imported or unknown parts have no outline
    return trace_figure(kind, contour, truth, record.probe_radius_m,
                        f_contact_min_oz=band["f_contact_min"], f_jam_oz=band["f_jam"],
                        peaks_n=peaks, lockup_oz=lockup_oz(record.profile),
                        title=title if kind == "all" else None,
                        max_force_oz=_stored_max_oz(record.metrics))


def _stored_max_oz(metrics: dict) -> float | None:
    """The trace's stored ``max_force_oz`` [oz], or None (not stored, or not a number)."""
    value = metrics.get("max_force_oz")
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def lockup_oz(profile: str | None) -> float | None:
    """The simulator's jam (lock-up) force F_jam_max of a named profile [oz], None if unknown."""
    from forcetrace.errors import ForcetraceError
    from forcetrace.sim.profile import Profile

    if profile is None:
        return None
    try:
        return float(newtons_to_ozf(Profile.named(profile).jam_force_n))
    except (ForcetraceError, KeyError, ValueError):
        return None
