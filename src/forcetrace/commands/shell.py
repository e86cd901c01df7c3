"""`forcetrace shell`: the paper's interactive command program (MOVE, HERE, ... TRACE, RETRACE).

    forcetrace shell [--robot sim|serial:PORT] [--sensor sim|serial:PORT] [--shape S]
                     [--place DX,DY,DEG] [--truth NAME|FILE|none [--truth-place DX,DY,DEG]]
                     [--profile P] [--seed N] [--db FILE] [--view] [--algorithm SPEC]

On the simulated workstation by default (the object is --shape on the force table, default
square); with --robot serial:PORT --sensor serial:PORT it drives the controllers over their
serial lines and needs no shape (--shape is refused there). TRACE reports accuracy only
against a truth (--truth, or in the simulator the simulated object as placed).
"""

from __future__ import annotations

import argparse
from contextlib import ExitStack
from typing import TYPE_CHECKING

from forcetrace.commands.common import (add_algorithm_option, add_db_option, add_place_option, add_profile_options,
                                        add_truth_options, add_workstation_options,
                                        check_object_options, is_serial,
                                        open_workstation, resolve_truth, truth_shape)

DEFAULT_SHAPE = "square"
"""The simulated object when --shape is not given."""
from forcetrace.errors import UsageError
from forcetrace.hardware.workstation import Workstation
from forcetrace.sim.part import load_placed_shape

if TYPE_CHECKING:
    from forcetrace.render import LiveViewer


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `shell` subcommand."""
    parser = subparsers.add_parser("shell", help="the interactive command program (MOVE, HERE, "
                                   "CORRECT, FORCE, SAFE, ZERO, TRACE, RETRACE)")
    add_workstation_options(parser)
    parser.add_argument("--shape", default=None, help="object on the simulated force table: a named "
                        "shape or a .json/.svg outline file (default square; refused over serial)")
    add_place_option(parser)
    add_truth_options(parser)
    add_profile_options(parser)
    add_db_option(parser)
    add_algorithm_option(parser, step_timeout=False)  # TRACE's plug-ins: the default limits
    parser.add_argument("--view", action="store_true",
                        help="show the workstation in MuJoCo's viewer (needs a display)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Open the workstation and run the command loop until QUIT or Ctrl-D."""
    from forcetrace.safety import GuardedWorkstation
    from forcetrace.shell import ShellContext, run_shell

    from functools import partial

    from forcetrace.algorithms import arm_key_for
    from forcetrace.evaluation.metrics import score_outcome

    if args.shape is None and not is_serial(args):
        args.shape = DEFAULT_SHAPE
    check_object_options(args)
    shape = None if args.shape is None else load_placed_shape(args.shape, args.place, profile=args.profile,
                                                                  geometry=args.arm.geometry)
    known = truth_shape(args, shape)
    with ExitStack() as stack:
        ws = stack.enter_context(open_workstation(args, shape, profile=args.profile, seed=args.seed))
        viewer = stack.enter_context(_viewer(ws)) if args.view else None
        truth = resolve_truth(known, ws.table_origin_m)
        return run_shell(ShellContext(ws=GuardedWorkstation(ws), shape=shape,
                                      profile=args.profile, seed=args.seed, db=args.db,
                                      viewer=viewer, truth=truth, algorithm=args.algorithm.spec,
                                      arm_key=arm_key_for(args.robot, args.profile, args.seed, args.arm),
                                      arm_record=args.arm.record(),
                                      measure=partial(score_outcome, truth=truth,
                                                      probe_radius_m=ws.probe_radius_m)))


def _viewer(ws: Workstation) -> LiveViewer:
    """MuJoCo's live viewer on the simulated workstation (a one-line error otherwise)."""
    if ws.scene is None:
        raise UsageError("--view needs the simulated workstation (--robot sim)")
    from forcetrace.render import LiveViewer

    return LiveViewer(ws.scene)
