"""The command loop: prompt, dispatch, one-line errors, back to the prompt."""

from __future__ import annotations

import signal
import sys
from typing import Any

from forcetrace.errors import ForcetraceError
from forcetrace.shell import motion
from forcetrace.shell.commands import COMMANDS
from forcetrace.shell.console import PROMPT, read_line, split_command
from forcetrace.shell.context import ShellContext


def run_shell(ctx: ShellContext) -> int:
    """Read and run commands until QUIT or end of input; returns the exit code (0).

    No error ends the session: a ForcetraceError (bad input, unreachable point, unreadable
    library, ...) or any other exception is printed as one line and the prompt returns, and so
    does Ctrl-C. SIGTERM and SIGHUP leave through the normal exit path, so the terminal and the
    workstation are always restored and closed; however the session ends (QUIT, Ctrl-D,
    SIGTERM, SIGHUP, an error), the arm is parked first (`park_on_leaving`).
    """
    _enable_line_editing()
    previous = {s: signal.signal(s, _exit_on_signal) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        table = f"{ctx.shape.name} on the force table" if ctx.shape is not None else "serial workstation"
        print(f"forcetrace shell: {table}, library {ctx.db}. "
              "Type ? for the commands, Q to quit.")
        while _one_command(ctx):
            pass
    finally:
        for number in previous:  # a second SIGTERM must not cut the park short
            signal.signal(number, signal.SIG_IGN)
        try:
            _park(ctx)
        finally:
            ctx.abort.restore()
            for number, handler in previous.items():
                signal.signal(number, handler)
    return 0


def _park(ctx: ShellContext) -> None:
    """Back off and lift before leaving, and say so (nothing to say if it was already up); a
    workstation that fails here (its link gone) is said in one line, never a traceback."""
    try:
        was_parked = motion.channel(ctx).is_parked(lift_z_m=float(ctx.config.safe_p_base_m[2]))
        report = motion.park_on_leaving(ctx)
    except Exception as error:  # the session ends anyway: say what is known
        print(f"warning: leaving without parking the arm: {_one_line(error)}", flush=True)
        return
    if not was_parked or not report.parked:
        print(("leaving: " if report.parked else "warning: leaving, ") + report.text, flush=True)


def _one_command(ctx: ShellContext) -> bool:
    """Prompt once and run what was typed; False when the session should end."""
    try:
        line = read_line(PROMPT)
    except KeyboardInterrupt:
        print()
        return True
    if line is None:
        print()
        return False
    if not line:
        return True
    return _dispatch(ctx, line)


def _dispatch(ctx: ShellContext, line: str) -> bool:
    try:
        name, rest = split_command(line)
        if name == "QUIT":
            return False
        COMMANDS[name](ctx, rest)
        if ctx.viewer is not None:
            ctx.viewer.refresh()
        _leave_on_signal(ctx)
    except ForcetraceError as error:
        print(f"error: {_one_line(error)}")
    except KeyboardInterrupt:
        print("\ninterrupted (Ctrl-C); Ctrl-X aborts a running command and parks the arm safely")
    except Exception as error:  # a defect, but the session and the arm must survive it
        print(f"error: unexpected {type(error).__name__}: {_one_line(error)}")
    return True


def _leave_on_signal(ctx: ShellContext) -> None:
    """After a command that SIGTERM or SIGHUP stopped (safely): end the session, non-zero."""
    if ctx.abort.signal in (signal.SIGTERM, signal.SIGHUP):
        print(f"{signal.Signals(ctx.abort.signal).name}: the arm is parked; leaving the shell")
        raise SystemExit(128 + ctx.abort.signal)


def _one_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def _exit_on_signal(number: int, frame: object) -> None:
    raise SystemExit(128 + number)


def _enable_line_editing() -> None:
    """Arrow keys and history at the prompt when the input is a terminal."""
    if sys.stdin.isatty():
        try:
            import readline  # importing it makes input() use it
        except ImportError:
            return
        _ctrl_x_outside_the_key_map(readline)


def _ctrl_x_outside_the_key_map(readline: Any) -> None:
    """Ctrl-X is the shell's abort key, read by `forcetrace.shell.abort` while a command runs;
    at the prompt it must do nothing. Readline's emacs map makes it a prefix (C-x C-u, ...), so
    a Ctrl-X pressed just after a command ended ate the next command's first letter: bound to
    redrawing the line, it is a key of its own."""
    if "libedit" in (readline.__doc__ or ""):
        readline.parse_and_bind("bind ^X ed-redisplay")
    else:
        readline.parse_and_bind(r'"\C-x": redraw-current-line')
