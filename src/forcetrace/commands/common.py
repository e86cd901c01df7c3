"""Pieces the subcommands share: option types, the --db option, a summary table."""

from __future__ import annotations

import argparse

DEFAULT_DB = "forcetrace.db"


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} is negative; give a whole number >= 0")
    return value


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
