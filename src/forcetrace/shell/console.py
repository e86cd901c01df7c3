"""Reading what the user types: the prompt, command names, yes/no and trace-id answers."""

from __future__ import annotations

from forcetrace.errors import UsageError

PROMPT = "forcetrace> "

COMMAND_NAMES = ("MOVE", "HERE", "CORRECT", "FORCE", "SAFE", "ZERO", "TRACE", "RETRACE", "RESET",
                 "HELP", "QUIT")
"""Every command; each is typed by its first letter or its full name, in any case (R is
RETRACE: RESET is typed in full)."""

_ALIASES = {"?": "HELP", "EXIT": "QUIT"}


def read_line(prompt: str) -> str | None:
    """One line typed after `prompt`, stripped; None at end of input (Ctrl-D)."""
    try:
        return input(prompt).strip()
    except EOFError:
        return None


def split_command(line: str) -> tuple[str, str]:
    """Split a command line into the command's full name and the rest of the line.

    Args:
        line: e.g. "m", "MOVE 0.3 0 0.05", "r 4", "?".

    Returns:
        (name, rest): name is one of `COMMAND_NAMES`, rest the stripped argument text ("" if none).

    Raises:
        UsageError: an unknown command; the message lists the valid ones.
    """
    word, _, rest = line.strip().partition(" ")
    name = _resolve(word.upper())
    if name is None:
        raise UsageError(f"unknown command {word!r}: type a command's first letter or name, "
                         f"or ? for the list ({' '.join(COMMAND_NAMES)})")
    return name, rest.strip()


def _resolve(word: str) -> str | None:
    if word in _ALIASES:
        return _ALIASES[word]
    if word in COMMAND_NAMES:
        return word
    if len(word) == 1:
        return next((n for n in COMMAND_NAMES if n not in ("HELP", "RESET") and n[0] == word), None)
    return None


def ask(prompt: str, given: str = "") -> str:
    """The argument text already typed on the command line, else one line asked for.

    Raises:
        UsageError: end of input (Ctrl-D) at the question.
    """
    if given:
        return given
    answer = read_line(prompt)
    if answer is None:
        raise UsageError("no answer (end of input)")
    return answer


def ask_yes_no(prompt: str) -> bool:
    """Ask until the answer is y/yes or n/no (case-insensitive); end of input counts as no."""
    while True:
        answer = read_line(prompt)
        if answer is None:
            return False
        if answer.lower() in ("y", "yes"):
            return True
        if answer.lower() in ("n", "no"):
            return False
        print("please answer y or n")


def parse_trace_id(text: str) -> int:
    """A trace id typed by the user: a whole number >= 1.

    Raises:
        UsageError: not such a number.
    """
    text = text.strip()
    if not (text.isascii() and text.isdigit()) or int(text) < 1:
        raise UsageError(f"{text!r} is not a trace id: give one of the listed ids (a whole number)")
    return int(text)
