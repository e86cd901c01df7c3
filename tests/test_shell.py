"""`forcetrace shell`: the paper's command program, driven as a person would (pexpect over a pty).

The pty tests spawn `python -m forcetrace.cli shell` on the MuJoCo workstation; the in-process
tests check the commands' safety rules on the plain reference workstation (tests/fakes.py).
"""

import json
import os
import signal
import subprocess
import sys
import termios
from pathlib import Path

import numpy as np
import pexpect
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fakes import FakeWorkstation
from forcetrace.arm import parking
from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, forward, inverse, wrist_error_rad
from forcetrace.arm.paths import LINE_STEP_M
from forcetrace.contour import TraceStatus
from forcetrace.errors import Unreachable, UsageError
from forcetrace.shapes import load_shape
from forcetrace.shell import ShellContext, commands, motion
from forcetrace.shell.abort import AbortKey
from forcetrace.shell.console import COMMAND_NAMES, split_command
from forcetrace.store import Library
from forcetrace.tracing.config import PAPER_CONFIG

SRC = Path(__file__).resolve().parents[1] / "src"
PROMPT = "forcetrace> "
SAFE_Z_M = PAPER_CONFIG.safe_p_base_m[2]
NUMBER = r"(-?\d+\.\d+)"


# --- through a pseudo-terminal ------------------------------------------------------------------


def spawn_shell(*args: str, then: str | None = None) -> pexpect.spawn:
    """`forcetrace shell ARGS` on a pty, 200 columns wide (src on PYTHONPATH for development).

    Args:
        args: The shell's options.
        then: A /bin/sh command run on the same terminal after the shell exits (e.g. stty -a).
    """
    env = {**os.environ, "TERM": "xterm",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(SRC), os.environ.get("PYTHONPATH")]))}
    argv = [sys.executable, "-m", "forcetrace.cli", "shell", *args]
    if then is not None:
        argv = ["/bin/sh", "-c", " ".join(argv) + "; " + then]
    child = pexpect.spawn(argv[0], argv[1:], env=env, encoding="utf-8", timeout=30,
                          dimensions=(40, 200))
    child.expect_exact(PROMPT)
    return child


def run(child: pexpect.spawn, line: str, *expected: str) -> str:
    """Type a command line, wait for each expected regex in turn, then for the next prompt.

    Returns the output from the last expected match to the prompt; ``child.last`` holds the
    last match.
    """
    child.sendline(line)
    child.last = None
    for pattern in expected:
        child.expect(pattern)
        child.last = child.match
    child.expect_exact(PROMPT)
    return child.before


def quit_shell(child: pexpect.spawn) -> int:
    child.sendline("q")
    child.expect(pexpect.EOF)
    child.close()
    return child.exitstatus


def hand_position(child: pexpect.spawn) -> np.ndarray:
    """HERE's hand coordinates x, y, z [m]."""
    run(child, "HERE", r"hand\s+x " + NUMBER + r"\s+y " + NUMBER + r"\s+z " + NUMBER)
    return np.array([float(v) for v in child.last.groups()])


def joint_angles(child: pexpect.spawn) -> np.ndarray:
    """HERE's joint angles theta1..theta5 [deg]."""
    run(child, "h", r"joints" + "".join(rf"\s+theta{i}\s+" + NUMBER for i in range(1, 6)) + r"\s+deg")
    return np.array([float(v) for v in child.last.groups()])


def test_here_move_errors_force_zero_and_quit(tmp_path):
    child = spawn_shell("--db", str(tmp_path / "lib.db"))
    start = hand_position(child)
    child.sendline("m")
    child.expect(r"x y z \[m\]: ")  # MOVE prompts for its data
    child.sendline("0.5 0.5 0.5")
    child.expect(r"error: point \(0\.5000, 0\.5000, 0\.5000\) m is unreachable")
    child.expect_exact(PROMPT)
    out = run(child, "MOVE 0.3 zz 0.05", r"error: 'zz' is not a decimal number")
    out += run(child, "move 0.3, 0.01", r"error: .* is not a point: expected three numbers")
    assert np.allclose(hand_position(child), start, atol=2e-4)  # the arm did not move
    out += run(child, "launch", r"error: unknown command 'launch'.*\? for the list")
    child.sendintr()  # Ctrl-C at the prompt: a new prompt, not an exit
    child.expect_exact(PROMPT)
    child.sendline("f")
    child.expect_exact("Initialise the force controller (OP, FT)? [y/n] ")
    child.sendline("y")
    child.expect("initialised and biased")
    child.expect(r"counts" + r"\s+-?\d+" * 6)
    child.expect(r"oz" + r"\s+-?\d+\.\d\d" * 6)
    child.expect_exact(PROMPT)
    out += run(child, "FORCE", r"counts" + r"\s+-?\d+" * 6)  # initialised now: no question
    assert "Initialise" not in out
    run(child, "z", r"at the software zero")
    assert np.allclose(joint_angles(child), 0.0, atol=0.1)  # [deg]
    assert "Traceback" not in out
    assert quit_shell(child) == 0


