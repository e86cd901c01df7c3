"""Student code in a child process: ``python -m forcetrace.lab.sandbox EXERCISE OPTIONS_JSON``.

The grader (`forcetrace.lab.grader`) starts one child per exercise. The child imports the
exercise's checks (`forcetrace.lab.checks_<exercise>`), runs them one by one and prints one JSON
line per event on stdout:

    {"running": NAME}                  before a check starts
    {"check": {...Check.as_dict()}}    when it ends (passed or not)

Each check runs under its own time limit (SIGALRM raises `CheckTimeout` inside the student's
code; a trace it interrupts is parked by the tracing loop as any exception is); an exception
is a failed check with the last line of its traceback. The grader kills the child if even that
does not end it, and scores the check that was running, and those not reached, as failed.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import signal
import sys
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any, TextIO

from forcetrace.lab.report import Check


class CheckTimeout(Exception):
    """A check ran past its time limit (an endless loop in the student's code?)."""


class StudentCodeError(Exception):
    """The student's file could not be imported or a function is missing: the hint says which."""


CheckResult = tuple[bool, str]
"""(passed, hint) of one check."""


@dataclass(frozen=True)
class CheckSpec:
    """One check of an exercise: its name, its points, its time limit and the function.

    The function gets the `Context` and returns (passed, hint), or a `Check` (partial points).
    """

    name: str
    weight: float
    run: Callable[[Context], CheckResult | Check]
    time_limit_s: float = 30.0


@dataclass
class Context:
    """What a check is given: the workspace, the grader's options and the modules it loaded.

    Attributes:
        workspace: The student's directory.
        options: The grader's options ("parts", "robot", "sensor", "passed": exercises with full
            marks so far, "time_limit_s": a cap on every check's limit, "first_failure": skip
            the checks after the first failed one, ...).
        cache: Anything a check leaves for the next ones (e.g. the student's traces).
        cleanups: Called (last first) when the exercise's checks are done (close ports, stop
            the emulator), each failure ignored.
    """

    workspace: Path
    options: dict[str, Any]
    cache: dict[str, Any] = field(default_factory=dict)
    cleanups: list[Callable[[], object]] = field(default_factory=list)
    _modules: dict[str, ModuleType] = field(default_factory=dict)

    def student(self, name: str) -> ModuleType:
        """The student's module `name` (kinematics, interfaces, tracer), imported once.

        Raises:
            StudentCodeError: no such file, or importing it raised (the last traceback line).
        """
        if name not in self._modules:
            self._modules[name] = load_student_module(self.workspace / f"{name}.py", name)
        return self._modules[name]


_STUDENT_FILES: set[str] = set()
"""The student's files imported so far (a traceback's line is shown from the innermost of them)."""


def load_student_module(path: Path, name: str) -> ModuleType:
    """Import a student's file under a private module name (so it never shadows forcetrace's).

    Raises:
        StudentCodeError: the file is missing or its import raised.
    """
    if not path.is_file():
        raise StudentCodeError(f"{path.name} is missing from the workspace")
    module_name = f"forcetrace_student_{name}"
    spec = importlib.util.spec_from_file_location(module_name, path)
    if spec is None or spec.loader is None:
        raise StudentCodeError(f"{path.name} is not a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    _STUDENT_FILES.add(str(path))
    try:
        spec.loader.exec_module(module)
    except BaseException as error:  # a student's SyntaxError, NameError, SystemExit ...
        del sys.modules[module_name]
        raise StudentCodeError(f"importing {path.name} failed: {last_line(error)}") from None
    return module


def last_line(error: BaseException) -> str:
    """The last line of the traceback of `error`, with the student file's line if there is one."""
    where = ""
    for frame in reversed(traceback.extract_tb(error.__traceback__)):
        if frame.filename in _STUDENT_FILES:
            where = f" ({Path(frame.filename).name}, line {frame.lineno})"
            break
    if isinstance(error, SyntaxError) and error.lineno:
        where = f" ({Path(error.filename or '?').name}, line {error.lineno})"
    text = traceback.format_exception_only(type(error), error)[-1].strip()
    if isinstance(error, NotImplementedError):
        text = f"{error} is not written yet (NotImplementedError)"
    return " ".join(text.split()) + where


@contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Raise `CheckTimeout` in the main thread after `seconds` [s] (SIGALRM)."""
    def expire(signum: int, frame: Any) -> None:
        raise CheckTimeout(f"did not finish within {seconds:g} s (an endless loop?)")
    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def run_check(spec: CheckSpec, context: Context) -> Check:
    """One check, never raising: an exception or a timeout is a failed check saying so. Its time
    limit is the spec's, or the grader's ``time_limit_s`` option if that is shorter."""
    limit_s = min(spec.time_limit_s, float(context.options.get("time_limit_s") or spec.time_limit_s))
    try:
        with time_limit(limit_s):
            outcome = spec.run(context)
    except CheckTimeout as error:
        return Check.of(spec.name, False, str(error), weight=spec.weight)
    except StudentCodeError as error:
        return Check.of(spec.name, False, str(error), weight=spec.weight)
    except NotImplementedError as error:
        return Check.of(spec.name, False, last_line(error), weight=spec.weight)
    except BaseException as error:  # the student's code raised (or exited): a failed check
        return Check.of(spec.name, False, f"raised {last_line(error)}", weight=spec.weight)
    if isinstance(outcome, Check):
        return outcome
    passed, hint = outcome
    return Check.of(spec.name, passed, hint, weight=spec.weight)


def checks_of(exercise: str, options: dict[str, Any]) -> list[CheckSpec]:
    """The checks of an exercise: `forcetrace.lab.checks_<exercise>.checks(options)` if the
    module has it (e.g. one set per lab part), else its ``CHECKS``."""
    module = importlib.import_module(f"forcetrace.lab.checks_{exercise}")
    if hasattr(module, "checks"):
        return list(module.checks(options))
    return list(module.CHECKS)


_channel: TextIO = sys.stdout
"""Where the grader reads the JSON lines (the real stdout; the student's prints go to stderr)."""


def emit(record: dict[str, Any]) -> None:
    """One JSON line to the grader."""
    _channel.write(json.dumps(record) + "\n")
    _channel.flush()


def main(argv: list[str]) -> int:
    """Run one exercise's checks (see module doc)."""
    global _channel
    _channel, sys.stdout = sys.stdout, sys.stderr
    exercise, options = argv[0], json.loads(argv[1])
    context = Context(Path(options["workspace"]), options)
    only = options.get("check")
    failed = False
    for spec in checks_of(exercise, options):
        if only and spec.name != only:
            continue
        if failed and options.get("first_failure"):
            emit({"check": Check.of(spec.name, False, "not run (stopped at the first failure)",
                                    weight=spec.weight).as_dict()})
            continue
        emit({"running": spec.name})
        check = run_check(spec, context)
        failed = failed or not check.passed
        emit({"check": check.as_dict()})
    for cleanup in reversed(context.cleanups):
        try:
            cleanup()
        except Exception:  # a student's close() that raises: the checks are already reported
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
