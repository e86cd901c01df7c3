"""Pieces the subcommands share: option types, the --db option, a summary table."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import TYPE_CHECKING

from forcetrace.errors import UsageError
from forcetrace.inputs.numeric import DIRECTION_COMPONENT, Range, parse_number, parse_numbers
from forcetrace.inputs.outputs import DEFAULT_DB, library_files, refuse_overwrites  # noqa: F401 (re-exported)


if TYPE_CHECKING:
    from forcetrace.algorithms import AlgorithmChoice

MAX_INT = 2**63 - 1
"""Largest id or seed accepted (SQLite's INTEGER)."""


def non_negative_int(text: str) -> int:
    """argparse type: an integer from 0 to MAX_INT (`forcetrace.inputs.numeric`)."""
    return int(_read_option(text, Range(0, MAX_INT, integer=True)))


def _read_option(text: str, allowed: Range) -> float:
    try:
        return parse_number(text, allowed=allowed)
    except UsageError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def output_file(*suffixes: str):
    """argparse type: a file path to write, whose folder exists and whose suffix is one of these.

    Checked when the command line is read, so a bad path fails before anything moves.
    """
    def check(text: str) -> str:
        path = Path(text)
        if suffixes and path.suffix.lower() not in suffixes:
            raise argparse.ArgumentTypeError(f"{text!r}: give a file ending in {' or '.join(suffixes)}")
        folder = path.parent if str(path.parent) else Path(".")
        if not folder.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r}: folder {str(folder)!r} does not exist")
        if not os.access(folder, os.W_OK):
            raise argparse.ArgumentTypeError(f"{text!r}: folder {str(folder)!r} is not writable")
        return text
    return check


def positive_int(text: str) -> int:
    """argparse type: an integer from 1 to MAX_INT."""
    return int(_read_option(text, Range(1, MAX_INT, integer=True)))


def add_profile_options(parser: argparse.ArgumentParser, *, default: str = "ideal") -> None:
    """Add --profile (a named workstation profile) and --seed N (which simulated arm: its
    parametric errors and noise)."""
    from forcetrace.sim.profile import PROFILE_NAMES

    parser.add_argument("--profile", default=default, choices=PROFILE_NAMES,
                        help=f"simulated workstation conditions (default {default})")
    parser.add_argument("--seed", type=non_negative_int, default=0,
                        help="seed of noise and parametric errors: which arm (default 0)")


def placement(text: str):
    """argparse type: --place DX,DY,DEG (a `forcetrace.shapes.Placement`)."""
    from forcetrace.errors import ShapeError
    from forcetrace.shapes import parse_placement

    try:
        return parse_placement(text)
    except ShapeError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def add_place_option(parser: argparse.ArgumentParser) -> None:
    """Add --place DX,DY,DEG: where the simulated part stands on the force table (a string
    default, which argparse parses when the option is absent: no shapes import to build it)."""
    parser.add_argument("--place", type=placement, default="0,0,0", metavar="DX,DY,DEG",
                        help="place the shape on the simulated table: rotate DEG degrees CCW about "
                        "the table origin, then shift DX, DY metres (table frame; default 0,0,0)")


SHAPE_OVER_SERIAL = ("the object on a real table is not named; use --truth to measure against a "
                     "known outline")
"""The exit-2 message of --shape with serial devices (issue 12's contract, exact)."""


MAX_POSITION_M = 2.0
"""Largest |X| or |Y| of a point typed in the base frame [m] (the arm reaches under 1 m)."""

def xy_pair(text: str) -> tuple[float, float]:
    """argparse type: "X,Y", a point [m] in the base frame, |X|, |Y| <= MAX_POSITION_M."""
    where = Range(-MAX_POSITION_M, MAX_POSITION_M, unit="m")
    return _read_pair(text, (where, where), ("X", "Y"))


def xy_direction(text: str) -> tuple[float, float]:
    """argparse type: "DX,DY", a direction (components up to 1e6 in size, not both zero)."""
    dx, dy = _read_pair(text, (DIRECTION_COMPONENT, DIRECTION_COMPONENT), ("DX", "DY"))
    if dx == 0.0 and dy == 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a direction; valid: DX,DY, not both 0")
    return dx, dy


def _read_pair(text: str, allowed: tuple[Range, Range], names: tuple[str, str]) -> tuple[float, float]:
    try:
        x, y = parse_numbers(text, allowed=allowed, names=names)
    except UsageError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return x, y


def is_serial(args: argparse.Namespace) -> bool:
    """True when --robot names a serial port (the real workstation, or the emulator)."""
    return getattr(args, "robot", "sim") != "sim"