def test_trace_aborted_with_ctrl_x_is_kept_and_retraced(tmp_path):
    db = tmp_path / "lib.db"
    child = spawn_shell("--db", str(db), then="echo exit=$?; stty -a")
    run(child, "r", r"error: .*no such part library")  # nothing stored yet: one line
    run(child, "m 0.264 0 0.06", r"moved to")  # MOVE near the object, then TRACE (the paper)
    child.sendline("t")
    child.expect_exact(commands.TRACE_DIRECTION_PROMPT)
    child.sendline("")  # return: towards the table centre
    child.expect(r"points\s+([1-9]\d)\s+perimeter\s+" + NUMBER + r" mm\s+force\s+" + NUMBER + " oz")
    child.send("\x18")  # Ctrl-X
    child.expect(r"TRACE aborted \(Ctrl-X\)")
    child.expect(r"trace (\d+) of square: aborted, closed no, (\d+) points, rms error [\d.]+ mm against square")
    trace_id, points = (int(v) for v in child.match.groups())
    child.expect_exact(PROMPT)
    p_m = hand_position(child)
    assert abs(p_m[2] - SAFE_Z_M) < 1e-3  # lifted to the safe height
    child.sendline("r")
    child.expect(rf"\s+{trace_id}\s+aborted\s+{points}\s")
    child.expect("Trace id: ")
    child.sendline("x1")
    child.expect(r"error: 'x1' is not a trace id")
    child.expect_exact(PROMPT)
    run(child, f"retrace {trace_id}", rf"retraced trace {trace_id}: {points} points")
    child.sendeof()  # Ctrl-D quits
    child.expect(r"exit=(\d+)")
    assert child.match.group(1) == "0"
    child.expect(pexpect.EOF)
    settings = child.before
    assert " icanon" in settings and " echo " in settings  # the terminal is restored
    with Library.open(db, readonly=True) as library:
        record = library.trace(trace_id)
        assert record.status is TraceStatus.ABORTED
        assert record.points == points >= 10
        assert len(library.contour(trace_id)) == points


def test_unreadable_library_and_bad_options_are_one_line(tmp_path):
    bad = tmp_path / "not-a-db"
    bad.write_bytes(b"this is not SQLite\n" * 100)
    child = spawn_shell("--db", str(bad))
    out = run(child, "t", r"error: .*not-a-db")
    out += run(child, "RETRACE", r"error: .*not-a-db")
    assert "Traceback" not in out
    child.sendeof()
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0
    result = pexpect.run(f"{sys.executable} -m forcetrace.cli shell --robot bogus",
                         env={**os.environ, "PYTHONPATH": str(SRC)}, withexitstatus=True,
                         encoding="utf-8", timeout=30)
    assert result[1] == 2 and result[0].strip().count("\n") == 0
    assert "sim or serial:PORT" in result[0]


