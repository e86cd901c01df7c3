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

MAX_RMS_MM = 1.6
"""Largest rms error of the contour against the part's probe-centre path [mm] (the reference:
about 1.0-1.1 mm on the paper profile, mostly the compliance's shrink, larger across x than y as
the paper found; a step not at a right angle to F drifts off by millimetres)."""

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
    skew = (-1.0 / math.sqrt(50.0), 7.0 / math.sqrt(50.0))
    for a, b, unit in (((1.0, 0.0), (0.0, 2.0), (half, half)), ((0.0, -3.0), (4.0, 0.0), (half, -half)),
                       ((6.0, 8.0), (-0.4, 0.3), skew)):
        got = tuple(t.bisect(a, b))
        if not _close(got, unit, 1e-9):
            return False, f"bisect({a}, {b}) is {got!r}, should be the unit bisector {unit} (Figure 10)"
    circle = t.StopCircle(0.002)
    path = [((0.3, -0.05), False), ((0.301, -0.05), False), ((0.305, -0.05), False), ((0.303, -0.05), False),
            ((0.3, -0.0515), True)]
    for p, want in path:
        if bool(circle.closes(p)) != want:
            return False, (f"StopCircle(0.002).closes({p}) after {[q for q, _ in path[:path.index((p, want))]]} "
                           f"should be {want} (Figure 9: closed on re-entering after having left)")
    return True, ""


class ScriptedProbe:
    """A probe for the moves checks: records every move; force(p) comes from a rule."""

    def __init__(self, start: tuple[float, float], rule: Any) -> None:
        self.p, self.rule = start, rule
        self.moves: list[tuple[float, float]] = []
        self.notes: list[str] = []

    def position(self) -> tuple[float, float]:
        return self.p

    def move_to(self, x: float, y: float) -> None:
        if len(self.moves) >= 200:
            raise RuntimeError("more than 200 moves on a scripted probe")
        self.p = (float(x), float(y))
        self.moves.append(self.p)

    def move_by(self, dx: float, dy: float) -> None:
        self.move_to(self.p[0] + dx, self.p[1] + dy)

    def force(self) -> tuple[float, float]:
        fx, fy = self.rule(self.p, len(self.moves))
        return (float(fx), float(fy))

    def note(self, kind: str, detail: str = "") -> None:
        self.notes.append(kind)


MOVES_PARAMS = {"f_contact_min_oz": 5.0, "f_jam_oz": 15.0, "f_band_low_oz": None, "approach_step_m": 0.0006,
                "max_approach_m": 0.006, "step_m": 0.0004, "band_step_m": 0.0001, "max_band_corrections": 12,
                "stop_radius_m": 0.0015, "max_halvings": 6, "max_moves": 6000}
"""The parameters of the scripted-probe checks."""


