"""`forcetrace shell`: the paper's interactive command program (section 2, Figure 6).

Commands are typed by their first letter (or full name) and return: MOVE, HERE, CORRECT, FORCE,
SAFE, ZERO, TRACE, RETRACE, ? (help), Q (quit). Ctrl-X aborts a running command and parks the
arm safely; Ctrl-D quits.

Modules: `io` (prompt and parsing), `commands` (one function per command), `motion` (safe
moves), `abort` (Ctrl-X), `progress` (live TRACE display), `context` (the session), `repl`.
"""

from forcetrace.shell.context import ShellContext
from forcetrace.shell.repl import run_shell

__all__ = ["ShellContext", "run_shell"]