def test_the_same_shell_drives_emulated_controllers_over_serial_lines(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    emulator = subprocess.Popen([sys.executable, "-m", "forcetrace.cli", "emulate", "--shape",
                                 "square", "--json"], stdout=subprocess.PIPE, text=True, env=env)
    try:
        ports = json.loads(emulator.stdout.readline())
        child = spawn_shell("--robot", f"serial:{ports['arm_port']}",
                            "--sensor", f"serial:{ports['sensor_port']}", "--db", str(tmp_path / "l.db"))
        child.sendline("FORCE")
        child.expect_exact("Initialise the force controller (OP, FT)? [y/n] ")
        child.sendline("y")
        child.expect(r"counts" + r"\s+-?\d+" * 6)
        child.expect_exact(PROMPT)
        run(child, "s", r"at the safe position")
        assert np.allclose(hand_position(child), PAPER_CONFIG.safe_p_base_m, atol=2e-4)
        assert quit_shell(child) == 0
    finally:
        emulator.terminate()
        emulator.wait(timeout=30)


# --- in process, on the reference workstation ----------------------------------------------------


@pytest.fixture
def ctx():
    shape = load_shape("square")
    origin = np.array([0.30, 0.0])
    ws = FakeWorkstation(shape.placed(origin))
    ws.table_origin_m, ws.probe_radius_m, ws.nominal_geometry = origin, 0.003, DEFAULT_GEOMETRY
    return ShellContext(ws=ws, shape=shape, profile="fake", seed=0, db=":memory:")


@pytest.mark.parametrize("typed, name", [("m", "MOVE"), ("H", "HERE"), ("here", "HERE"),
                                         ("Correct", "CORRECT"), ("f", "FORCE"), ("s", "SAFE"),
                                         ("z", "ZERO"), ("t", "TRACE"), ("r", "RETRACE"),
                                         ("retrace", "RETRACE"), ("?", "HELP"), ("help", "HELP"),
                                         ("q", "QUIT"), ("QUIT", "QUIT")])
def test_commands_by_first_letter_or_name_in_any_case(typed, name):
    assert split_command(f"  {typed}  1 2 ") == (name, "1 2")


@given(st.text(max_size=12))
def test_any_typed_line_is_a_command_or_a_usage_error(line):
    try:
        name, _ = split_command(line)
    except UsageError as error:
        assert "unknown command" in str(error)
    else:
        assert name in COMMAND_NAMES


def test_here_warns_when_the_wrist_is_not_straight_down_and_correct_fixes_it(ctx, capsys):
    q = inverse(np.array([0.28, 0.05, 0.06]), DEFAULT_GEOMETRY)
    ctx.ws.q = q + np.radians([0, 0, 0, 3.0, -2.0])
    commands.here(ctx, "")
    assert "warning: the wrist is 3.0 deg from pointing straight down" in capsys.readouterr().out
    commands.correct_wrist(ctx, "")
    assert float(wrist_error_rad(ctx.ws.q)) < 1e-12
    assert np.allclose(ctx.ws.q[:3], q[:3], atol=1e-12)
    commands.here(ctx, "")
    assert "warning" not in capsys.readouterr().out


def test_unreachable_move_leaves_the_arm_where_it_was(ctx):
    ctx.ws.q = inverse(np.array([0.25, 0.0, 0.05]), DEFAULT_GEOMETRY)
    before = ctx.ws.q.copy()
    with pytest.raises(Unreachable):
        commands.move(ctx, "0.05 0 0.3")
    assert np.array_equal(ctx.ws.q, before)


def test_safe_goes_straight_up_before_crossing_over(ctx):
    ctx.ws.q = inverse(np.array([0.27, 0.02, 0.02]), DEFAULT_GEOMETRY)
    visited = []
    move = ctx.ws.arm.move
    ctx.ws.arm.move = lambda q: (visited.append(forward(q, DEFAULT_GEOMETRY)), move(q))
    commands.safe(ctx, "")
    visited = np.array(visited)
    rising = visited[: np.argmax(visited[:, 2] >= SAFE_Z_M - 1e-9) + 1]  # up to the safe height
    assert np.allclose(rising[:, :2], [0.27, 0.02], atol=1e-9)  # straight up, in steps
    assert np.all(np.diff(rising[:, 2]) > 0) and np.isclose(rising[-1, 2], SAFE_Z_M, atol=1e-9)
    assert np.max(np.diff(rising[:, 2])) <= LINE_STEP_M + 1e-12
    assert np.all(visited[len(rising):, 2] >= SAFE_Z_M - 0.002)  # then across, not down
    assert np.allclose(visited[-1], PAPER_CONFIG.safe_p_base_m, atol=1e-9)


def test_retreat_backs_off_the_object_then_lifts(ctx):
    ctx.ws.sensor.initialise()
    x_face = 0.30 - 0.025 - 0.003  # the square's near face, less the probe radius [m]
    ctx.ws.q = inverse(np.array([x_face + 0.0015, 0.0, PAPER_CONFIG.z_m]), DEFAULT_GEOMETRY)  # pressing 1.5 mm in
    assert np.hypot(*ctx.ws.force_base()[:2]) > PAPER_CONFIG.f_contact_min_n
    motion.retreat(ctx)
    p = forward(ctx.ws.q, DEFAULT_GEOMETRY)
    assert np.allclose(p, [x_face + 0.0015 - parking.BACK_OFF_M, 0.0, SAFE_Z_M], atol=1e-6)
    assert not ctx.ws.force_base().any()


@pytest.fixture
def terminal():
    """(master fd, slave file) of a fresh pseudo-terminal."""
    master, slave = os.openpty()
    with open(slave, "r", closefd=True) as slave_file:
        yield master, slave_file
    os.close(master)


def test_ctrl_x_is_seen_in_cbreak_mode_and_the_terminal_is_restored(terminal):
    master, tty_file = terminal
    before = termios.tcgetattr(tty_file)
    with AbortKey(tty_file) as key:
        assert not termios.tcgetattr(tty_file)[3] & termios.ICANON
        os.write(master, b"abc")
        assert not key.pressed()
        os.write(master, b"\x18")
        assert key.pressed()
    assert termios.tcgetattr(tty_file) == before


def test_ctrl_x_watch_ignores_input_that_is_not_a_terminal(tmp_path):
    script = tmp_path / "commands.txt"
    script.write_text("\x18h\n")
    with open(script) as stream, AbortKey(stream) as key:
        assert not key.pressed()
        assert stream.read() == "\x18h\n"  # scripted input is left for the command loop


def test_nested_watches_restore_the_terminal_once_the_outermost_ends(terminal):
    _, tty_file = terminal
    before = termios.tcgetattr(tty_file)
    key = AbortKey(tty_file)
    with key:
        with key:
            pass
        assert not termios.tcgetattr(tty_file)[3] & termios.ICANON  # still watching
    assert termios.tcgetattr(tty_file) == before


def test_here_fits_80_columns_and_prints_no_negative_zero(tmp_path):
    """At the start pose (theta1 = theta5 = 0 read through noise-free sensors), HERE printed
    "-0.00" and an 88-column joints line before."""
    child = spawn_shell("--db", str(tmp_path / "lib.db"))
    child.sendline("HERE")
    child.expect_exact(PROMPT)
    text = child.before
    lines = [line for line in text.replace("\r", "").splitlines() if line.strip()]
    assert all(len(line) <= 80 for line in lines), lines
    assert "-0.00" not in text and "theta5" in text
    assert quit_shell(child) == 0


# --- the motion channel in the shell ----------------------------------------------------------


def test_move_from_the_power_on_pose_to_beside_the_part_does_not_jam(tmp_path):
    """MOVE rises to the safe height, crosses and comes straight down: from the power-on pose to
    2 mm beside the square's face at tracing height it arrives, nothing pressed on the way."""
    child = spawn_shell("--db", str(tmp_path / "lib.db"), "--profile", "paper")
    out = run(child, "m 0.27 0.008 0.02", r"moved to x 0\.2700  y 0\.0080  z 0\.0200 m")
    assert "stopped" not in out and "jam" not in out
    assert np.allclose(hand_position(child), [0.27, 0.008, 0.02], atol=3e-4)
    out = run(child, "FORCE", r"oz" + r"\s+(-?\d+\.\d\d)" * 6)
    assert np.linalg.norm([float(v) for v in child.last.groups()[:3]]) < 2.5  # nothing presses
    assert quit_shell(child) == 0


def test_a_move_onto_the_part_stops_lifted_and_trace_will_not_start_there(tmp_path):
    """MOVE straight onto the square's top: stopped by the force watch within a short step, or
    (the probe is stiff downwards: the drives can stall within one 0.25 mm step) by the jam,
    reset; either way lifted; TRACE from there (above the part) is refused until a MOVE clears
    it."""
    child = spawn_shell("--db", str(tmp_path / "lib.db"))
    run(child, "m 0.30 0 0.02", r"motion stopped on the way to x 300\.0, y 0\.0, z 20\.0 mm: "
        r"(the probe pressed on something|the arm jammed .* the probe lifted)")
    assert hand_position(child)[2] > SAFE_Z_M - 1e-3
    run(child, "t", r"error: the last motion was stopped by contact .* MOVE it beside the part")
    run(child, "m 0.264 0 0.06", r"moved to")
    run(child, "t zz", r"error: 'zz' is not a direction")  # past the refusal: allowed again
    assert quit_shell(child) == 0


def _press_on_the_square(arm_port: str) -> np.ndarray:
    """Another program leaves the probe pressed on the square's near face (about 12 oz), with
    the force controller never biased; returns where the probe centre is, (3,) [m]."""
    from forcetrace.channel import MotionChannel
    from forcetrace.hardware.serial_arm import SerialArm

    pressed = np.array([0.2725, 0.0, 0.02])
    with SerialArm.from_url(arm_port, geometry=DEFAULT_GEOMETRY) as arm:
        channel = MotionChannel(arm, None, geometry=DEFAULT_GEOMETRY)  # type: ignore[arg-type]
        here = forward(arm.joints(), DEFAULT_GEOMETRY)
        corners = [here, [0.270, 0.0, here[2]], [0.270, 0.0, 0.02], pressed]
        for a, b in zip(corners, corners[1:]):
            line = channel.watched_line(np.asarray(a), np.asarray(b), safe_z_m=SAFE_Z_M)
            channel.follow(inverse(line, DEFAULT_GEOMETRY), watched=False)  # the other program watches nothing
    return pressed


@pytest.mark.parametrize("leave", ["QUIT", "Ctrl-D", "SIGTERM"])
def test_leaving_a_shell_over_the_emulator_parks_a_pressed_probe_first(tmp_path, leave):
    """The probe pressed on the part, then a shell over the emulator ends (QUIT, Ctrl-D, or
    SIGTERM at the prompt): a second shell's HERE shows the arm backed off (against the contact
    force) and lifted to the safe height."""
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    emulator = subprocess.Popen([sys.executable, "-m", "forcetrace.cli", "emulate", "--shape",
                                 "square", "--json"], stdout=subprocess.PIPE, text=True, env=env)
    try:
        ports = json.loads(emulator.stdout.readline())
        serial = ("--robot", f"serial:{ports['arm_port']}", "--sensor", f"serial:{ports['sensor_port']}")
        pressed = _press_on_the_square(ports["arm_port"])
        first = spawn_shell(*serial, "--db", str(tmp_path / "l.db"))
        assert np.allclose(hand_position(first), pressed, atol=5e-4)
        if leave == "QUIT":
            first.sendline("QUIT")
        elif leave == "Ctrl-D":
            first.sendeof()
        else:
            first.kill(signal.SIGTERM)
        first.expect(r"leaving: the controller was reset, the probe backed off 3 mm and lifted")
        first.expect(pexpect.EOF)
        first.close()
        assert first.exitstatus == (128 + signal.SIGTERM if leave == "SIGTERM" else 0)
        second = spawn_shell(*serial, "--db", str(tmp_path / "l.db"))
        here = hand_position(second)
        assert abs(here[2] - SAFE_Z_M) < 1e-3  # lifted
        assert here[0] < pressed[0] - 0.0025  # backed off the near face (-x), then lifted
        assert quit_shell(second) == 0
    finally:
        emulator.terminate()
        emulator.wait(timeout=30)


def test_retrace_of_a_trace_made_at_another_placement_does_not_jam_on_the_way_down(tmp_path):
    """A square traced where it stood, then moved 10 mm towards the robot: the first point's
    'beside' now lies over its top. RETRACE comes down outside the table area and across at
    tracing height, so it meets the part's side: stopped by the force watch, lifted, no jam."""
    db = tmp_path / "lib.db"
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    subprocess.run([sys.executable, "-m", "forcetrace.cli", "trace", "--shape", "square", "--db",
                    str(db), "--json"], env=env, check=True, capture_output=True, timeout=600)
    child = spawn_shell("--shape", "square", "--place=-0.01,0,0", "--db", str(db))
    out = run(child, "r 1", r"motion stopped on the way to .*: the probe pressed on something")
    assert "jammed" not in out and "Traceback" not in out
    assert abs(hand_position(child)[2] - SAFE_Z_M) < 1e-3
    assert quit_shell(child) == 0
