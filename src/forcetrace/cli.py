"""The `forcetrace` command line: one subcommand per module in `forcetrace.commands`.

Every error forcetrace raises on purpose is printed as one line on stderr with exit code 2;
argparse's own usage errors also exit 2. A closed stdout (``forcetrace ... | head -1``) ends the
command quietly with exit code 1.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from forcetrace import __version__
from forcetrace.errors import ForcetraceError

COMMANDS = (
    "trace",
    "calibrate",
    "retrace",
    "workspace",
    "model",
    "parts",
    "plot",
    "shell",
    "emulate",
    "render",
    "inspect",
    "sweep",
    "sweep_plot",
    "analyze",
)
"""Subcommand modules under forcetrace.commands; each has ``register(subparsers)``."""


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr and exit code 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand registered."""
    parser = OneLineParser(
        prog="forcetrace",
        description="Robot contour tracing with force feedback (Purdue TR-EE 87-8) on a "
        "simulated or real workstation.",
    )
    parser.add_argument("--version", action="version", version=f"forcetrace {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"forcetrace.commands.{name}").register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand; returns the process exit code."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except ForcetraceError as error:
        print(f"forcetrace: error: {error}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # stdout's reader went (`forcetrace ... | head -1`): end quietly
        from forcetrace.commands.common import silence_stdout

        silence_stdout()
        return 1
    except OSError as error:  # a file that could not be written or read after all
        print(f"forcetrace: error: {error.strerror or error}: {error.filename or ''}".rstrip(": "),
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("forcetrace: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
