"""Every shell command the docs show runs, and exits as the docs say.

The rules (docs/development.md, "Writing these docs"): a fenced block in README.md or
docs/**/*.md marked ``sh``, ``shell``, ``bash`` or ``console``, or unmarked and starting with a
``forcetrace``, ``python3`` or ``$ `` line, is runnable unless the line before it is
``<!-- no-run: REASON -->``. Each non-comment line of a runnable block (a trailing
backslash continues it) is one command that must call ``forcetrace`` or ``python3``; it runs with
bash in a fresh temporary directory per page (a copy of examples/ in it, the part library
``forcetrace.db`` there), in page order, and must exit 0 or the code of a trailing
``# exit N``. A command with ``--json`` must end its stdout with one strict JSON object.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from processes import gl_problem

ROOT = Path(__file__).resolve().parents[1]
SHELL_LANGUAGES = {"sh", "shell", "bash", "console"}
LOOKS_LIKE_A_COMMAND = re.compile(r"^(\$ |forcetrace(\s|$)|python3(\s|$))")
NO_RUN = re.compile(r"^<!--\s*no-run:(?P<reason>.*?)-->\s*$")
CALLS_FORCETRACE_OR_PYTHON = re.compile(r"(^|[|;&]\s*|\$\(\s*)(forcetrace|python3)(\s|$)")
EXPECTED_EXIT = re.compile(r"\s+#\s*exit\s+(?P<code>\d+)\s*$")
FENCE = re.compile(r"^(?P<fence>```+|~~~+)\s*(?P<language>[\w+-]*)")
COMMAND_TIMEOUT_S = 300
"""Generous: a loaded 2-core machine runs a documented command 5-10 times slower than idle."""


@dataclass(frozen=True)
class DocCommand:
    """One command of a runnable block: where it is, what to run, the exit code it must give."""

    page: str
    line: int
    text: str
    exit_code: int


@dataclass(frozen=True)
class SkippedBlock:
    """A block marked ``<!-- no-run: REASON -->``."""

    page: str
    line: int
    reason: str


def parse_page(page: str, text: str) -> tuple[list[DocCommand], list[SkippedBlock]]:
    """The runnable commands and the skipped blocks of one markdown page, in page order.

    Args:
        page: The page's name, for messages.
        text: The page's markdown.

    Raises:
        ValueError: a runnable line that calls neither forcetrace nor python3, or a fence
            that is never closed.
    """
    commands: list[DocCommand] = []
    skipped: list[SkippedBlock] = []
    lines = text.splitlines()
    previous = ""
    i = 0
    while i < len(lines):
        opening = FENCE.match(lines[i].strip())
        if not opening:
            if lines[i].strip():
                previous = lines[i].strip()
            i += 1
            continue
        fence, language, start = opening["fence"], opening["language"].lower(), i + 1
        body: list[tuple[int, str]] = []
        i += 1
        while i < len(lines) and not lines[i].strip().startswith(fence):
            body.append((i + 1, lines[i]))
            i += 1
        if i == len(lines):
            raise ValueError(f"{page}:{start}: a fenced block is never closed")
        i += 1
        marker = NO_RUN.match(previous)
        previous = ""
        if not _runnable(language, body):
            continue
        if marker:
            skipped.append(SkippedBlock(page, start, marker["reason"].strip()))
            continue
        commands += _commands_of_block(page, body)
    return commands, skipped


def _runnable(language: str, body: list[tuple[int, str]]) -> bool:
    """A shell block, or an unmarked one whose first command-like line is a command."""
    if language in SHELL_LANGUAGES:
        return True
    if language:
        return False
    first = next((line.strip() for _, line in body
                  if line.strip() and not line.strip().startswith("#")), "")
    return bool(LOOKS_LIKE_A_COMMAND.match(first))


def _commands_of_block(page: str, body: list[tuple[int, str]]) -> list[DocCommand]:
    """The commands of one runnable block (continuation lines joined)."""
    commands: list[DocCommand] = []
    pending: list[str] = []
    first_line = 0
    for number, raw in body:
        line = raw.strip()
        if not pending and (not line or line.startswith("#")):
            continue
        if not pending:
            first_line = number
        line = line.removeprefix("$ ") if not pending else line
        if line.endswith("\\"):
            pending.append(line[:-1].strip())
            continue
        full = " ".join(pending + [line])
        pending = []
        expected = EXPECTED_EXIT.search(full)
        command = full[: expected.start()] if expected else full
        if not CALLS_FORCETRACE_OR_PYTHON.search(command):
            raise ValueError(f"{page}:{first_line}: {command!r} calls neither forcetrace nor "
                             "python3; mark the block <!-- no-run: REASON --> if it cannot run")
        commands.append(DocCommand(page, first_line, command.strip(),
                                   int(expected["code"]) if expected else 0))
    if pending:
        raise ValueError(f"{page}:{first_line}: the block ends inside a continued line")
    return commands


def doc_pages() -> list[Path]:
    """README.md and every page of docs/."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def _page_name(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


