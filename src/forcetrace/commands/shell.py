"""`forcetrace shell`: the paper's interactive command program (MOVE, HERE, ... TRACE, RETRACE).

    forcetrace shell [--robot sim|serial:PORT] [--sensor sim|serial:PORT] [--shape S]
                     [--profile P] [--seed N] [--db FILE]

On the simulated workstation by default (the object is --shape on the force table); with
--robot serial:PORT --sensor serial:PORT it drives the controllers over their serial lines.
"""

from __future__ import annotations

import argparse

from forcetrace.commands.common import add_db_option, non_negative_int
from forcetrace.errors import UsageError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `shell` subcommand."""
    parser = subparsers.add_parser("shell", help="the interactive command program (MOVE, HERE, "
                                   "CORRECT, FORCE, SAFE, ZERO, TRACE, RETRACE)")
    parser.add_argument("--robot", default="sim", metavar="sim|serial:PORT",
                        help="the arm: the simulator (default) or a controller on a serial port")
    parser.add_argument("--sensor", default=None, metavar="sim|serial:PORT",
                        help="the force controller (default: like --robot)")
    parser.add_argument("--shape", default="square", help="object on the force table: a named "
                        "shape or a .json/.svg outline file (default square)")
    parser.add_argument("--profile", default="ideal", choices=("ideal", "paper"),
                        help="simulated workstation conditions (default ideal)")
    parser.add_argument("--seed", type=non_negative_int, default=0,
                        help="seed of noise and parametric errors (default 0)")
    add_db_option(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Open the workstation and run the command loop until QUIT or Ctrl-D."""
    from forcetrace.shapes import load_shape
    from forcetrace.shell import ShellContext, run_shell
    from forcetrace.shell.stepped import SteppedWorkstation

    shape = load_shape(args.shape)
    with _workstation(args, shape) as ws:
        return run_shell(ShellContext(ws=SteppedWorkstation(ws), shape=shape,
                                      profile=args.profile, seed=args.seed, db=args.db))


def _workstation(args: argparse.Namespace, shape):
    """The simulated workstation, or the serial one when --robot/--sensor name ports."""
    sensor = args.sensor if args.sensor is not None else args.robot
    if args.robot == "sim" and sensor == "sim":
        from forcetrace.sim import Workstation

        return Workstation.from_profile(args.profile, shape=shape, seed=args.seed)
    if "sim" in (args.robot, sensor):
        raise UsageError("--robot and --sensor must both be sim or both serial:PORT")
    return _serial_workstation(args, sensor)


def _serial_workstation(args: argparse.Namespace, sensor: str):
    from forcetrace.shell.serial_ws import SerialWorkstation, serial_port
    from forcetrace.sim import DEFAULT_TABLE_ORIGIN_M
    from forcetrace.sim.profile import Profile

    return SerialWorkstation(serial_port(args.robot, "--robot"), serial_port(sensor, "--sensor"),
                             table_origin_m=DEFAULT_TABLE_ORIGIN_M,
                             probe_radius_m=Profile.named(args.profile).probe_radius_m)
