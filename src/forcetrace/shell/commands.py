"""The shell's commands (paper, "Robot Motion Program"), one function each.

Each takes the session and the text typed after the command name (its data, if given on the
same line; otherwise it prompts). Errors are raised as ForcetraceError and printed by the loop
as one line; nothing moves before a target has been checked.
"""

from __future__ import annotations

import numpy as np

from forcetrace.arm.kinematics import check_limits, correct, forward, inverse, wrist_error_rad
from forcetrace.contour import TraceStatus
from forcetrace.errors import SensorNotInitialised, Unreachable, UsageError
from forcetrace.fixedpoint import format_fixed, parse_point_tenths_mm
from forcetrace.jobs.session import beside_point, trace_and_store
from forcetrace.shell import motion
from forcetrace.shell.console import ask, ask_yes_no, parse_trace_id
from forcetrace.shell.context import ShellContext
from forcetrace.shell.trace_progress import TraceProgress
from forcetrace.tracing.replay import retrace as replay
from forcetrace.units import NEWTONS_PER_OZF, metres_to_tenths_mm, tenths_mm_to_metres

WRIST_TOLERANCE_RAD = float(np.radians(0.5))
"""HERE warns when the wrist is further than this from pointing straight down [rad]."""

METRES_PER_INCH = 0.0254


def fmt_point(p_base_m: np.ndarray) -> str:
    """x y z in metres with the paper's formatted output (4 decimals, i.e. 0.1 mm)."""
    tenths = np.rint(metres_to_tenths_mm(np.asarray(p_base_m, dtype=float))).astype(np.int64)
    return "  ".join(f"{axis} {format_fixed(int(v))}" for axis, v in zip("xyz", tenths))


def move(ctx: ShellContext, rest: str) -> None:
    """MOVE: prompt for x y z [m] (fixed-point formatted input) and move the tip there."""
    text = ask("x y z [m]: ", rest)
    p = np.asarray(tenths_mm_to_metres(parse_point_tenths_mm(text)), dtype=float)
    inverse(p, ctx.geometry)  # Unreachable: an error line, nothing moves
    with ctx.abort:  # up to the safe height, across, straight down: never through the part
        arrived = motion.move_to(ctx, p, should_abort=ctx.abort.pressed)
    if not arrived:
        print("MOVE aborted (Ctrl-X): the arm stopped on the way")
        return
    print(f"moved to {fmt_point(p)} m")


def _travel(ctx: ShellContext, q: np.ndarray, command: str) -> bool:
    """Travel to q (5,) [rad] with Ctrl-X watched; False (and a message) if aborted."""
    with ctx.abort:
        arrived = motion.travel(ctx, q, should_abort=ctx.abort.pressed)
    if not arrived:
        print(f"{command} aborted ({ctx.abort.key}): the arm stopped on the way")
    return arrived


def here(ctx: ShellContext, rest: str) -> None:
    """HERE: joint angles [deg] and the hand's Cartesian position [m]."""
    q = ctx.ws.arm.joints()
    angles = [f"theta{i + 1} {round(float(np.degrees(a)), 2) + 0.0:7.2f}" for i, a in enumerate(q)]
    print("joints " + "  ".join(angles[:3]))  # two lines: each under 80 columns; no "-0.00"
    print("       " + "  ".join(angles[3:]) + "  deg")
    print(f"hand   {fmt_point(motion.tip_position(ctx))} m")
    error = float(wrist_error_rad(q))
    if error > WRIST_TOLERANCE_RAD:
        print(f"warning: the wrist is {np.degrees(error):.1f} deg from pointing straight down; "
              "the hand position is valid only after CORRECT")


def correct_wrist(ctx: ShellContext, rest: str) -> None:
    """CORRECT: theta4 = -(theta2 + theta3), theta5 = -theta1 (eqs 68-69), then move."""
    q = correct(ctx.ws.arm.joints())
    if _travel(ctx, q, "CORRECT"):
            print(f"wrist corrected: theta4 {np.degrees(q[3]):.2f} deg, "
              f"theta5 {np.degrees(q[4]):.2f} deg")


