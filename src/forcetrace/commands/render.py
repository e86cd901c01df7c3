"""`forcetrace render`: an offscreen picture of the simulated workstation.

    forcetrace render [--shape S [--place DX,DY,DEG] | --trace ID [--db FILE]] [--profile P] [--seed N]
                      -o FILE.png [--camera NAME] [--size WxH]

Without --trace: the arm at the SAFE position over the force table with the object on it.
With --trace: the workstation of that stored trace (its shape, table place, profile, seed and
probe), the arm posed at the last recorded joint angles, the recorded contour drawn on the
table and the last contact force as an arrow.
"""

from __future__ import annotations

import argparse

from forcetrace.commands.common import (add_arm_option, add_db_option, add_place_option,
                                        non_negative_int, output_file, wrote)
from forcetrace.sim.part import load_placed_shape

DEFAULT_SHAPE = "square"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `render` subcommand."""
    parser = subparsers.add_parser("render", help="draw a picture of the workstation (offscreen)")
    parser.add_argument("--shape", help=f"a named shape or a .json/.svg outline file (default {DEFAULT_SHAPE})")
    parser.add_argument("--trace", type=non_negative_int, metavar="TRACE_ID",
                        help="draw this stored trace (its workstation, contour and last force)")
    add_place_option(parser)
    add_db_option(parser)
    add_arm_option(parser)
    from forcetrace.sim.profile import PROFILE_NAMES

    parser.add_argument("--profile", choices=PROFILE_NAMES, default=None,
                        help="workstation profile (default: the trace's, else ideal)")
    parser.add_argument("--seed", type=non_negative_int, default=None,
                        help="seed of the parametric errors (default: the trace's, else 0)")
    parser.add_argument("-o", "--output", required=True, metavar="FILE.png", type=output_file(".png"),
                        help="picture to write")
    add_camera_options(parser, camera="overview", size="640x480")
    parser.set_defaults(run=run)


def add_camera_options(parser: argparse.ArgumentParser, *, camera: str | None = None,
                       size: str | None = None) -> None:
    """Add --camera NAME and --size WxH (pixels, checked when the command line is read).

    Args:
        parser: The subcommand's parser.
        camera: Default camera name, or None when the command picks one per use (shown as such).
        size: Default size "WxH", or None likewise.
    """
    from forcetrace.render.cameras import PRESETS

    names = "|".join(PRESETS)
    parser.add_argument("--camera", default=camera, metavar=names,
                        help=f"view: {', '.join(PRESETS)} or a camera named in the model "
                        f"(default {camera or 'closeup for --video, following the probe; overview for --view'})")
    parser.add_argument("--size", default=size, type=_size, metavar="WxH",
                        help=f"picture size in pixels (default {size or '480x360'})")


def _size(text: str) -> str:
    """argparse type: WxH in pixels (kept as text; `parse_size` reads it)."""
    from forcetrace.errors import RenderError
    from forcetrace.render.offscreen import parse_size

    try:
        parse_size(text)
    except RenderError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def run(args: argparse.Namespace) -> int:
    """Build the workstation, pose it, draw it, write the picture."""
    from forcetrace.inputs.outputs import refuse_overwrites
    from forcetrace.render.offscreen import parse_size

    size = parse_size(args.size)
    refuse_overwrites({"-o": args.output}, db=args.db, inputs={"--shape": args.shape})
    if args.trace is not None:
        rgb = _render_trace(args, size)
    else:
        rgb = _render_shape(args, size)
    from forcetrace.render import save_picture

    wrote(save_picture(rgb, args.output), f"{args.camera} view, {size[0]}x{size[1]} px")
    return 0


def _render_shape(args: argparse.Namespace, size: tuple[int, int]):
    import forcetrace.render as render
    from forcetrace.arm.kinematics import inverse
    from forcetrace.sim import Workstation
    from forcetrace.tracing.config import PAPER_CONFIG

    shape = load_placed_shape(args.shape or DEFAULT_SHAPE, args.place, profile=args.profile or "ideal",
                              geometry=args.arm.geometry)
    with Workstation.from_profile(args.profile or "ideal", shape=shape, seed=args.seed or 0, arm=args.arm) as ws:
        render.pose_arm(ws, inverse(PAPER_CONFIG.safe_p_base_m, ws.nominal_geometry))
        return render.render_workstation(ws, camera=args.camera, size=size)


def _render_trace(args: argparse.Namespace, size: tuple[int, int]):
    import forcetrace.render as render
    from forcetrace.errors import UsageError
    from forcetrace.sim import Workstation
    from forcetrace.store import Library

    if args.shape:
        raise UsageError("give --shape or --trace, not both (a trace knows its shape)")
    if not args.place.is_identity:
        raise UsageError("--place goes with --shape; a trace is drawn where it was traced")
    with Library.open(args.db, readonly=True) as library:
        record, contour = library.trace(args.trace), library.contour(args.trace)
    probe = (record.parameters or {}).get("probe")
    drawn_as = args.profile or record.profile or "ideal"  # unknown (serial): drawn as the default
    with Workstation.from_profile(drawn_as, shape=_recorded_shape(record),
                                  seed=args.seed if args.seed is not None else (record.seed or 0),
                                  probe=probe, table_origin_m=record.table_origin_m, arm=args.arm) as ws:
        if len(contour):
            render.pose_arm(ws, contour.q_rad[-1])
        overlay = render.contour_overlay(contour.p_base_m, contour.f_base_n)
        return render.render_workstation(ws, camera=args.camera, size=size, overlay=overlay)


def _recorded_shape(record):
    """The traced object as stored with the trace (its true outline, default height), or None
    for a part nobody described (a serial trace, an imported contour): then the contour is
    drawn on an empty force table, where it was traced."""
    from pathlib import Path

    from forcetrace.shapes import shape_from_outline

    if not record.outline_table_m:
        return None
    return shape_from_outline(Path(record.shape).stem or "shape", record.outline_table_m)
