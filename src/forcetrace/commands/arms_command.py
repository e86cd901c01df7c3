"""`forcetrace arms list [--json]` and `forcetrace arms show NAME|FILE.toml [--toml] [--json]`: the
arms forcetrace knows (`forcetrace.arms`), and one arm's description.

``show --toml`` prints the arm file itself: save it, edit it, and give it to any command as
``--arm FILE.toml`` (docs/arms.md). A bad name or file is a one-line error, exit 2.
"""

from __future__ import annotations

import argparse
import sys

from forcetrace.strictjson import dumps


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `arms` subcommand (with `list` and `show`)."""
    parser = subparsers.add_parser("arms", help="list the known arms, show one as TOML")
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="list|show")
    listing = verbs.add_parser("list", help="the shipped arms (the default marked)")
    listing.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    listing.set_defaults(run=run_list)
    show = verbs.add_parser("show", help="one arm's description")
    show.add_argument("arm", metavar="NAME|FILE.toml", help="a shipped arm's name or an arm file")
    form = show.add_mutually_exclusive_group()
    form.add_argument("--toml", action="store_true", help="print the arm file (round-trips)")
    form.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    show.set_defaults(run=run_show)


def run_list(args: argparse.Namespace) -> int:
    """Print the shipped arms: name, library key, link lengths; the default marked."""
    from forcetrace.arms import DEFAULT_ARM_NAME, arm_names, named_arm

    arms = [named_arm(name) for name in arm_names()]
    if args.json:
        sys.stdout.write(dumps({"default": DEFAULT_ARM_NAME, "arms": [
            {"name": arm.name, "key": arm.key, "default": arm.name == DEFAULT_ARM_NAME} for arm in arms]}) + "\n")
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title="arms (forcetrace arms show NAME --toml)")
    for column in ("name", "key", "l1..l5 (mm)", ""):
        table.add_column(column)
    for arm in arms:
        links = " ".join(f"{1e3 * getattr(arm, f'l{i}_m'):g}" for i in range(1, 6))
        table.add_row(arm.name, arm.key, links, "default" if arm.name == DEFAULT_ARM_NAME else "")
    Console().print(table)
    return 0


def run_show(args: argparse.Namespace) -> int:
    """Print one arm: as its TOML file, as JSON, or as a table."""
    from forcetrace.arms import load_arm
    from forcetrace.commands.common import print_summary

    arm = load_arm(args.arm)
    if args.toml:
        sys.stdout.write(arm.to_toml())
    elif args.json:
        sys.stdout.write(dumps(arm.record()) + "\n")
    else:
        print_summary(f"arm {arm.name} ({arm.key})", {key: value if not isinstance(value, list) else
                                                      " ".join(f"{v:g}" for v in value)
                                                      for key, value in arm.as_dict().items()})
    return 0