def force(ctx: ShellContext, rest: str) -> None:
    """FORCE: raw counts and ounces of Fx..Tz; offers to initialise the controller first.

    The bias is taken only with the probe at the safe height: biased while it presses on the
    part, the sensor would read that force as zero. Below it, FORCE offers to lift first.
    """
    sensor, link = ctx.ws.sensor, motion.channel(ctx)
    try:
        reading = link.read()
    except SensorNotInitialised:
        if not ask_yes_no("Initialise the force controller (OP, FT)? [y/n] "):
            print("force controller not initialised; FORCE needs it")
            return
        if not _lifted_for_bias(ctx):
            return
        sensor.initialise()
        sensor.bias()
        print("force controller initialised and biased")
        reading = link.read()
    _print_reading(reading)


def _lifted_for_bias(ctx: ShellContext) -> bool:
    """True once the probe is at the safe height (asks to lift it there if it is lower)."""
    z = float(motion.tip_position(ctx)[2])
    safe_z = float(ctx.config.safe_p_base_m[2])
    if z >= safe_z - 1e-3:
        return True
    if not ask_yes_no(f"The probe is down at z = {z:.4f} m and may be pressing on the part; a "
                      f"bias now would read that force as zero. Lift it to z = {safe_z:.4f} m "
                      "first and bias there? [y/n] "):
        print("force controller not initialised: bias it with the probe lifted (SAFE, then FORCE)")
        return False
    report = motion.stop(ctx)
    print(report.text)
    return report.parked


def reset(ctx: ShellContext, rest: str) -> None:
    """RESET: clear a locked-up controller, back off along -F and lift to the safe height."""
    report = motion.stop(ctx)
    print(("arm reset: " if report.parked else "warning: ") + report.text)


