"""Line and frame encoders and parsers for the two serial devices (see docs/protocol.md).

Robot controller: ASCII lines ending in LF (a CR before it is ignored), at most
`MAX_LINE_BYTES` bytes before the terminator. Force controller: ASCII command lines ending in
CR, then fixed-size binary frames (`FRAME_SIZE` bytes) sent one per request byte `FRAME_REQUEST`.

Every parser here takes arbitrary bytes and either returns a value or raises `ProtocolError`
(or, for the scanners, drops bytes and resynchronises); none raises anything else or loops
without consuming input.
"""

from __future__ import annotations

import binascii
import logging
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from forcetrace.errors import ProtocolError, SerialLinkLost
from forcetrace.units import NEWTONS_PER_OZF

_logger = logging.getLogger(__name__)

MAX_LINE_BYTES = 80
"""Longest line either device accepts or sends, terminator not counted [bytes]."""

N_JOINTS = 5
UNITS_MIN, UNITS_MAX = -32768, 32767
"""A joint set point is a signed 16-bit integer [controller units] (nominal 0.01 deg)."""

ARM_COMMANDS = {"MJ": N_JOINTS, "RJ": 0, "ST": 0, "RS": 0, "TM": 0}
"""Robot controller command name -> number of integer arguments."""

SENSOR_COMMANDS = {"OP": 0, "FT": 0, "BI": 0}
"""Force controller command name -> number of arguments (lines sent with a CR)."""

FRAME_REQUEST = b"\x05"
"""ASCII ENQ: the host asks the force controller for one frame."""

FRAME_SYNC = b"\xa5\x5a"
FRAME_SIZE = 18
"""Sync (2) + counter (1) + status (1) + six big-endian int16 counts (12) + CRC-16 (2) [bytes]."""

NEWTONS_PER_COUNT = 0.01 * NEWTONS_PER_OZF
"""Force resolution of one count: 0.01 ozf = 2.78 mN."""

NEWTON_METRES_PER_COUNT = 0.01 * NEWTONS_PER_OZF * 0.0254
"""Torque resolution of one count: 0.01 ozf*in = 7.06e-5 N m."""

_COUNT_SCALE = np.array([NEWTONS_PER_COUNT] * 3 + [NEWTON_METRES_PER_COUNT] * 3)
_INT_TOKEN = re.compile(rb"-?[0-9]{1,6}")
_SECONDS_TOKEN = re.compile(rb"[0-9]{1,10}(\.[0-9]{1,9})?")
_ERROR_LINE = re.compile(rb"E ([0-9]{1,3}) ([ -~]{0,70})\r?\n")


class ErrorCode(IntEnum):
    """The `E <code> <text>` codes both devices send (docs/protocol.md, table of codes)."""

    UNKNOWN_COMMAND = 1
    BAD_ARGUMENTS = 2
    OUT_OF_RANGE = 3
    LINE_TOO_LONG = 4
    LOCKED = 5
    DEVICE_FAULT = 6
    NOT_INITIALISED = 7


@dataclass(frozen=True)
class Command:
    """One command line: its two-letter name and integer arguments."""

    name: str
    args: tuple[int, ...] = ()


@dataclass(frozen=True)
class Reply:
    """One reply line.

    Attributes:
        kind: "OK", "J" (joint units), "S" (state), "T" (time) or "E" (error).
        units: For "J": controller units theta1..theta5; otherwise empty.
        text: For "S": READY or LOCKED; for "E": the error text.
        code: For "E": the `ErrorCode` value; otherwise 0.
        seconds: For "T": workstation time [s]; otherwise 0.0.
    """

    kind: str
    units: tuple[int, ...] = ()
    text: str = ""
    code: int = 0
    seconds: float = 0.0


# ---------------------------------------------------------------- robot controller lines


def encode_command(command: Command, *, commands: dict[str, int] = ARM_COMMANDS, eol: bytes = b"\n") -> bytes:
    """A command as the bytes to send, terminator included.

    Args:
        command: The command.
        commands: The device's command set, name -> argument count.
        eol: The line terminator: LF for the robot controller, CR for the force controller.

    Raises:
        ProtocolError: unknown name, wrong argument count, or a line over `MAX_LINE_BYTES`.
    """
    if commands.get(command.name) != len(command.args):
        raise ProtocolError(f"cannot encode {command}: the commands are {commands} (name: argument count)")
    line = " ".join([command.name, *(str(int(a)) for a in command.args)]).encode("ascii")
    return _checked_line(line) + eol


