"""`forcetrace workspace -o FILE.png`: plot where the arm can trace (top and side view)."""

from __future__ import annotations

import argparse

from forcetrace.commands.common import output_file, wrote

from forcetrace.kinematics import DEFAULT_GEOMETRY


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `workspace` subcommand."""
    parser = subparsers.add_parser("workspace", help="plot the arm's reachable workspace")
    parser.add_argument("-o", "--output", required=True, type=output_file(".png", ".svg", ".pdf"),
                        help="image file to write (.png, .svg, .pdf)")
    parser.add_argument("--z", type=float, default=0.02, help="tracing height [m] (default 0.02)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Compute the workspace, plot it, write the PNG."""
    import matplotlib

    matplotlib.use("Agg")
    from forcetrace.plot.workspace import plot_workspace, reachable_grid

    grid = reachable_grid(DEFAULT_GEOMETRY, z_m=args.z)
    figure = plot_workspace(grid)
    figure.savefig(args.output, dpi=120)
    wrote(args.output, f"workspace at z = {args.z} m")
    return 0