def _print_reading(reading) -> None:
    scale = np.array([NEWTONS_PER_OZF] * 3 + [NEWTONS_PER_OZF * METRES_PER_INCH] * 3)
    print("        " + "".join(f"{name:>10}" for name in ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")))
    print("counts  " + "".join(f"{int(c):>10d}" for c in reading.counts))
    print("oz      " + "".join(f"{v:>10.2f}" for v in np.asarray(reading.wrench) / scale)
          + "   (forces oz, torques oz*in; sensor frame)")


def safe(ctx: ShellContext, rest: str) -> None:
    """SAFE: up to the safe height first if below it, then to the safe position."""
    with ctx.abort:
        arrived = motion.go_safe(ctx, should_abort=ctx.abort.pressed)
    if not arrived:
        print(f"SAFE aborted ({ctx.abort.key}): stopped at the safe height")
        return
    print(f"at the safe position {fmt_point(np.asarray(ctx.config.safe_p_base_m))} m")


def zero(ctx: ShellContext, rest: str) -> None:
    """ZERO: the safe position, then the software zero q = 0 (Figure 3) if within limits."""
    q_zero = np.zeros(5)
    with ctx.abort:
        at_safe = motion.go_safe(ctx, should_abort=ctx.abort.pressed)
    if not at_safe:
        print(f"ZERO aborted ({ctx.abort.key}): stopped on the way to the safe position")
        return
    try:
        check_limits(q_zero, ctx.geometry)
    except Unreachable as error:
        print(f"at the safe position; the software zero is outside the joint limits: {error}")
        return
    if _travel(ctx, q_zero, "ZERO"):
        print("at the software zero (all joint angles 0)")


TRACE_DIRECTION_PROMPT = "approach direction dx dy [return: towards the table centre]: "


def trace(ctx: ShellContext, rest: str) -> None:
    """TRACE: from where the arm is (MOVE near the object first, as in the paper), approach
    along the direction asked for (default towards the force-table centre) and learn the
    outline by touch, with live progress, stored in the library.

    The rms error is reported only when a true outline is known (`ctx.truth`).
    """
    from forcetrace.store import Library

    if ctx.shape is not None:  # a simulated part lower than the probe: refused before it moves
        from forcetrace.tracing.runner import check_tall_enough

        check_tall_enough(ctx.shape.height_m, ctx.ws.probe_radius_m, config=ctx.config)
    if ctx.stopped_at_m is not None:
        raise UsageError(f"the last motion was stopped by contact at {fmt_point(ctx.stopped_at_m)} m "
                         "and the probe was lifted there, over or against the part: MOVE it beside "
                         "the part (clear of it) before TRACE")
    with Library.open(ctx.db) as library:  # a bad library is an error before any question
        approach = _approach_from_here(ctx, ask(TRACE_DIRECTION_PROMPT, rest))
        outcome = _run_trace(ctx, library, approach)
    metrics, status = outcome.metrics, outcome.result.contour.status
    if status is TraceStatus.ABORTED:
        print(f"TRACE aborted ({ctx.abort.key}): probe backed off and lifted to the safe height; partial "
              f"trace {outcome.trace_id} kept in {ctx.db}, marked aborted")
    accuracy = ("" if metrics.get("rms_error_mm") is None
                else f", rms error {metrics['rms_error_mm']:.3f} mm against {metrics['truth']}")
    print(f"trace {outcome.trace_id} of {ctx.object_name}: {status}, closed "
          f"{'yes' if metrics['closed'] else 'no'}, {len(outcome.result.contour)} points"
          f"{accuracy} ({outcome.result.message})")


def _approach_from_here(ctx: ShellContext, text: str):
    """The approach from the tip's xy now, along "dx dy" (blank: towards the table centre)."""
    from forcetrace.tracing.approach import approach_from

    from forcetrace.inputs.numeric import DIRECTION_COMPONENT, parse_numbers

    words = text.replace(",", " ").split()
    toward = None
    if words:
        try:
            toward = parse_numbers(",".join(words), allowed=(DIRECTION_COMPONENT,) * 2,
                                   names=("dx", "dy"))
        except UsageError as error:
            raise UsageError(f"{text!r} is not a direction ({error}); give dx dy (two numbers, "
                             "base frame) or return for towards the table centre") from None
    return approach_from(motion.tip_position(ctx)[:2], toward, table_origin_m=ctx.ws.table_origin_m)


def _run_trace(ctx: ShellContext, library, approach):
    """SAFE in short steps (the tracer's own first move to SAFE is then no move), then trace
    with the session's algorithm (built now, with the arm's newest calibration)."""
    from forcetrace.algorithms import build_for_arm, resolve

    algorithm, calibration_id = build_for_arm(resolve(ctx.algorithm), library, arm_key=ctx.arm_key,
                                              geometry=ctx.geometry, config=ctx.config)
    motion.go_safe(ctx)
    try:
        with ctx.abort, TraceProgress() as progress:
            outcome = trace_and_store(
                ctx.ws, library, approach=approach, algorithm=algorithm, config=ctx.config,
                profile=ctx.profile, calibration_id=calibration_id,
                probe=ctx.probe, seed=ctx.seed, shape=ctx.object_name,
                outline_table_m=ctx.truth.vertices_table_m() if ctx.truth else None,
                on_point=progress.on_point, should_abort=ctx.abort.pressed,
                on_recorded=None if ctx.viewer is None else ctx.viewer.on_point,
                measure=ctx.measure, arm=ctx.arm_record)
    finally:
        motion.retreat(ctx)
    return outcome


def retrace(ctx: ShellContext, rest: str) -> None:
    """RETRACE: list the stored traces of this object, ask which one, replay its joint angles."""
    from forcetrace.store import Library

    with Library.open(ctx.db, readonly=True) as library:
        records = _replayable(ctx, library)
        if not rest:
            _list_traces(records)
        trace_id = parse_trace_id(ask("Trace id: ", rest))
        if trace_id not in {r.trace_id for r in records}:
            raise UsageError(f"trace {trace_id} is not one of the listed traces of "
                             f"{ctx.object_name}: give one of {sorted(r.trace_id for r in records)}")
        contour = library.contour(trace_id)
    with ctx.abort:
        result = _replay(ctx, contour)
    if result is not None and not result.completed and not result.message.startswith("aborted"):
        return  # stopped by the force watch or a jam: _replay said what happened
    if result is None or not result.completed:
        done = 0 if result is None else result.moves
        print(f"RETRACE aborted ({ctx.abort.key}) after {done} of {len(contour)} points: probe backed off "
              "and lifted to the safe height")
        return
    print(f"retraced trace {trace_id}: {result.moves} points in {result.sim_time_s:.1f} s "
          "workstation time")


def _replay(ctx: ShellContext, contour):
    """SAFE, over and down beside the first point, replay, back off and lift.

    Returns the RetraceResult, or None if aborted before the replay began.

    The way down ends beside the first point (`forcetrace.jobs.session.beside_point`), against its
    recorded force: the probe comes down outside the area parts lie in, on the far side of that
    point from the part (`motion.outside_the_table`), and goes across to it at the tracing
    height in short watched steps, so a part placed elsewhere than when the contour was made is
    met on its side and the watch stops the probe there (its top, where the probe is stiff,
    would jam the drives within 0.1 mm); the replay's first move goes into contact.
    """
    first = contour.points[0]
    beside = beside_point(first, ctx.geometry)
    outside = motion.outside_the_table(ctx, beside, beside[:2] - forward(first.q_rad, ctx.geometry)[:2])
    abort = ctx.abort.pressed
    if not (motion.go_safe(ctx, should_abort=abort)
            and motion.move_to(ctx, outside, should_abort=abort)
            and motion.line_to(ctx, beside, should_abort=abort)):
        motion.retreat(ctx)
        return None
    watched = motion.arm_watch(ctx)
    result = replay(motion.channel(ctx), ctx.ws.clock, contour, should_abort=abort,
                    watched=watched, watch_every=2)
    if not result.completed and result.message and not result.message.startswith("aborted"):
        report = motion.stop(ctx, f_hint_n=result.f_stop_n)
        print(f"RETRACE stopped: {result.message}; {report.text}")
        return result
    motion.retreat(ctx, f_xy_hint=contour.points[max(result.moves - 1, 0)].f_base_n[:2])
    return result


def _replayable(ctx: ShellContext, library) -> list:
    """Stored traces of this shape, on this table, with points; raises if there are none."""
    origin = np.asarray(ctx.ws.table_origin_m, dtype=float)[:2]
    records = [r for r in library.traces() if r.shape == ctx.object_name and r.points > 0
               and np.allclose(r.table_origin_m, origin, atol=1e-6)]
    if not records:
        raise UsageError(f"{library.path} holds no traces of {ctx.object_name} to retrace: "
                         "run TRACE first")
    return records


def _list_traces(records: list) -> None:
    print(f"{'id':>5}  {'status':<9} {'points':>6}  {'profile':<8} started (UTC)")
    for r in records:
        print(f"{r.trace_id:>5}  {r.status.value:<9} {r.points:>6}  {r.profile or 'unknown':<8} {r.started_utc}")


def help_(ctx: ShellContext, rest: str) -> None:
    """HELP / ?: the commands."""
    for line in HELP_LINES:
        print(line)


HELP_LINES = (
    "commands (first letter or full name, then return; Ctrl-X aborts a running command):",
    "  M MOVE     move the tip to x y z [m] (prompts)",
    "  H HERE     joint angles [deg] and hand position [m]",
    "  C CORRECT  point the wrist straight down, roll parallel to the base y axis",
    "  F FORCE    force/torque readings, raw counts and oz (initialises the sensor if needed)",
    "  S SAFE     move to the safe position above the table",
    "  Z ZERO     safe position, then the software zero",
    "  T TRACE    from here, approach (asks which way) and trace the contour by touch; store it",
    "  R RETRACE  replay a stored contour (asks which)",
    "    RESET    after a jam: reset the controller, back off and lift (type it in full)",
    "  ? HELP     this list",
    "  Q QUIT     leave (also Ctrl-D)",
)

COMMANDS = {"MOVE": move, "HERE": here, "CORRECT": correct_wrist, "FORCE": force, "SAFE": safe,
            "ZERO": zero, "TRACE": trace, "RETRACE": retrace, "RESET": reset, "HELP": help_}
"""Command name -> function(ctx, rest); QUIT is handled by the loop."""

