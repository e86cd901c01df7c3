"""`forcetrace sweep-plot`: box plots of a sweep table (error and time per part and algorithm).

    forcetrace sweep-plot FILE.csv|FILE.parquet -o FILE.png|FILE.svg|FILE.pdf

One panel each for the rms error, the max error [mm], the workstation time and the wall time
per run [s]; per part one box per algorithm, the paper baseline beside the improved one, every
run a dot. Runs that failed (an error, or a trace that did not close) are left out of every
panel and counted in the title and under the part's name.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from forcetrace.commands.common import output_file
from forcetrace.errors import UsageError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `sweep-plot` subcommand."""
    parser = subparsers.add_parser("sweep-plot", help="box plots of a sweep table per part and algorithm")
    parser.add_argument("table", metavar="FILE", help="a table written by forcetrace sweep (.csv or .parquet)")
    parser.add_argument("-o", "--output", required=True, type=output_file(".png", ".svg", ".pdf"),
                        metavar="FILE.png", help="the picture to write")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Read the table, draw, write."""
    from forcetrace.inputs.outputs import DEFAULT_DB, refuse_overwrites
    from forcetrace.sweep.table import read_rows

    refuse_overwrites({"-o": args.output}, db=DEFAULT_DB, inputs={"FILE": args.table})
    if args.table.lower().endswith(".parquet"):
        from forcetrace.sweep import require_sweep_extra

        require_sweep_extra("pyarrow")
    rows = read_rows(args.table)
    if not rows:
        raise UsageError(f"{args.table!r} has no rows to plot")
    from forcetrace.sweep.figure import sweep_figure

    profiles = sorted({str(r["profile"]) for r in rows})
    failed = sum(1 for r in rows if r["exit"] != 0)
    left_out = f" ({failed} failed, left out of the panels)" if failed else ""
    figure = sweep_figure(rows, title=f"{Path(args.table).name}: {len(rows)} runs{left_out}, "
                          f"profile {', '.join(profiles)}")
    figure.savefig(args.output, dpi=110)
    print(f"wrote {args.output}", file=sys.stderr)
    return 0
