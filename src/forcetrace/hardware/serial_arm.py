"""`SerialArm`: the `Arm` interface over the robot controller's serial line (docs/protocol.md).

The controller is the paper's "dumb slave": it takes joint set points in its own integer units
and answers `OK` only once the motion has come to zero velocity, so a move's reply timeout is
longer than that of the other commands. A jammed controller answers nothing until reset; the
driver detects that by the timeout and raises `ControllerLocked` from then on until `reset()`.

Example:
    >>> with SerialArm.from_url("/dev/ttyUSB0") as arm:   # doctest: +SKIP
    ...     arm.move(q_rad)
"""

from __future__ import annotations

import logging
import threading

import numpy as np
import serial
from numpy.typing import ArrayLike

from forcetrace.errors import ControllerLocked, ProtocolError, SerialTimeout, Unreachable
from forcetrace.hardware.interfaces import Arm, Clock
from forcetrace.hardware.protocol import (
    UNITS_MAX,
    UNITS_MIN,
    Command,
    ErrorCode,
    Reply,
    SerialLink,
    encode_command,
    parse_reply,
)
from forcetrace.arm.kinematics import ArmGeometry

logger = logging.getLogger(__name__)


class SerialArm(SerialLink, Arm):
    """A robot controller behind a pyserial port; open it with `open()` or ``with``.

    Args:
        port: A pyserial-like object (see `SerialLink`), open or not.
        geometry: The NOMINAL geometry that maps equation angles to controller units.
        timeout_s: Reply timeout of every command but MJ [s].
        move_timeout_s: Reply timeout of MJ, whose reply comes after the motion [s].
        owns_port: Whether `close` closes the port.
    """

    device = "robot controller"

    def __init__(
        self,
        port: serial.SerialBase,
        *,
        geometry: ArmGeometry,
        timeout_s: float = 1.0,
        move_timeout_s: float = 30.0,
        owns_port: bool = True,
    ) -> None:
        super().__init__(port, owns_port=owns_port)
        self.geometry = geometry
        self.timeout_s = timeout_s
        self.move_timeout_s = move_timeout_s
        self._locked = False
        self._lock = threading.Lock()

    @classmethod
    def from_url(
        cls,
        url: str,
        *,
        geometry: ArmGeometry,
        timeout_s: float = 1.0,
        move_timeout_s: float = 30.0,
        baudrate: int = 9600,
    ) -> SerialArm:
        """A driver for the port at `url` (a device path or a pyserial URL such as ``loop://``).

        The port is not opened here: use `open()` or ``with``.
        """
        port = serial.serial_for_url(url, do_not_open=True, baudrate=baudrate, timeout=timeout_s)
        return cls(port, geometry=geometry, timeout_s=timeout_s, move_timeout_s=move_timeout_s)

    @classmethod
    def from_port(cls, port: serial.SerialBase, **options) -> SerialArm:
        """A driver over an existing (possibly already open) serial-like object it does not own.

        The port is used with its current settings; `timeout_s` and `move_timeout_s` are set on it.
        """
        return cls(port, owns_port=False, **options)

    def move(self, q: ArrayLike) -> None:
        """Send set points, block until the controller reports zero velocity (`MJ` -> `OK`).

        Args:
            q: theta1..theta5, shape (5,), in [rad] (equation angles, nominal geometry).

        Raises:
            ControllerLocked: no reply within `move_timeout_s` (jammed), or locked earlier.
            Unreachable: a set point outside the controller's range or travel limits.
        """
        units = self._units(q)
        reply = self._command(Command("MJ", tuple(int(u) for u in units)), self.move_timeout_s)
        self._expect(reply, "OK", "MJ")

    def joints(self) -> np.ndarray:
        """Joint sensor readings (`RJ` -> `J ...`): theta1..theta5, shape (5,), in [rad].

        Raises:
            ControllerLocked: no reply within `timeout_s`, or locked earlier.
        """
        reply = self._command(Command("RJ"), self.timeout_s)
        self._expect(reply, "J", "RJ")
        return self.geometry.from_controller(np.array(reply.units))

    def reset(self) -> None:
        """Clear a lock-up (`RS` -> `OK`).

        Raises:
            SerialTimeout: not even RS is answered (power, cable or port).
        """
        with self._lock:
            reply = self._transact(Command("RS"), self.timeout_s)
        if reply is None:
            raise SerialTimeout(f"the robot controller does not answer RS within {self.timeout_s} s: "
                                "check its power, the cable and the port")
        self._expect(reply, "OK", "RS")
        self._locked = False
        logger.info("robot controller reset")

    def status(self) -> str:
        """The controller's state (`ST`): "READY", or "LOCKED" (also when it does not answer)."""
        if self._locked:
            return "LOCKED"
        with self._lock:
            reply = self._transact(Command("ST"), self.timeout_s)
        if reply is None or (reply.kind == "S" and reply.text == "LOCKED"):
            self._locked = True
            return "LOCKED"
        self._expect(reply, "S", "ST")
        return reply.text

    def workstation_time(self) -> float:
        """The emulator's workstation clock (`TM` -> `T <seconds>`) [s]; answered in every state.

        Raises:
            SerialTimeout: no reply (a real controller has no TM: it answers `E 1`, a
                `ProtocolError`).
        """
        with self._lock:
            reply = self._transact(Command("TM"), self.timeout_s)
        if reply is None:
            raise SerialTimeout(f"no reply to TM within {self.timeout_s} s")
        self._expect(reply, "T", "TM")
        return reply.seconds

    def clock(self) -> Clock:
        """A `Clock` that reads `workstation_time` (for the emulator: simulated seconds)."""
        return ControllerClock(self)

    def _units(self, q: ArrayLike) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (5,) or not np.all(np.isfinite(q)):
            raise ValueError(f"a move takes five finite joint angles in [rad], got {q!r}")
        units = self.geometry.to_controller(q)
        if np.any(units < UNITS_MIN) or np.any(units > UNITS_MAX):
            raise Unreachable(f"set points {units.tolist()} outside the controller's range "
                              f"[{UNITS_MIN}, {UNITS_MAX}] units")
        return units

    def _command(self, command: Command, timeout_s: float) -> Reply:
        """Send a command that a locked controller does not answer; silence means locked."""
        if self._locked:
            raise ControllerLocked(f"the robot controller on {self.port_name} is locked up (it stopped "
                                   "answering); it must be reset (shell: RESET) before it moves")
        with self._lock:
            reply = self._transact(command, timeout_s)
        if reply is None:
            self._locked = True
            raise ControllerLocked(f"the robot controller on {self.port_name} did not answer "
                                   f"{command.name} within {timeout_s} s: it has locked up (or is "
                                   "disconnected: check its power and cable); it must be reset "
                                   "(shell: RESET)")
        return reply

    def _transact(self, command: Command, timeout_s: float) -> Reply | None:
        """Send one line (stale input dropped), read one reply line; None on timeout."""
        self._send(encode_command(command))
        line = self._read_line(timeout_s)
        return None if line is None else parse_reply(line)

    def _expect(self, reply: Reply, kind: str, sent: str) -> None:
        if reply.kind == kind:
            return
        if reply.kind == "E" and reply.code == ErrorCode.OUT_OF_RANGE:
            raise Unreachable(f"the robot controller refused {sent}: {reply.text}")
        if reply.kind == "E" and reply.code == ErrorCode.LOCKED:
            self._locked = True
            raise ControllerLocked(f"the robot controller on {self.port_name} reports it is locked "
                                   f"({reply.text}); it must be reset (shell: RESET)")
        if reply.kind == "S" and reply.text == "LOCKED":
            self._locked = True
            raise ControllerLocked(f"the robot controller on {self.port_name} reports LOCKED; it must be "
                                   "reset (shell: RESET)")
        detail = f"E {reply.code} {reply.text}" if reply.kind == "E" else reply.kind
        raise ProtocolError(f"the robot controller on {self.port_name} answered {sent} with "
                            f"{detail}, expected {kind}")

    def hello(self) -> None:
        """Check that a robot controller answers on the port (`RJ`), before anything moves.

        Raises:
            ProtocolError: something else answers (a force controller says "unknown command
                RJ": the ports are swapped), naming the port.
            ControllerLocked: nothing answers (power, cable, port) or it is locked.
        """
        self.joints()


class ControllerClock(Clock):
    """Workstation time read from the controller line (`TM`), so serial traces carry the
    emulator's simulated time."""

    def __init__(self, arm: SerialArm) -> None:
        self._arm = arm

    def now(self) -> float:
        """Workstation seconds reported by the controller [s]."""
        return self._arm.workstation_time()