def add_truth_options(parser: argparse.ArgumentParser) -> None:
    """Add --truth NAME|FILE|none and --truth-place DX,DY,DEG (only measures: `forcetrace.evaluation.metrics`)."""
    parser.add_argument("--truth", metavar="NAME|FILE|none", default=None,
                        help="a known outline to measure the trace against (default in the simulator: "
                        "the simulated object as placed; none: measure nothing)")
    parser.add_argument("--truth-place", type=placement, default=None, metavar="DX,DY,DEG",
                        help="where the --truth outline lies on the table (default 0,0,0)")


def check_object_options(args: argparse.Namespace) -> None:
    """Usage checks of --shape/--place/--truth/--truth-place, before anything opens or moves.

    Raises:
        UsageError: --shape or --place over serial, no --shape in the simulator,
            --truth-place without --truth.
    """
    from forcetrace.errors import UsageError

    if is_serial(args):
        if args.shape is not None:
            raise UsageError(SHAPE_OVER_SERIAL)
        if not args.place.is_identity:
            raise UsageError("--place places the simulated part; on a real table the part is "
                             "where it stands (use --truth-place for a known outline)")
    elif args.shape is None:
        raise UsageError("--shape is required on the simulated workstation: name the object "
                         "on the simulated table (a named shape or a .json/.svg/.dxf file)")
    if args.truth_place is not None and args.truth is None:
        raise UsageError("--truth-place goes with --truth NAME|FILE")


def truth_shape(args: argparse.Namespace, shape):
    """The (placed) outline to measure against: --truth placed by --truth-place, else in the
    simulator the simulated `shape` as placed, else None. Loaded before anything opens or moves.

    Raises:
        ShapeError: an unknown or invalid --truth, or a --truth-place off the table.
    """
    from forcetrace.shapes import NO_PLACEMENT, load_shape, place

    if args.truth is not None and args.truth.lower() == "none":
        return None
    if args.truth is not None:
        return place(load_shape(args.truth), args.truth_place or NO_PLACEMENT)
    return shape


def resolve_truth(known, table_origin_m):
    """`forcetrace.evaluation.metrics.Truth` of the placed Shape `known` on the table at table_origin_m
    [m] (base frame), or None."""
    from forcetrace.evaluation.metrics import Truth

    return None if known is None else Truth.of_shape(known, table_origin_m)


def add_db_option(parser: argparse.ArgumentParser) -> None:
    """Add --db FILE (the SQLite part library, default forcetrace.db)."""
    parser.add_argument("--db", default=DEFAULT_DB, metavar="FILE",
                        help=f"part library (SQLite) file (default {DEFAULT_DB})")


def print_summary(title: str, summary: dict) -> None:
    """Print a dict as a two-column rich table."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title, show_header=False)
    for key, value in summary.items():
        table.add_row(key, f"{value:.4g}" if isinstance(value, float) else str(value))
    Console().print(table)


def arm_spec(text: str):
    """argparse type: --arm NAME|FILE.toml, the arm's checked description (`forcetrace.arms`),
    read when the command line is read; one-line error otherwise."""
    from forcetrace.arms import load_arm
    from forcetrace.errors import ArmError

    try:
        return load_arm(text)
    except ArmError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def add_arm_option(parser: argparse.ArgumentParser) -> None:
    """Add --arm NAME|FILE.toml: which arm (a shipped one or a file, see `forcetrace arms`); the
    default is the registry's default arm (a string default, parsed by argparse)."""
    from forcetrace.arms import DEFAULT_ARM_NAME

    parser.add_argument("--arm", type=arm_spec, default=DEFAULT_ARM_NAME, metavar="NAME|FILE.toml",
                        help=f"the arm: a name from `forcetrace arms list` or an arm file (default "
                        f"{DEFAULT_ARM_NAME})")


def add_workstation_options(parser: argparse.ArgumentParser) -> None:
    """Add --robot sim|serial:PORT, --sensor sim|serial:PORT (default: the simulator) and --arm."""
    add_arm_option(parser)
    parser.add_argument("--robot", default="sim", metavar="sim|serial:PORT",
                        help="the arm: the simulator (default) or a controller on a serial port")
    parser.add_argument("--sensor", default=None, metavar="sim|serial:PORT|netft://HOST[:PORT]",
                        help="the force controller, or an ATI Net F/T (default: like --robot)")