def encode_reply(reply: Reply, *, eol: bytes = b"\n") -> bytes:
    """A reply as the bytes to send, terminator included (long error texts are cut)."""
    if reply.kind == "J":
        line = "J " + " ".join(str(int(u)) for u in reply.units)
    elif reply.kind == "S":
        line = f"S {reply.text}"
    elif reply.kind == "T":
        line = f"T {reply.seconds:.6f}"
    elif reply.kind == "E":
        text = reply.text.encode("ascii", "replace").decode("ascii").replace("\n", " ")
        line = f"E {int(reply.code)} {text}"[:MAX_LINE_BYTES]
    else:
        line = "OK"
    return _checked_line(line.encode("ascii")) + eol


def error_reply(code: ErrorCode, text: str) -> Reply:
    """An `E <code> <text>` reply."""
    return Reply("E", code=int(code), text=text)


def parse_command(line: bytes, *, commands: dict[str, int] = ARM_COMMANDS) -> Command | Reply:
    """Parse one command line (terminator stripped or not) against a device's command set.

    Returns:
        The `Command`, or the `E` reply the device must send back instead.
    """
    tokens = _tokens(line)
    if tokens is None or not tokens:
        return error_reply(ErrorCode.UNKNOWN_COMMAND, "not a command")
    name = tokens[0].decode("ascii")
    if name not in commands:
        return error_reply(ErrorCode.UNKNOWN_COMMAND, f"unknown command {name[:8]}")
    expected = commands[name]
    if len(tokens) - 1 != expected or not all(_INT_TOKEN.fullmatch(t) for t in tokens[1:]):
        return error_reply(ErrorCode.BAD_ARGUMENTS, f"{name} takes {expected} integers")
    args = tuple(int(t) for t in tokens[1:])
    if any(not UNITS_MIN <= a <= UNITS_MAX for a in args):
        return error_reply(ErrorCode.OUT_OF_RANGE, f"set points must be in [{UNITS_MIN}, {UNITS_MAX}]")
    return Command(name, args)


def parse_reply(line: bytes) -> Reply:
    """Parse one reply line (terminator stripped or not).

    Raises:
        ProtocolError: anything that is not one of OK, J, S, T, E as documented.
    """
    tokens = _tokens(line)
    if not tokens:
        raise ProtocolError(f"not a reply line: {bytes(line[:MAX_LINE_BYTES + 2])!r}")
    kind, rest = tokens[0], tokens[1:]
    if kind == b"OK" and not rest:
        return Reply("OK")
    if kind == b"J" and len(rest) == N_JOINTS and all(_INT_TOKEN.fullmatch(t) for t in rest):
        return Reply("J", units=tuple(int(t) for t in rest))
    if kind == b"S" and len(rest) == 1 and rest[0] in (b"READY", b"LOCKED"):
        return Reply("S", text=rest[0].decode("ascii"))
    if kind == b"T" and len(rest) == 1 and _SECONDS_TOKEN.fullmatch(rest[0]):
        return Reply("T", seconds=float(rest[0]))
    if kind == b"E" and rest and re.fullmatch(rb"[0-9]{1,3}", rest[0]):
        return Reply("E", code=int(rest[0]), text=b" ".join(rest[1:]).decode("ascii"))
    raise ProtocolError(f"not a reply line: {bytes(line[:MAX_LINE_BYTES + 2])!r}")


def _tokens(line: bytes) -> list[bytes] | None:
    """Printable-ASCII tokens of one line, or None if it has other bytes or is too long."""
    body = bytes(line).rstrip(b"\r\n")
    if len(body) > MAX_LINE_BYTES or not all(0x20 <= b < 0x7F for b in body):
        return None
    return body.split()


def _checked_line(line: bytes) -> bytes:
    if len(line) > MAX_LINE_BYTES:
        raise ProtocolError(f"line of {len(line)} bytes is longer than {MAX_LINE_BYTES}: {line[:20]!r}...")
    return line


class LineBuffer:
    """Splits a byte stream into lines; an overlong line comes out once as `None`.

    Bytes of an overlong line are dropped up to and including its terminator, so the stream
    resynchronises at the next line. Memory is bounded by `MAX_LINE_BYTES`.
    """

    def __init__(self, *, terminators: bytes = b"\n\r", max_bytes: int = MAX_LINE_BYTES) -> None:
        self._terminators = terminators
        self._max = max_bytes
        self._line = bytearray()
        self._overlong = False

    def feed(self, data: bytes) -> list[bytes | None]:
        """Add bytes; return the complete lines (terminator stripped, empty ones skipped)."""
        lines: list[bytes | None] = []
        for byte in bytes(data):
            if byte in self._terminators:
                self._finish(lines)
            elif len(self._line) < self._max:
                self._line.append(byte)
            else:
                self._overlong = True
        return lines

    def _finish(self, lines: list[bytes | None]) -> None:
        if self._overlong:
            lines.append(None)
        elif self._line:
            lines.append(bytes(self._line))
        self._line.clear()
        self._overlong = False


