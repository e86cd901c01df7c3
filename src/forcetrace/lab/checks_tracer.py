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
"""Time limit of one part's trace [s] on the simulator (the reference: about 10 s on one loaded
core)."""

HARDWARE_LIMIT_S = 1800.0
"""Time limit of one part's trace [s] with --robot (a real arm moves in real time)."""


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
        run["kinematics"] = "your" if kinematics is not None else "the nominal (yours do not pass yet)"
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


PAPER_PARAMS = {"f_contact_min_oz": 5.0, "f_jam_oz": 15.0, "f_band_low_oz": None}
"""The paper's thresholds (eqs 70-71) for the unit checks."""


def check_rules(ctx: Context) -> CheckResult:
    """The pure functions on cases worked by hand: eqs 70-75, Figures 9-10."""
    import math

    t = ctx.student("tracer")
    for f, params, want in (((3.0, 4.0), PAPER_PARAMS, False), ((3.0, 4.1), PAPER_PARAMS, True),
                            ((-6.0, 0.0), PAPER_PARAMS, True), ((0.0, 6.0), {**PAPER_PARAMS, "f_contact_min_oz": 7.0}, False)):
        if bool(t.is_contact(f, params)) != want:
            return False, f"is_contact({f}) with F_contact_min {params['f_contact_min_oz']} oz should be {want} (eq 70: |F_xy| > F_contact_min)"
    for params, low_high in ((PAPER_PARAMS, (10.0, 15.0)), ({**PAPER_PARAMS, "f_band_low_oz": 12.0}, (12.0, 15.0)),
                             ({**PAPER_PARAMS, "f_contact_min_oz": 3.0, "f_jam_oz": 13.0}, (8.0, 13.0))):
        got = tuple(t.band(params))
        if not _close(got, low_high, 1e-9):
            return False, f"band() with {params} is {got!r}, should be {low_high} (eq 71)"
    for f, dr, move in (((0.0, 10.0), 0.001, (0.001, 0.0)), ((10.0, 0.0), 0.001, (0.0, -0.001)),
                        ((3.0, -4.0), 0.0005, (-0.0004, -0.0003))):
        got = tuple(t.right_angle_step(f, dr))
        if not _close(got, move, 1e-12):
            return False, (f"right_angle_step({f}, {dr}) is {got!r}, should be {move}: F turned clockwise by "
                           "90 deg, length dr (eqs 72-75 in the base frame)")
    half = math.sqrt(0.5)
    for a, b, unit in (((1.0, 0.0), (0.0, 2.0), (half, half)), ((0.0, -3.0), (4.0, 0.0), (half, -half))):
        got = tuple(t.bisect(a, b))
        if not _close(got, unit, 1e-9):
            return False, f"bisect({a}, {b}) is {got!r}, should be the unit bisector {unit} (Figure 10)"
    circle = t.StopCircle(0.002)
    path = [((0.0, 0.0), False), ((0.001, 0.0), False), ((0.005, 0.0), False), ((0.003, 0.0), False),
            ((0.0015, 0.0), True)]
    for p, want in path:
        if bool(circle.closes(p)) != want:
            return False, (f"StopCircle(0.002).closes({p}) after {[q for q, _ in path[:path.index((p, want))]]} "
                           f"should be {want} (Figure 9: closed on re-entering after having left)")
    return True, ""


def _close(got: tuple[Any, ...], want: tuple[float, float], tolerance: float) -> bool:
    return len(got) == 2 and all(abs(float(g) - w) <= tolerance for g, w in zip(got, want))


def checks_for(count: int, names: tuple[str, ...], *, trace_limit_s: float = TRACE_LIMIT_S) -> tuple[CheckSpec, ...]:
    """The rules' check, then four checks per part (closed, readings in the band, peak force, rms error)."""
    specs = [CheckSpec("eqs 70-75, Figures 9-10", 2, check_rules, 10)]
    for index in range(count):
        label = names[index] if index < len(names) else f"part {index + 1}"
        specs += [CheckSpec(f"{label}: closed", 1, closed(index), trace_limit_s),
                  CheckSpec(f"{label}: readings in the band", 1, in_band(index), 10),
                  CheckSpec(f"{label}: peak force", 1, peak_force(index), 10),
                  CheckSpec(f"{label}: rms error", 1, rms_error(index), 10)]
    return tuple(specs)


def checks(options: dict[str, Any]) -> tuple[CheckSpec, ...]:
    """The tracer exercise: two points for the rules, four per part (the built-in set: 14).

    Raises:
        UsageError: --parts names no directory of lab parts (before anything runs).
    """
    from pathlib import Path

    where = options.get("parts")
    names = tuple(p.name for p in load_parts(None if where is None else Path(where)))
    return checks_for(len(names), names, trace_limit_s=HARDWARE_LIMIT_S if options.get("robot") else TRACE_LIMIT_S)
