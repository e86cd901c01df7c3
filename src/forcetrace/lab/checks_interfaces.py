"""Exercise 2 checks: the student's drivers (interfaces.py) against `forcetrace emulate`.

The emulator serves the simulated workstation's robot controller and force controller on two
pseudo-terminals (docs/protocol.md); the student's `RobotController` and `ForceController` talk
to them as they would to the real controllers. The frame decoder is also checked on frames
built here (a good one, a torn one, a bad CRC), which the emulator never sends.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from typing import Any

from forcetrace.lab.sandbox import CheckResult, CheckSpec, Context

WORKED_EXAMPLE_UNITS = (946, 5380, -18107, -5487, -946)
"""docs/protocol.md's worked example: the probe at (0.300, 0.050, 0.060) m."""

OUT_OF_TRAVEL_UNITS = (0, -9000, -9000, 0, 0)
"""Joint 2 outside its travel: answered E 3, nothing moves."""

DOC_FRAME = bytes.fromhex("A55A0702006400000000000000000000" + "4528")
"""docs/protocol.md's frame: counter 7, status 0x02, Fx = 100 counts (1.00 ozf)."""


def emulator(ctx: Context) -> dict[str, str]:
    """The emulator's ports, starting it on first use (stopped when the checks end)."""
    if "emulator" not in ctx.cache:
        command = [sys.executable, "-m", "forcetrace.cli", "emulate", "--shape", "square", "--json"]
        child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        ctx.cache["emulator_process"] = child
        line = child.stdout.readline() if child.stdout is not None else ""
        try:
            ctx.cache["emulator"] = json.loads(line)
        except ValueError:
            raise RuntimeError(f"forcetrace emulate did not start (it printed {line!r})") from None
        ctx.cleanups.append(lambda: _stop(child))
    return dict(ctx.cache["emulator"])


def _stop(child: subprocess.Popen[str]) -> None:
    if child.poll() is None:
        child.send_signal(signal.SIGTERM)
        try:
            child.wait(timeout=10)
        except subprocess.TimeoutExpired:
            child.kill()


def _robot(ctx: Context) -> Any:
    """A connected student RobotController on the emulator's arm port (kept for the checks)."""
    if "robot" not in ctx.cache:
        drivers = ctx.student("interfaces")
        robot = drivers.RobotController(emulator(ctx)["arm_port"], timeout_s=2.0, move_timeout_s=60.0)
        robot.connect()
        ctx.cache["robot"] = robot
        ctx.cleanups.append(robot.close)
    return ctx.cache["robot"]


def check_frames(ctx: Context) -> CheckResult:
    """parse_frame on the protocol's example frame, a bad CRC, a missing sync, a short frame."""
    drivers = ctx.student("interfaces")
    got = drivers.parse_frame(DOC_FRAME)
    if tuple(got[:2]) != (7, 2) or tuple(got[2]) != (100, 0, 0, 0, 0, 0):
        return False, (f"parse_frame(A5 5A 07 02 00 64 ...) is {got!r}, should be (7, 2, (100, 0, 0, 0, 0, 0)): "
                       "counter, status, six big-endian int16 counts")
    negative = bytearray(DOC_FRAME)
    negative[4:6] = (-100).to_bytes(2, "big", signed=True)
    negative[16:18] = _crc(bytes(negative[2:16]))
    if tuple(drivers.parse_frame(bytes(negative))[2])[0] != -100:
        return False, "parse_frame: Fx = FF 9C must decode as -100 counts (signed 16-bit, big-endian)"
    for what, frame in (("a bad CRC", DOC_FRAME[:-1] + b"\x00"), ("no sync marker", b"\x00" + DOC_FRAME[1:]),
                        ("17 bytes", DOC_FRAME[:17])):
        try:
            drivers.parse_frame(frame)
        except drivers.FrameError:
            continue
        except Exception as error:
            return False, f"parse_frame of a frame with {what} raised {type(error).__name__}; raise FrameError"
        return False, f"parse_frame accepted a frame with {what}; raise FrameError"
    return True, ""


def _crc(data: bytes) -> bytes:
    import binascii

    return binascii.crc_hqx(data, 0).to_bytes(2, "big")


def check_connect(ctx: Context) -> CheckResult:
    """connect, then read_joints at start-up: J 0 9000 -9000 0 0."""
    got = _robot(ctx).read_joints()
    return tuple(got) == (0, 9000, -9000, 0, 0), (
        f"read_joints() at start-up is {got!r}, the emulator answers RJ with J 0 9000 -9000 0 0")


def check_move(ctx: Context) -> CheckResult:
    """move to the worked example, read it back; then home."""
    robot = _robot(ctx)
    robot.move(WORKED_EXAMPLE_UNITS)
    got = robot.read_joints()
    if tuple(got) != WORKED_EXAMPLE_UNITS:
        return False, f"after move({WORKED_EXAMPLE_UNITS}) read_joints() is {got!r} (MJ waits for OK after the motion)"
    robot.home()
    got = robot.read_joints()
    return tuple(got) == (0, 9000, -9000, 0, 0), f"after home() read_joints() is {got!r}, should be HOME_UNITS"


