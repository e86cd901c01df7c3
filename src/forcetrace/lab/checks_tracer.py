"""Exercise 3 checks: the student's tracer on lab parts the student has not seen.

Each part is traced once (in its "closed" check, with that check's time limit) by the student's
tracer.py over the one loop (`forcetrace.lab.student_api`), with the student's kinematics once
they pass the kinematics checks (else the nominal float kinematics, and the hint says so); the
other checks of the part read that run. The part's drawing only measures the finished run.
"""

from __future__ import annotations

from typing import Any

from forcetrace.lab.lab_parts import LabPart, load_parts
from forcetrace.lab.sandbox import CheckResult, CheckSpec, Context

MIN_READINGS_IN_BAND = 0.6
"""Share of the readings after first contact that must lie in the band (eq 71) (the reference
tracer: about 0.8 on the paper profile)."""

MAX_PEAK_OZ = 25.0
"""Highest |F_xy| a trace may reach [oz] (the reference: about 18 oz; the watchdog stops at 30)."""

MAX_RMS_MM = 1.0
"""Largest rms error of the contour against the part's probe-centre path [mm] (the reference:
about 0.6 mm on the paper profile, mostly the compliance's shrink)."""

TRACE_LIMIT_S = 120.0
"""Time limit of one part's trace [s] (the reference: about 10 s on one loaded core)."""


def student_kinematics_ready(ctx: Context) -> bool:
    """Whether the student's kinematics pass forward, inverse and unreachable (run once)."""
    if "kinematics_ready" not in ctx.cache:
        from forcetrace.lab import checks_kinematics as kc

        try:
            ready = all(check(ctx)[0] for check in (kc.check_forward, kc.check_inverse, kc.check_unreachable))
        except Exception:
            ready = False
        ctx.cache["kinematics_ready"] = ready
    return bool(ctx.cache["kinematics_ready"])


def parts(ctx: Context) -> list[LabPart]:
    """The lab parts (--parts DIR or the built-in set)."""
    if "parts" not in ctx.cache:
        from pathlib import Path

        where = ctx.options.get("parts")
        ctx.cache["parts"] = load_parts(None if where is None else Path(where))
    return list(ctx.cache["parts"])


def traced(ctx: Context, index: int) -> dict[str, Any]:
    """The run of part `index` (traced on first use)."""
    key = f"run-{index}"
    if key not in ctx.cache:
        from forcetrace.lab.runs import trace_part
        from forcetrace.lab.student_api import student_algorithm

        tracer = ctx.student("tracer")
        kinematics = ctx.student("kinematics") if student_kinematics_ready(ctx) else None
        algorithm = student_algorithm(tracer, dict(tracer.PARAMS), kinematics_module=kinematics)
        ctx.cache[key] = None  # a trace that raises or runs out of time leaves None
        run = trace_part(parts(ctx)[index], algorithm, robot=ctx.options.get("robot"), sensor=ctx.options.get("sensor"))
        run["kinematics"] = "yours" if kinematics is not None else "nominal (yours do not pass yet)"
        ctx.cache[key] = run
    run = ctx.cache[key]
    if run is None:
        raise RuntimeError("no trace of this part: its 'closed' check did not finish")
    return dict(run)


def _where(run: dict[str, Any]) -> str:
    return f"on part '{run['part']}' ({run['kinematics']} kinematics)"


def closed(index: int) -> Any:
    """Check: the trace closed (Figure 9) and ended parked."""
    def check(ctx: Context) -> CheckResult:
        run = traced(ctx, index)
        if not run["parked"]:
            return False, f"{_where(run)}: the arm was not left parked ({run['message']})"
        if not run["closed"]:
            return False, f"{_where(run)}: not closed: {run['message']} (the arm was backed off and lifted)"
        return True, ""
    return check


def in_band(index: int) -> Any:
    """Check: enough readings inside the band (eq 71)."""
    def check(ctx: Context) -> CheckResult:
        run = traced(ctx, index)
        share = float(run["reading_band_fraction"] or 0.0)
        return share >= MIN_READINGS_IN_BAND, (
            f"{_where(run)}: {share:.0%} of the readings in the band (eq 71), at least "
            f"{MIN_READINGS_IN_BAND:.0%} wanted: look at hold_band and band")
    return check


def peak_force(index: int) -> Any:
    """Check: the peak |F_xy| stays below MAX_PEAK_OZ."""
    def check(ctx: Context) -> CheckResult:
        run = traced(ctx, index)
        peak = float(run["max_force_oz"])
        return peak <= MAX_PEAK_OZ, (f"{_where(run)}: peak force {peak:.1f} oz, at most {MAX_PEAK_OZ:g} oz "
                                     f"({run['message']})")
    return check


def rms_error(index: int) -> Any:
    """Check: the contour's rms error against the part's drawing."""
    def check(ctx: Context) -> CheckResult:
        run = traced(ctx, index)
        rms = run["rms_error_mm"]
        if rms is None:
            return False, f"{_where(run)}: no points recorded ({run['message']})"
        return rms <= MAX_RMS_MM, (f"{_where(run)}: rms error {rms:.2f} mm against the part, at most "
                                   f"{MAX_RMS_MM:g} mm: is the step at a right angle to F (eqs 72-75)?")
    return check


def checks_for(count: int, names: tuple[str, ...]) -> tuple[CheckSpec, ...]:
    """Four checks per part (closed, readings in the band, peak force, rms error)."""
    specs = []
    for index in range(count):
        label = names[index] if index < len(names) else f"part {index + 1}"
        specs += [CheckSpec(f"{label}: closed", 1, closed(index), TRACE_LIMIT_S),
                  CheckSpec(f"{label}: readings in the band", 1, in_band(index), 10),
                  CheckSpec(f"{label}: peak force", 1, peak_force(index), 10),
                  CheckSpec(f"{label}: rms error", 1, rms_error(index), 10)]
    return tuple(specs)


def checks(options: dict[str, Any]) -> tuple[CheckSpec, ...]:
    """The tracer exercise: four points per part (the built-in set: 12).

    Raises:
        UsageError: --parts names no directory of lab parts (before anything runs).
    """
    from pathlib import Path

    where = options.get("parts")
    names = tuple(p.name for p in load_parts(None if where is None else Path(where)))
    return checks_for(len(names), names)