def check_moves(ctx: Context) -> CheckResult:
    """approach, hold_band, step and regain on scripted probes: the moves Figures 7-10 make."""
    t, c = ctx.student("tracer"), MOVES_PARAMS
    probe = ScriptedProbe((0.0, 0.0), lambda p, n: (0.0, 8.0) if n >= 5 else (0.0, 0.0))
    f = t.approach(probe, (0.0, 1.0), dict(c))
    want = [(0.0, 0.0006 * k) for k in range(1, 6)]
    if f is None or not _path(probe.moves, want):
        return False, f"approach from (0, 0) along +y, contact after 5 steps: moves {_show(probe.moves)}, force {f!r}; want {_show(want)} and the force"
    probe = ScriptedProbe((0.0, 0.0), lambda p, n: (0.0, 0.0))
    if t.approach(probe, (1.0, 0.0), dict(c)) is not None or len(probe.moves) > 11:
        return False, f"approach with nothing to touch must return None after max_approach_m (6 mm: 10 or 11 steps), made {len(probe.moves)} moves"
    for f0, slope, want_y in ((7.0, 2.0, [0.0001, 0.0002]), (17.0, 2.0, [-0.0001, -0.0002])):
        probe = ScriptedProbe((0.0, 0.0), lambda p, n, f0=f0: (0.0, f0 + p[1] / 0.0001 * 2.0))
        f = t.hold_band(probe, (0.0, f0), dict(c))
        want = [(0.0, y) for y in want_y]
        if not _path(probe.moves, want) or f is None or abs(magnitude_of(f) - (11.0 if f0 < 10 else 13.0)) > 1e-6:
            return False, (f"hold_band from |F| = {f0} oz (F along +y, 2 oz per 0.1 mm): moves {_show(probe.moves)}, "
                           f"force {f!r}; want {_show(want)} then |F| {11.0 if f0 < 10 else 13.0} oz (eq 71)")
    probe = ScriptedProbe((0.01, 0.02), lambda p, n: (0.0, 9.0))
    f = t.step(probe, (0.0, 10.0), dict(c))
    if not _path(probe.moves, [(0.0104, 0.02)]) or f is None:
        return False, f"step from (0.01, 0.02) with F = (0, 10) oz moved {_show(probe.moves)}, want [(0.0104, 0.0200)] (F turned clockwise) and the force"
    probe = ScriptedProbe((0.0, 0.0), lambda p, n: (0.0, 2.0))
    if t.step(probe, (0.0, 10.0), dict(c)) is not None:
        return False, "step must return None when the force after the move is below F_contact_min (lost)"
    direction, toward, want = (1.0, 0.0), (0.0, 1.0), []
    for _ in range(3):
        direction = _unit(direction[0] + toward[0], direction[1] + toward[1])
        want.append((0.002 + 0.0004 * direction[0], -0.001 + 0.0004 * direction[1]))
    probe = ScriptedProbe((0.0024, -0.001), lambda p, n: (0.0, 7.0) if n >= 3 else (0.0, 0.0))
    f = t.regain(probe, (0.002, -0.001), (1.0, 0.0), (0.0, 1.0), dict(c))
    if f is None or not _path(probe.moves, want):
        return False, (f"regain from (0.002, -0.001) after a lost step along +x, the force along +y, contact on the third "
                       f"try: moves {_show(probe.moves)}, want {_show(want)} (Figure 10: halve towards the force, "
                       "each try from the origin)")
    probe = ScriptedProbe((0.0004, 0.0), lambda p, n: (0.0, 0.0))
    if t.regain(probe, (0.0, 0.0), (1.0, 0.0), (0.0, 1.0), dict(c)) is not None or len(probe.moves) != 6:
        return False, f"regain with no contact to find must try max_halvings (6) times and return None; it moved {len(probe.moves)} times"
    return True, ""


def _unit(x: float, y: float) -> tuple[float, float]:
    size = (x * x + y * y) ** 0.5
    return (x / size, y / size)


def magnitude_of(f: Any) -> float:
    return float((float(f[0]) ** 2 + float(f[1]) ** 2) ** 0.5)


def _path(got: list[tuple[float, float]], want: list[tuple[float, float]]) -> bool:
    return len(got) == len(want) and all(_close(g, w, 1e-9) for g, w in zip(got, want))


def _show(points: list[tuple[float, float]]) -> str:
    return "[" + ", ".join(f"({x:.4f}, {y:.4f})" for x, y in points[:8]) + (", ..." if len(points) > 8 else "") + "]"


def _close(got: tuple[Any, ...], want: tuple[float, float], tolerance: float) -> bool:
    return len(got) == 2 and all(abs(float(g) - w) <= tolerance for g, w in zip(got, want))


def checks_for(count: int, names: tuple[str, ...], *, trace_limit_s: float = TRACE_LIMIT_S) -> tuple[CheckSpec, ...]:
    """The rules' and the moves' checks, then four checks per part (closed, readings in the band, peak force, rms error)."""
    specs = [CheckSpec("eqs 70-75, Figures 9-10", 2, check_rules, 10),
             CheckSpec("approach, band, step, bisection moves", 2, check_moves, 10)]
    for index in range(count):
        label = names[index] if index < len(names) else f"part {index + 1}"
        specs += [CheckSpec(f"{label}: closed", 1, closed(index), trace_limit_s),
                  CheckSpec(f"{label}: readings in the band", 1, in_band(index), 10),
                  CheckSpec(f"{label}: peak force", 1, peak_force(index), 10),
                  CheckSpec(f"{label}: rms error", 1, rms_error(index), 10)]
    return tuple(specs)


def checks(options: dict[str, Any]) -> tuple[CheckSpec, ...]:
    """The tracer exercise: two points each for the rules and the moves, four per part (the built-in set: 16).

    Raises:
        UsageError: --parts names no directory of lab parts (before anything runs).
    """
    from pathlib import Path

    where = options.get("parts")
    names = tuple(p.name for p in load_parts(None if where is None else Path(where)))
    return checks_for(len(names), names, trace_limit_s=HARDWARE_LIMIT_S if options.get("robot") else TRACE_LIMIT_S)
