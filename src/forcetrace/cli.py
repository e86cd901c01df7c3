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
    "lab",
    "arms_command",
    "analyze",
)
"""Subcommand modules under forcetrace.commands; each has ``register(subparsers)``."""


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr and exit code 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def _parse_optional(self, arg_string):
        """A comma list starting with a negative number (``--place -0.01,0.005,10``) is a
        value, not an option: every comma-list option takes it after a space as after '='."""
        from forcetrace.inputs.numeric import looks_like_number_list

        if looks_like_number_list(arg_string):
            return None
        return super()._parse_optional(arg_string)

    def _get_values(self, action, arg_strings):
        """``--seed=--`` is no value (argparse drops the '--' and would hand on an empty list,
        unconverted): a one-line usage error like ``--seed`` alone."""
        if action.option_strings and action.nargs is None and arg_strings in (["--"], []):
            self.error(f"argument {'/'.join(action.option_strings)}: expected one argument")
        return super()._get_values(action, arg_strings)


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
