"""`forcetrace model --mjcf FILE [--shape S] [--place DX,DY,DEG]`: write the simulated
workstation's MuJoCo model (the shape placed on the table as --place says).

The file opens in MuJoCo's own viewer: ``python -m mujoco.viewer --mjcf FILE``.
"""

from __future__ import annotations

import argparse

from forcetrace.commands.common import (add_arm_option, add_place_option, add_profile_options,
                                        output_file, wrote)
from forcetrace.sim.part import load_placed_shape


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `model` subcommand."""
    from forcetrace.sim.profile import PROBE_KINDS

    parser = subparsers.add_parser("model", help="write the workstation's MuJoCo model (MJCF)")
    parser.add_argument("--mjcf", required=True, metavar="FILE", type=output_file(".xml", ".mjcf"),
                        help="MJCF file to write")
    parser.add_argument("--shape", default="square",
                        help="object on the force table: a library name or a file (default square)")
    add_place_option(parser)
    add_profile_options(parser)
    add_arm_option(parser)
    parser.add_argument("--probe", choices=PROBE_KINDS, default=None,
                        help="probe kind (default: the profile's)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Build the model's MjSpec for the shape and profile, compile it, write it as MJCF."""
    from forcetrace.inputs.outputs import DEFAULT_DB, refuse_overwrites
    from forcetrace.sim import Workstation

    refuse_overwrites({"--mjcf": args.mjcf}, db=DEFAULT_DB, inputs={"--shape": args.shape})
    shape = load_placed_shape(args.shape, args.place, profile=args.profile, probe=args.probe,
                              geometry=args.arm.geometry)
    ws = Workstation.from_profile(args.profile, shape=shape, seed=args.seed, probe=args.probe, arm=args.arm)
    spec = ws.spec()
    spec.compile()  # what the simulator runs; the file below reloads into the same model
    xml = spec.to_xml()
    with open(args.mjcf, "w", encoding="utf-8") as handle:
        handle.write(xml)
    wrote(args.mjcf, f"view: python -m mujoco.viewer --mjcf {args.mjcf}")
    return 0
