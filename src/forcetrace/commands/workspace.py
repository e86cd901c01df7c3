"""`forcetrace workspace -o FILE.png [--z M] [--shape S [--place DX,DY,DEG]]`: plot where the
arm can trace (top and side view), with the force table and, with --shape, the part on it.

--z outside the heights the arm reaches above the table top is a one-line error (exit 2).
"""

from __future__ import annotations

import argparse

from forcetrace.commands.common import add_arm_option, add_place_option, output_file, wrote
from forcetrace.inputs.outputs import DEFAULT_DB, refuse_overwrites


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `workspace` subcommand."""
    parser = subparsers.add_parser("workspace", help="plot the arm's reachable workspace")
    parser.add_argument("-o", "--output", required=True, type=output_file(".png", ".svg", ".pdf"),
                        help="image file to write (.png, .svg, .pdf)")
    parser.add_argument("--z", type=float, default=0.02,  # check_height: finite, in reach
                        help="tracing height above the table top [m] (default 0.02)")
    parser.add_argument("--shape", help="draw this part on the table (a named shape or a file)")
    add_place_option(parser)
    add_arm_option(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Check the height, compute the workspace, plot it with the table, write the file."""
    import matplotlib

    matplotlib.use("Agg")
    from forcetrace.plot.reach_map import TableView, check_height, plot_workspace, reachable_grid
    from forcetrace.sim import DEFAULT_TABLE_ORIGIN_M
    from forcetrace.sim.profile import Profile

    refuse_overwrites({"-o": args.output}, db=DEFAULT_DB, inputs={"--shape": args.shape})
    check_height(args.z, args.arm.geometry)
    table = TableView(origin_xy_m=(float(DEFAULT_TABLE_ORIGIN_M[0]), float(DEFAULT_TABLE_ORIGIN_M[1])),
                      half_size_m=Profile.named("ideal").plate_half_size_m)
    if args.shape:
        from forcetrace.sim.part import load_placed_shape

        shape = load_placed_shape(args.shape, args.place, profile="ideal", geometry=args.arm.geometry)
        table = TableView(table.origin_xy_m, table.half_size_m, part_base=shape.placed(DEFAULT_TABLE_ORIGIN_M),
                          part_height_m=shape.height_m, part_name=shape.name)
    figure = plot_workspace(reachable_grid(args.arm.geometry, z_m=args.z), table)
    figure.savefig(args.output, dpi=120)
    wrote(args.output, f"workspace at z = {args.z:g} m")
    return 0
