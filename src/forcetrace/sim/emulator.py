"""Device servers: an `Arm` and a `ForceSensor` behind the serial protocols of docs/protocol.md.

`ArmControllerServer` plays the robot controller, `ForceControllerServer` the force controller.
Each serves one byte stream (a file descriptor such as a pty master, or a pyserial-like object)
in its own thread, and uses only the `Arm` / `ForceSensor` interfaces, so it can front the
MuJoCo workstation or any other implementation. `PseudoTerminal` gives a driver a real tty path.

Example:
    >>> with PseudoTerminal() as pty, ArmControllerServer(arm).serving(pty.master_fd):  # doctest: +SKIP
    ...     with SerialArm.from_url(pty.port) as serial_arm:
    ...         serial_arm.move(q_rad)
"""

from __future__ import annotations

import contextlib
import errno
import logging
import os
import re
import select
import threading
import tty
from typing import Any
from collections.abc import Iterator

import numpy as np

from forcetrace.errors import ControllerLocked, ForcetraceError, SensorNotInitialised, SerialTimeout
from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor
from forcetrace.hardware.protocol import (
    FRAME_REQUEST,
    SENSOR_COMMANDS,
    STATUS_BIASED,
    STATUS_SATURATED,
    Command,
    ErrorCode,
    LineBuffer,
    Reply,
    encode_frame,
    encode_reply,
    error_reply,
    parse_command,
    wrench_to_counts,
)
from forcetrace.arm.kinematics import ArmGeometry

logger = logging.getLogger(__name__)

POLL_S = 0.05
"""How often a server thread checks whether it should stop [s]."""


class ByteStream:
    """Reads with a timeout and writes on a file descriptor or a pyserial-like object."""

    def __init__(self, stream: int | Any) -> None:
        self._stream = stream  # a file descriptor, or a pyserial-like port (timeout, read, in_waiting, write)

    def read(self, timeout_s: float) -> bytes:
        """Bytes available within `timeout_s` [s]; b"" if none (or the peer is closed)."""
        if isinstance(self._stream, int):
            return self._read_fd(timeout_s)
        self._stream.timeout = timeout_s
        data = self._stream.read(1)
        waiting = self._stream.in_waiting if data else 0
        return data + (self._stream.read(waiting) if waiting else b"")

    def write(self, data: bytes) -> None:
        """Write all of `data`; on a fd, waits at most 1 s for room, then drops the rest."""
        if not isinstance(self._stream, int):
            self._stream.write(data)
            return
        view = memoryview(data)
        while view:
            if not select.select([], [self._stream], [], 1.0)[1]:
                logger.warning("nobody reads the line: dropped %d bytes", len(view))
                return
            view = view[os.write(self._stream, view):]

    def _read_fd(self, timeout_s: float) -> bytes:
        fd = self._stream
        if not isinstance(fd, int) or not select.select([fd], [], [], timeout_s)[0]:
            return b""
        try:
            return os.read(fd, 4096)
        except OSError as error:  # EIO: a pty whose slave side has no open descriptor
            if error.errno != errno.EIO:
                raise
            threading.Event().wait(timeout_s)
            return b""