# ---------------------------------------------------------------- force controller frames


def crc16(data: bytes) -> int:
    """CRC-16/XMODEM of `data` (polynomial 0x1021, init 0; the standard library's crc_hqx)."""
    return binascii.crc_hqx(bytes(data), 0)


STATUS_SATURATED = 0x01
"""Frame status bit: at least one count was clipped at +-32767."""

STATUS_BIASED = 0x02
"""Frame status bit: the device subtracts a bias (sent BI since FT)."""


@dataclass(frozen=True)
class Frame:
    """One force controller frame.

    Attributes:
        counter: Frame number modulo 256, one more than the previous frame the device sent.
        status: Bit field: `STATUS_SATURATED`, `STATUS_BIASED`; other bits are reserved (0).
        counts: Fx, Fy, Fz, Tx, Ty, Tz, shape (6,), int16; 1 count = 0.01 ozf (forces) or
            0.01 ozf*in (torques).
    """

    counter: int
    status: int
    counts: np.ndarray


def encode_frame(counter: int, counts: np.ndarray, *, status: int = 0) -> bytes:
    """Sync, counter, status, six big-endian int16 counts, big-endian CRC-16: 18 bytes.

    The CRC covers counter, status and counts (bytes 2..15).

    Raises:
        ProtocolError: counts not six values that fit int16.
    """
    values = np.asarray(counts)
    if values.shape != (6,) or np.any(values < -32768) or np.any(values > 32767):
        raise ProtocolError(f"a frame carries six int16 counts, got {values!r}")
    body = bytes([counter & 0xFF, status & 0xFF]) + values.astype(">i2").tobytes()
    return FRAME_SYNC + body + crc16(body).to_bytes(2, "big")


def decode_frame(data: bytes) -> Frame:
    """Decode exactly one `FRAME_SIZE`-byte frame.

    Raises:
        ProtocolError: wrong length, no sync marker or a bad CRC.
    """
    data = bytes(data)
    if len(data) != FRAME_SIZE or not data.startswith(FRAME_SYNC):
        raise ProtocolError(f"a frame is {FRAME_SIZE} bytes starting {FRAME_SYNC.hex()}, got {data.hex()}")
    body, sent = data[2:-2], int.from_bytes(data[-2:], "big")
    if crc16(body) != sent:
        raise ProtocolError(f"frame CRC {sent:04x} != {crc16(body):04x} computed")
    counts = np.frombuffer(body[2:], dtype=">i2").astype(np.int16)
    return Frame(counter=body[0], status=body[1], counts=counts)


