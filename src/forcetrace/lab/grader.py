"""`forcetrace lab check`: every exercise's checks, each exercise in its own child process.

The child (`forcetrace.lab.sandbox`) runs the student's code; this process only reads its JSON
lines, so nothing a student writes (an exception, an endless loop, ``sys.exit``, a crash of the
interpreter) can crash the grader: a child past its time limit is killed (its process group) and
the check it was running, and those it had not reached, fail with the reason.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from forcetrace.errors import UsageError
from forcetrace.lab import EXERCISES
from forcetrace.lab.report import Check, Exercise, Grade
from forcetrace.lab.sandbox import CheckSpec, checks_of

STARTUP_S = 30.0
"""Time a child is allowed beyond the sum of its checks' limits (imports, MuJoCo) [s]."""


@dataclass(frozen=True)
class GradeOptions:
    """What `lab check` was asked.

    Attributes:
        exercises: The exercises to run, in the paper's order.
        parts: A directory of lab parts for the tracer (None: the built-in hidden set).
        robot, sensor: Workstation URLs for real hardware (None: the simulator / the emulator).
        extra: Anything else passed to the checks.
    """

    exercises: tuple[str, ...] = EXERCISES
    parts: Path | None = None
    robot: str | None = None
    sensor: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def grade(workspace: Path, options: GradeOptions = GradeOptions()) -> Grade:
    """Run the checks of each exercise in `options` on the workspace.

    Raises:
        UsageError: the workspace is not a directory, an exercise name is unknown, or --parts
            holds no valid lab parts.
    """
    if not workspace.is_dir():
        raise UsageError(f"{workspace}: not a directory; give a workspace made by `forcetrace lab new`")
    unknown = [e for e in options.exercises if e not in EXERCISES]
    if unknown:
        raise UsageError(f"--exercise {unknown[0]!r}: unknown; give one of {', '.join(EXERCISES)}")
    if "tracer" in options.exercises:  # a bad --parts is bad input: say so before anything runs
        from forcetrace.lab.lab_parts import load_parts

        load_parts(options.parts)
    passed: list[str] = []
    exercises = []
    for name in options.exercises:
        settings = {"workspace": str(workspace.resolve()), "parts": None if options.parts is None else str(options.parts),
                    "robot": options.robot, "sensor": options.sensor, "passed": list(passed), **options.extra}
        exercise = run_exercise(name, settings)
        exercises.append(exercise)
        if exercise.score == exercise.max_score:
            passed.append(name)
    return Grade(exercises)


def run_exercise(name: str, settings: dict[str, Any]) -> Exercise:
    """One exercise in a child process with a time limit; never raises for the student's code."""
    specs = checks_of(name, settings)
    cap = settings.get("time_limit_s")
    limit_s = STARTUP_S + sum(min(s.time_limit_s, float(cap or s.time_limit_s)) for s in specs)
    command = [sys.executable, "-m", "forcetrace.lab.sandbox", name, json.dumps(settings)]
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1", "MPLBACKEND": "Agg"}
    t0 = time.monotonic()
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          start_new_session=True, env=env, cwd=settings["workspace"]) as child:
        try:
            out, err = child.communicate(timeout=limit_s)
            reason = None if child.returncode == 0 else f"the grader's child exited with code {child.returncode}"
        except subprocess.TimeoutExpired:
            _kill_group(child)
            out, err = child.communicate()
            reason = f"did not finish within {time.monotonic() - t0:.0f} s and was stopped"
        except BaseException:  # interrupted: never leave the child (and its emulator) running
            _kill_group(child)
            raise
    return collect(name, specs, out, reason, err)


def collect(name: str, specs: list[CheckSpec], out: str, reason: str | None, err: str = "") -> Exercise:
    """The exercise from the child's lines; checks it did not report fail with `reason`."""
    done: dict[str, Check] = {}
    running = None
    for line in out.splitlines():
        try:
            record = json.loads(line)
        except ValueError:
            continue
        if "running" in record:
            running = record["running"]
        elif "check" in record:
            check = Check.from_dict(record["check"])
            done[check.name] = check
    tail = _last_line(err)
    exercise = Exercise(name)
    for spec in specs:
        if spec.name in done:
            exercise.checks.append(done[spec.name])
            continue
        why = reason or "not run"
        if spec.name == running and tail:
            why = f"{why}: {tail}"
        elif spec.name != running:
            why = f"not reached ({why} during '{running}')" if running else why
        exercise.checks.append(Check.of(spec.name, False, why, weight=spec.weight))
    return exercise


def _last_line(text: str) -> str:
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return lines[-1][:200] if lines else ""


def _kill_group(child: subprocess.Popen[str]) -> None:
    """End the child and everything it started (its session: e.g. an emulator)."""
    try:
        os.killpg(child.pid, signal.SIGTERM)
        child.wait(timeout=5)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        try:
            os.killpg(child.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