class _DeviceServer:
    """A thread that reads a byte stream and writes back what `_handle` returns."""

    name = "device"

    def __init__(self, *, device_lock: threading.Lock | None = None) -> None:
        self._device_lock = device_lock if device_lock is not None else threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._stream: ByteStream | None = None

    def start(self, stream: int | object) -> _DeviceServer:
        """Serve `stream` (a fd or pyserial-like object) in a new daemon thread."""
        if self._thread is not None:
            raise RuntimeError(f"the {self.name} server is already serving")
        self._stream = ByteStream(stream)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"{self.name}-server", daemon=True)
        self._thread.start()
        return self

    def stop(self, *, timeout_s: float = 5.0) -> None:
        """Ask the thread to stop and wait for it (a move in progress finishes first)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
        self._thread = None

    @contextlib.contextmanager
    def serving(self, stream: int | object) -> Iterator[_DeviceServer]:
        """Context manager: serve `stream` inside the block, stop on exit."""
        self.start(stream)
        try:
            yield self
        finally:
            self.stop()

    def _run(self) -> None:
        stream = self._stream
        if stream is None:
            return
        while not self._stop.is_set():
            data = stream.read(POLL_S)
            if data:
                logger.debug("%s <- %r", self.name, data)
                for reply in self._handle(data):
                    logger.debug("%s -> %r", self.name, reply)
                    stream.write(reply)

    def _handle(self, data: bytes) -> list[bytes]:
        raise NotImplementedError


class ArmControllerServer(_DeviceServer):
    """The robot controller: MJ, RJ, ST, RS, TM over LF-terminated lines.

    Args:
        arm: The arm it drives.
        geometry: The controller's unit mapping (the nominal geometry) and travel limits.
        clock: Workstation clock answered by TM; without one TM is an unknown command.
        lock_mode: "silent" (a locked controller answers only RS and TM, as the paper's) or
            "report" (it answers `S LOCKED` and `E 5` instead).
        device_lock: Serialises device access with another server on the same workstation.
    """

    name = "arm"

    def __init__(
        self,
        arm: Arm,
        geometry: ArmGeometry,
        *,
        clock: Clock | None = None,
        lock_mode: str = "silent",
        device_lock: threading.Lock | None = None,
    ) -> None:
        super().__init__(device_lock=device_lock)
        if lock_mode not in ("silent", "report"):
            raise ValueError(f"lock_mode must be 'silent' or 'report', got {lock_mode!r}")
        self.arm = arm
        self.geometry = geometry
        self.clock = clock
        self.lock_mode = lock_mode
        self.locked = False
        self._lines = LineBuffer(terminators=b"\n\r")

    def _handle(self, data: bytes) -> list[bytes]:
        replies = (self._respond(line) for line in self._lines.feed(data))
        return [encode_reply(r) for r in replies if r is not None]

    def _respond(self, line: bytes | None) -> Reply | None:
        command = error_reply(ErrorCode.LINE_TOO_LONG, "line too long") if line is None else parse_command(line)
        if self.locked and not (isinstance(command, Command) and command.name in ("RS", "TM")):
            return self._locked_reply(command)
        if isinstance(command, Reply):
            return command
        with self._device_lock:
            return self._execute(command)

    def _locked_reply(self, command: Command | Reply) -> Reply | None:
        if self.lock_mode == "silent":
            return None
        if isinstance(command, Command) and command.name == "ST":
            return Reply("S", text="LOCKED")
        return error_reply(ErrorCode.LOCKED, "controller locked, send RS")

    def _execute(self, command: Command) -> Reply | None:
        try:
            return getattr(self, f"_do_{command.name.lower()}")(command)
        except ControllerLocked:
            answers = "nothing but RS and TM" if self.lock_mode == "silent" else "S LOCKED to ST, E 5 to the rest"
            logger.warning("the arm jammed during %s: the controller is locked and answers %s until "
                           "the host sends RS", command.name, answers)
            self.locked = True
            return self._locked_reply(command)
        except ForcetraceError as error:
            return error_reply(ErrorCode.DEVICE_FAULT, str(error))
        except Exception as error:  # a device fault must not kill the server thread
            logger.exception("arm server: %s failed", command.name)
            return error_reply(ErrorCode.DEVICE_FAULT, f"{type(error).__name__}: {error}")

    def _do_mj(self, command: Command) -> Reply:
        units = np.array(command.args)
        q_rad = self.geometry.from_controller(units)
        tolerance = 1.0 / np.asarray(self.geometry.units_per_rad)
        low = q_rad < np.asarray(self.geometry.lower_rad) - tolerance
        high = q_rad > np.asarray(self.geometry.upper_rad) + tolerance
        if np.any(low | high):
            joint = int(np.argmax(low | high))
            return error_reply(ErrorCode.OUT_OF_RANGE, f"joint {joint + 1} set point {units[joint]} "
                               "outside its travel limits")
        self.arm.move(q_rad)
        return Reply("OK")

    def _do_rj(self, command: Command) -> Reply:
        return Reply("J", units=tuple(int(u) for u in self.geometry.to_controller(self.arm.joints())))

    def _do_st(self, command: Command) -> Reply:
        return Reply("S", text="READY")

    def _do_rs(self, command: Command) -> Reply:
        self.arm.reset()
        self.locked = False
        return Reply("OK")

    def _do_tm(self, command: Command) -> Reply:
        if self.clock is None:
            return error_reply(ErrorCode.UNKNOWN_COMMAND, "unknown command TM (no workstation clock)")
        return Reply("T", seconds=float(self.clock.now()))


class ForceControllerServer(_DeviceServer):
    """The force controller: OP, FT, BI lines (CR) and one frame per ENQ byte.

    Frames carry the sensor's wrench in protocol counts (0.01 ozf, 0.01 ozf*in), whatever the
    sensor's own count scale; the bias is whatever the sensor has (none until BI).

    Args:
        sensor: The force sensor it reads.
        device_lock: Serialises device access with another server on the same workstation.
    """

    name = "sensor"

    def __init__(self, sensor: ForceSensor, *, device_lock: threading.Lock | None = None) -> None:
        super().__init__(device_lock=device_lock)
        self.sensor = sensor
        self.op = False
        self.initialised = False
        self.biased = False
        self.counter = 0
        self._lines = LineBuffer(terminators=b"\r\n")

    def _handle(self, data: bytes) -> list[bytes]:
        replies: list[bytes] = []
        for chunk in re.split(b"(" + re.escape(FRAME_REQUEST) + b")", data):
            if chunk == FRAME_REQUEST:
                replies.append(self._frame())
            elif chunk:
                replies += [encode_reply(self._respond(line), eol=b"\r\n") for line in self._lines.feed(chunk)]
        return replies

    def _respond(self, line: bytes | None) -> Reply:
        if line is None:
            return error_reply(ErrorCode.LINE_TOO_LONG, "line too long")
        command = parse_command(line, commands=SENSOR_COMMANDS)
        if isinstance(command, Reply):
            return command
        with self._device_lock:
            return self._execute(command.name)

    def _execute(self, name: str) -> Reply:
        if name == "OP":
            self.op = True
            return Reply("OK")
        if not self.op:
            return error_reply(ErrorCode.NOT_INITIALISED, f"send OP before {name}")
        if name == "FT":  # re-initialises the device: the bias is gone until the next BI
            error = self._guarded(self._reinitialise)
            self.initialised, self.biased = error is None, False
            return error or Reply("OK")
        if not self.initialised:
            return error_reply(ErrorCode.NOT_INITIALISED, "send FT before BI")
        error = self._guarded(self.sensor.bias)
        self.biased = self.biased or error is None
        return error or Reply("OK")

    def _reinitialise(self) -> None:
        self.sensor.initialise()
        try:
            self.sensor.clear_bias()
        except NotImplementedError:
            logger.warning("sensor server: %s cannot clear its bias; frames stay biased after FT",
                           type(self.sensor).__name__)

    def _frame(self) -> bytes:
        if not self.initialised:
            return encode_reply(error_reply(ErrorCode.NOT_INITIALISED, "not initialised, send OP, FT"), eol=b"\r\n")
        with self._device_lock:
            readings: list = []
            error = self._guarded(lambda: readings.append(self.sensor.read()))
        if error is _NO_FRAME:
            return b""
        if error is not None:
            return encode_reply(error, eol=b"\r\n")
        counts, saturated = wrench_to_counts(readings[0].wrench)
        if saturated:
            logger.warning("force counts saturated at +-32767: %s", counts.tolist())
        status = (STATUS_SATURATED if saturated else 0) | (STATUS_BIASED if self.biased else 0)
        frame = encode_frame(self.counter, counts, status=status)
        self.counter = (self.counter + 1) & 0xFF
        return frame

    def _guarded(self, call) -> Reply | None:
        """Run a sensor call; an error becomes the `E` reply to send, None on success."""
        try:
            call()
        except SensorNotInitialised as error:
            self.initialised = False
            return error_reply(ErrorCode.NOT_INITIALISED, str(error))
        except SerialTimeout as error:  # the sensor had no sample: no frame, the driver asks again
            logger.warning("sensor server: %s", error)
            return _NO_FRAME
        except Exception as error:  # a device fault must not kill the server thread
            logger.exception("sensor server: call failed")
            return error_reply(ErrorCode.DEVICE_FAULT, f"{type(error).__name__}: {error}")
        return None


_NO_FRAME = Reply("E", code=ErrorCode.DEVICE_FAULT, text="no frame")
"""What `_guarded` returns when the sensor timed out: `_frame` then sends nothing."""


class PseudoTerminal:
    """A pty pair in raw mode: a server uses `master_fd`, a driver opens `port` (a /dev/pts path).

    Opened by `open()` or ``with``; the slave descriptor stays open while this is, so the master
    does not see a hang-up when a driver closes and reopens the port.
    """

    def __init__(self) -> None:
        self.master_fd: int | None = None
        self.port: str | None = None
        self._slave_fd: int | None = None

    def open(self) -> PseudoTerminal:
        """Create the pair; set the slave to raw mode (no echo, no CR/LF translation)."""
        self.master_fd, self._slave_fd = os.openpty()
        tty.setraw(self._slave_fd)
        self.port = os.ttyname(self._slave_fd)
        return self

    def close(self) -> None:
        """Close both descriptors."""
        for fd in (self.master_fd, self._slave_fd):
            if fd is not None:
                os.close(fd)
        self.master_fd = self._slave_fd = None

    def __enter__(self) -> PseudoTerminal:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()