class FrameScanner:
    """Finds valid frames in a byte stream, dropping garbage, torn and corrupt frames.

    Each `feed` scans for the sync marker, checks the CRC, and on a bad frame drops one byte and
    scans again, so it always consumes input and resynchronises on the next good frame. A
    corrupt candidate passes the CRC-16 by chance with probability 2**-16.

    Attributes:
        dropped_bytes: Bytes discarded so far (garbage and bad frames).
        bad_frames: Sync markers whose 18 bytes failed the CRC.
        skipped: The most recent discarded bytes (at most 128), where a text error line such
            as ``E 7 not initialised`` shows up.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.dropped_bytes = 0
        self.bad_frames = 0
        self.skipped = bytearray()

    @property
    def pending(self) -> int:
        """Bytes held back as the possible start of a frame."""
        return len(self._buffer)

    def feed(self, data: bytes) -> list[Frame]:
        """Add bytes; return every complete valid frame among them, in order."""
        self._buffer += data
        frames: list[Frame] = []
        while True:
            start = self._buffer.find(FRAME_SYNC)
            if start < 0:
                keep = 1 if self._buffer.endswith(FRAME_SYNC[:1]) else 0
                self._drop(len(self._buffer) - keep)
                return frames
            self._drop(start)
            if len(self._buffer) < FRAME_SIZE:
                return frames
            try:
                frames.append(decode_frame(bytes(self._buffer[:FRAME_SIZE])))
                del self._buffer[:FRAME_SIZE]
            except ProtocolError:
                self.bad_frames += 1
                self._drop(1)

    def error_line(self) -> Reply | None:
        """An `E <code> <text>` line among the skipped bytes, if one has arrived complete."""
        match = _ERROR_LINE.search(self.skipped)
        if match is None:
            return None
        return Reply("E", code=int(match.group(1)), text=match.group(2).decode("ascii"))

    def _drop(self, n: int) -> None:
        if n <= 0:
            return
        self.skipped += self._buffer[:n]
        del self.skipped[:-128]
        del self._buffer[:n]
        self.dropped_bytes += n


def wrench_to_counts(wrench: np.ndarray) -> tuple[np.ndarray, bool]:
    """SI wrench -> frame counts, rounded and clipped to int16.

    Args:
        wrench: Fx, Fy, Fz [N], Tx, Ty, Tz [N m], shape (6,).

    Returns:
        The counts, shape (6,), int16 (1 count = 0.01 ozf or 0.01 ozf*in), and whether any
        component saturated at +-32767.
    """
    raw = np.rint(np.asarray(wrench, dtype=float) / _COUNT_SCALE)
    clipped = np.clip(np.nan_to_num(raw), -32767, 32767)
    return clipped.astype(np.int16), bool(np.any(clipped != raw))


def counts_to_wrench(counts: np.ndarray) -> np.ndarray:
    """Frame counts, shape (6,) -> Fx, Fy, Fz [N], Tx, Ty, Tz [N m], shape (6,)."""
    return np.asarray(counts, dtype=float) * _COUNT_SCALE


# ---------------------------------------------------------------- port handling of the drivers


class SerialLink:
    """What both drivers do with their pyserial port: open and close it explicitly (never in
    ``__init__``), send with stale input dropped, and read one bounded line with a timeout.

    Args:
        port: A pyserial-like object (``read``, ``read_until``, ``write``, ``flush``,
            ``reset_input_buffer``, ``in_waiting``, ``timeout``, ``open``, ``close``,
            ``is_open``), open or not.
        owns_port: Whether `close` closes a port that was already open when `open` was called.
    """

    device = "serial device"

    def __init__(self, port, *, owns_port: bool = True) -> None:
        self._port = port
        self._owns_port = owns_port
        self._opened_port = False

    @property
    def port_name(self) -> str:
        """The port's device path or URL, for messages."""
        return str(getattr(self._port, "port", None) or getattr(self._port, "name", None)
                   or "its port")

    def open(self):
        """Open the port (if it is not open yet) and drop anything already received."""
        with self._link_errors("open"):
            if not self._port.is_open:
                self._port.open()
                self._opened_port = True
            self._port.reset_input_buffer()
        _logger.info("%s on %s", self.device, getattr(self._port, "port", self._port))
        return self

    def close(self) -> None:
        """Close the port if this driver opened it or owns it."""
        if self._port.is_open and (self._owns_port or self._opened_port):
            self._port.close()
        self._opened_port = False

    def __enter__(self):
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def _send(self, data: bytes) -> None:
        """Drop stale input (a late reply to an earlier request), then write `data`."""
        if not self._port.is_open:
            raise ProtocolError(f"the {self.device}'s port is not open: use open() or a with block")
        with self._link_errors("write to"):
            stale = self._port.in_waiting
            if stale:
                _logger.warning("%s: dropping %d stale bytes", self.device, stale)
            self._port.reset_input_buffer()
            _logger.debug("%s <- %r", self.device, data)
            self._port.write(data)
            self._port.flush()

    def _read_line(self, timeout_s: float) -> bytes | None:
        """One line up to LF within `timeout_s` [s]; None on timeout.

        Raises:
            ProtocolError: more than `MAX_LINE_BYTES` bytes without a line end.
        """
        with self._link_errors("read from"):
            self._set_timeout(timeout_s)
            data = self._port.read_until(b"\n", MAX_LINE_BYTES + 2)
        _logger.debug("%s -> %r", self.device, data)
        if data.endswith(b"\n"):
            return bytes(data)
        if len(data) >= MAX_LINE_BYTES + 2:
            self._port.reset_input_buffer()
            raise ProtocolError(f"the {self.device} sent a line longer than {MAX_LINE_BYTES} bytes: "
                                f"{bytes(data[:20])!r}...")
        if data:
            _logger.warning("%s: torn reply %r, no line end within %s s", self.device, bytes(data), timeout_s)
        return None

    @contextmanager
    def _link_errors(self, action: str) -> Iterator[None]:
        """OSError / pyserial errors of the port as one SerialLinkLost naming port and device."""
        try:
            yield
        except OSError as error:
            raise SerialLinkLost(self._lost(action, error.strerror or str(error))) from None
        except Exception as error:
            if type(error).__name__ not in ("SerialException", "PortNotOpenError"):
                raise
            raise SerialLinkLost(self._lost(action, str(error))) from None

    def _lost(self, action: str, reason: str) -> str:
        return (f"cannot {action} the {self.device} on {self.port_name} ({reason}): check that it "
                "(or `forcetrace emulate`) is running, powered and connected, and that the port "
                "is the right one")

    def _set_timeout(self, timeout_s: float) -> None:
        if self._port.timeout != timeout_s:
            self._port.timeout = timeout_s