def open_workstation(args: argparse.Namespace, shape, *, profile: str, seed: int,
                     probe: str | None = None, table_origin_m=None):
    """The simulated workstation, or the serial one when --robot/--sensor name ports.

    With serial devices there is no shape (None): the object is wherever the hardware (or the
    emulator) has it. Returns an unopened context manager.

    Raises:
        UsageError: one of --robot/--sensor is sim and the other serial, a malformed port, or
            the simulator without a shape.
    """
    from forcetrace.errors import UsageError

    sensor = args.sensor if args.sensor is not None else args.robot
    if args.robot == "sim" and sensor == "sim":
        from forcetrace.sim import DEFAULT_TABLE_ORIGIN_M, Workstation

        if shape is None:
            raise UsageError("the simulated workstation needs an object on its table: give --shape")

        origin = DEFAULT_TABLE_ORIGIN_M if table_origin_m is None else table_origin_m
        return Workstation.from_profile(profile, shape=shape, seed=seed, probe=probe,
                                        table_origin_m=origin, arm=args.arm)
    if "sim" in (args.robot, sensor):
        raise UsageError("--robot and --sensor must both be sim, or serial:PORT and serial:PORT or "
                         "netft://HOST[:PORT]")
    return _serial_workstation(args.robot, sensor, profile=profile, table_origin_m=table_origin_m,
                               geometry=args.arm.geometry)


def _serial_workstation(robot: str, sensor: str, *, profile: str, table_origin_m, geometry):
    from forcetrace.hardware.hardware_workstation import HardwareWorkstation, serial_port
    from forcetrace.sim import DEFAULT_TABLE_ORIGIN_M
    from forcetrace.sim.profile import Profile

    origin = DEFAULT_TABLE_ORIGIN_M if table_origin_m is None else table_origin_m
    return HardwareWorkstation(serial_port(robot, "--robot"), sensor, table_origin_m=origin,
                               probe_radius_m=Profile.named(profile).probe_radius_m, geometry=geometry)


def printable(text: object) -> str:
    """`text` with control characters (terminal escape codes, newlines, ...) shown escaped,
    so a stored name can never drive the terminal: "a\\x1b[2Jb" prints as a\\x1b[2Jb."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in str(text))


def wrote(path, what: str = "") -> None:
    """Say on stderr, once, that a file was written: ``wrote PATH (WHAT)``."""
    import sys

    print(f"wrote {path}" + (f" ({what})" if what else ""), file=sys.stderr)


class StdoutWatch:
    """Writes to stdout that notice a closed pipe (``forcetrace ... | head -1``).

    On the first BrokenPipeError stdout is pointed at the null device (so nothing later, not even
    the interpreter's last flush, complains) and `is_closed` turns True: a trace polls it as its
    abort flag and ends backed off and lifted.
    """

    def __init__(self) -> None:
        self.closed = False

    def is_closed(self) -> bool:
        """True once stdout's reader has gone."""
        return self.closed

    def write(self, text: str) -> None:
        """Write and flush `text`, unless stdout is closed."""
        import sys

        if self.closed:
            return
        try:
            sys.stdout.write(text)
            sys.stdout.flush()
        except BrokenPipeError:
            self.closed = True
            silence_stdout()


def silence_stdout() -> None:
    """Point stdout (file descriptor 1 and sys.stdout) at the null device, after its reader went."""
    import sys

    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.close(devnull)
    sys.stdout = open(1, "w", closefd=False)


def algorithm_spec(text: str) -> AlgorithmChoice:
    """argparse type: --algorithm NAME | PATH.py:FACTORY | MODULE:FACTORY (`forcetrace.algorithms`),
    resolved (and a plug-in imported) when the command line is read; one-line error otherwise."""
    from forcetrace.algorithms import resolve

    try:
        return resolve(text)
    except UsageError as error:
        raise argparse.ArgumentTypeError(str(error).removeprefix("--algorithm ")) from None


def add_algorithm_option(parser: argparse.ArgumentParser, *, default: str = "paper",
                         step_timeout: bool = True) -> None:
    """Add --algorithm SPEC (a registered name or a plug-in, see `forcetrace.algorithms`) and
    --step-timeout SECONDS (read with `chosen_algorithm`)."""
    from forcetrace.plugin import DEFAULT_STEP_TIMEOUT_S

    parser.add_argument("--algorithm", type=algorithm_spec, default=default, metavar="SPEC",
                        help=f"tracing algorithm: paper, improved, an installed plug-in, "
                        f"PATH.py:FACTORY or MODULE:FACTORY (default {default})")
    if not step_timeout:
        return
    parser.add_argument("--step-timeout", type=float, default=DEFAULT_STEP_TIMEOUT_S, metavar="SECONDS",
                        help="a plug-in algorithm's own wall time per strategy call before the "
                        f"trace stops parked (default {DEFAULT_STEP_TIMEOUT_S:g}; the arm's moves "
                        "are not counted)")


def chosen_algorithm(args: argparse.Namespace) -> AlgorithmChoice:
    """--algorithm with --step-timeout's limit on a plug-in's calls (exit 2 for a bad value)."""
    from forcetrace.plugin.watch import PluginLimits

    return args.algorithm.limited(PluginLimits(step_timeout_s=args.step_timeout))