PAGES = {_page_name(p): parse_page(_page_name(p), p.read_text(encoding="utf-8")) for p in doc_pages()}
RUNNABLE_PAGES = sorted(name for name, (commands, _) in PAGES.items() if commands)


def _needs_gl(command: str) -> bool:
    return bool(re.search(r"\bforcetrace render\b|--video\b|--view\b", command))


def _environment() -> dict[str, str]:
    """This interpreter's forcetrace and python3 first on PATH; plots without a display."""
    bin_dir = str(Path(sys.executable).parent)
    return {**os.environ, "PATH": bin_dir + os.pathsep + os.environ.get("PATH", ""),
            "MPLBACKEND": "Agg", "COLUMNS": "120"}


def _assert_strict_json_line(command: DocCommand, stdout: str) -> None:
    def refuse(constant: str) -> None:
        raise ValueError(f"{constant} is not JSON")

    last = stdout.strip().splitlines()[-1] if stdout.strip() else ""
    try:
        json.loads(last, parse_constant=refuse)
    except ValueError as error:
        pytest.fail(f"{command.page}:{command.line}: `{command.text}` printed no strict JSON line "
                    f"last ({error}): {last[:200]!r}")


@pytest.mark.parametrize("page", RUNNABLE_PAGES)
def test_every_documented_command_runs(page: str, tmp_path: Path) -> None:
    commands, _ = PAGES[page]
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    env = _environment()
    for command in commands:
        if _needs_gl(command.text) and (problem := gl_problem()) is not None:
            pytest.skip(f"{page}:{command.line} needs OpenGL: {problem}")
        done = subprocess.run(["bash", "-c", command.text], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=COMMAND_TIMEOUT_S,
                              stdin=subprocess.DEVNULL)
        assert done.returncode == command.exit_code, (
            f"{page}:{command.line}: `{command.text}` exited {done.returncode}, the docs say "
            f"{command.exit_code}\nstderr: {done.stderr[-2000:]}")
        if "--json" in command.text.split() and command.exit_code != 2:
            _assert_strict_json_line(command, done.stdout)
        if command.exit_code == 2:
            message = [line for line in done.stderr.splitlines() if line.strip()]
            assert len(message) == 1 and "Traceback" not in done.stderr, (
                f"{page}:{command.line}: bad input should be one line on stderr: {done.stderr!r}")


def test_skipped_blocks_say_why() -> None:
    for page, (_, skipped) in PAGES.items():
        for block in skipped:
            assert block.reason, f"{page}:{block.line}: <!-- no-run: --> needs a reason"


def test_the_docs_show_commands_that_run() -> None:
    # Guards the extraction itself: the pages a user starts from have commands that are run.
    assert {"README.md", "docs/index.md", "docs/guide/trace.md", "docs/guide/inspect.md"} <= set(RUNNABLE_PAGES)


SAMPLE = """\
Text.

```sh
# a comment
forcetrace trace --shape square \\
    --json
forcetrace plot 9 -o x.png  # exit 2
$ printf 'q\\n' | forcetrace shell
```

<!-- no-run: needs the hardware -->
```sh
forcetrace trace --robot serial:/dev/ttyUSB0
```

```python
print("shown, not run")
```

```text
forcetrace trace [--shape NAME]
```

```
theta1 = atan2(y, x)
```
"""


def test_parse_page_reads_the_rules() -> None:
    commands, skipped = parse_page("sample.md", SAMPLE)
    assert [(c.line, c.text, c.exit_code) for c in commands] == [
        (5, "forcetrace trace --shape square --json", 0),
        (7, "forcetrace plot 9 -o x.png", 2),
        (8, "printf 'q\\n' | forcetrace shell", 0),
    ]
    assert skipped == [SkippedBlock("sample.md", 12, "needs the hardware")]


@pytest.mark.parametrize("block", [
    "```sh\npip install forcetrace\n```\n",
    "```\nforcetrace trace\nls -l\n```\n",
    "```sh\nforcetrace trace \\\n```\n",
    "```sh\nforcetrace trace\n",
])
def test_parse_page_refuses_what_it_cannot_run(block: str) -> None:
    with pytest.raises(ValueError):
        parse_page("bad.md", block)