def check_errors(ctx: Context) -> CheckResult:
    """An out-of-travel MJ is a ControllerError with code 3, and nothing moves; E 1 for junk."""
    drivers = ctx.student("interfaces")
    robot = _robot(ctx)
    before = tuple(robot.read_joints())
    try:
        robot.move(OUT_OF_TRAVEL_UNITS)
    except drivers.ControllerError as error:
        if getattr(error, "code", None) != 3:
            return False, f"move({OUT_OF_TRAVEL_UNITS}) raised ControllerError code {getattr(error, 'code', None)!r}, the reply was E 3"
    else:
        return False, f"move({OUT_OF_TRAVEL_UNITS}) returned; the controller answered E 3 (outside travel): raise ControllerError"
    after = tuple(robot.read_joints())
    if after != before:
        return False, f"after the refused move read_joints() is {after!r}, was {before!r}"
    try:
        robot.command("XX")
    except drivers.ControllerError as error:
        return getattr(error, "code", None) == 1, "command('XX') must raise ControllerError with code 1"
    return False, "command('XX') returned; the controller answered E 1 unknown command: raise ControllerError"


def check_force(ctx: Context) -> CheckResult:
    """read before OP/FT is NotInitialised; after initialise the table's weight; after bias ~0."""
    drivers = ctx.student("interfaces")
    sensor = drivers.ForceController(emulator(ctx)["sensor_port"], timeout_s=2.0)
    sensor.connect()
    ctx.cleanups.append(sensor.close)
    try:
        sensor.read_force()
    except drivers.NotInitialised:
        pass
    except Exception as error:
        return False, f"read_force() before initialise raised {type(error).__name__}; the reply E 7 means NotInitialised"
    else:
        return False, "read_force() before initialise returned a reading; the controller answered E 7: raise NotInitialised"
    sensor.initialise()
    weight = tuple(sensor.read_force())
    if not (len(weight) == 3 and weight[2] > 10.0 and abs(weight[0]) < 1.0 and abs(weight[1]) < 1.0):
        return False, (f"read_force() after initialise is {weight!r}; unbiased, Fz carries the table's weight "
                       "(tens of ozf) and Fx, Fy are about 0 (1 count = 0.01 ozf)")
    sensor.bias()
    biased = tuple(sensor.read_force())
    if max(abs(v) for v in biased) > 0.5:
        return False, f"read_force() after bias is {biased!r}, should be about (0, 0, 0) ozf"
    sensor.close()
    want = table_weight_ozf(emulator(ctx)["sensor_port"])
    if abs(weight[2] - want) > 0.5:
        return False, (f"read_force() after initialise gave Fz = {weight[2]:.2f} ozf, the table's weight is "
                       f"{want:.2f} ozf (1 count = 0.01 ozf; counts are signed big-endian)")
    return True, ""


def table_weight_ozf(port: str) -> float:
    """The unbiased Fz [ozf] read by the grader itself (OP, FT: clears any bias; one frame)."""
    import serial

    with serial.serial_for_url(port, baudrate=9600, timeout=2.0) as line:
        for command in (b"OP\r", b"FT\r"):
            line.reset_input_buffer()
            line.write(command)
            line.readline()
        line.reset_input_buffer()
        line.write(b"\x05")
        frame = line.read(18)
    return int.from_bytes(frame[8:10], "big", signed=True) * 0.01


CRAFTED_COUNTS = (123, -4567, 2537, 11, -22, 33)
"""The counts of the frame `check_crafted_frame` serves: Fx, Fy, Fz, Tx, Ty, Tz."""


def check_crafted_frame(ctx: Context) -> CheckResult:
    """read_force on a port that answers every ENQ with one crafted frame (each component
    different, a negative one): the right components, signs and scale, without waiting for
    the timeout."""
    import os
    import struct
    import threading
    import time

    from forcetrace.sim.emulator import PseudoTerminal

    drivers = ctx.student("interfaces")
    body = bytes([9, 2]) + struct.pack(">6h", *CRAFTED_COUNTS)
    frame = b"\xa5\x5a" + body + _crc(body)
    with PseudoTerminal() as pty:
        master = pty.master_fd
        if master is None or pty.port is None:
            raise RuntimeError("no pseudo-terminal")
        stop = threading.Event()

        def serve() -> None:
            while not stop.is_set():
                try:
                    data = os.read(master, 64)
                except OSError:
                    return
                os.write(master, frame * data.count(b"\x05"))
        server = threading.Thread(target=serve, daemon=True)
        server.start()
        sensor = drivers.ForceController(pty.port, timeout_s=1.0)
        sensor.connect()
        try:
            t0 = time.monotonic()
            got = tuple(sensor.read_force())
            took = time.monotonic() - t0
        finally:
            sensor.close()
            stop.set()
    want = tuple(v * 0.01 for v in CRAFTED_COUNTS[:3])
    if len(got) != 3 or any(abs(g - w) > 1e-9 for g, w in zip(got, want)):
        return False, (f"read_force() of a frame with counts Fx {CRAFTED_COUNTS[0]}, Fy {CRAFTED_COUNTS[1]}, Fz "
                       f"{CRAFTED_COUNTS[2]} is {got!r}, should be {want} ozf")
    if took > 0.5:
        return False, (f"read_force() took {took:.2f} s for one frame: read exactly 18 bytes "
                       "(it waited for the port's timeout)")
    return True, ""


CHECKS = (
    CheckSpec("parse_frame", 1, check_frames, 10),
    CheckSpec("connect and read joints", 1, check_connect, 60),
    CheckSpec("move and home", 1, check_move, 60),
    CheckSpec("error replies", 1, check_errors, 30),
    CheckSpec("force: OP/FT, bias, read", 2, check_force, 30),
    CheckSpec("read_force decodes a frame", 1, check_crafted_frame, 10),
)
"""The interfaces exercise: 7 points."""
