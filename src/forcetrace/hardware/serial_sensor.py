"""`SerialForceSensor`: the `ForceSensor` interface over the force controller's serial line.

Initialise with ``OP`` and ``FT`` (paper, section 1), then one binary frame per request byte
(docs/protocol.md). Frames are found by their sync marker and checked by CRC-16; garbage, torn
and corrupt frames are dropped and the request is repeated a bounded number of times.

Bias: by default the device's ``BI`` command (the force controller samples its load and
subtracts it from later frames); ``bias_mode="host"`` averages frames in this driver instead,
for a controller without a bias command. Before ``BI`` the driver reads one frame, the load the
device is about to subtract, so that a re-initialise (``FT``, which makes the device forget its
``BI``) with the probe on the part can subtract the same load here until the next bias.
"""

from __future__ import annotations

import logging
import time

import numpy as np
import serial

from forcetrace.errors import ProtocolError, SensorNotInitialised, SerialTimeout
from forcetrace.hardware.interfaces import Clock, ForceReading, ForceSensor
from forcetrace.hardware.protocol import (
    FRAME_REQUEST,
    FRAME_SIZE,
    SENSOR_COMMANDS,
    STATUS_BIASED,
    STATUS_SATURATED,
    Command,
    ErrorCode,
    Frame,
    FrameScanner,
    Reply,
    SerialLink,
    counts_to_wrench,
    encode_command,
    parse_reply,
)

logger = logging.getLogger(__name__)

MAX_GARBAGE_BYTES = 8 * FRAME_SIZE
"""Bytes dropped while waiting for one frame before the request counts as failed."""


class WallClock(Clock):
    """Workstation time as wall-clock seconds since this clock was made (monotonic)."""

    def __init__(self) -> None:
        self._origin_s = time.monotonic()

    def now(self) -> float:
        """Seconds since construction [s]."""
        return time.monotonic() - self._origin_s


class SerialForceSensor(SerialLink, ForceSensor):
    """A force controller behind a pyserial port; open it with `open()` or ``with``.

    Args:
        port: A pyserial-like object (see `SerialLink`), open or not.
        clock: Stamps each reading; default a `WallClock` (pass `SerialArm.clock()` for the
            emulator's workstation time).
        timeout_s: Timeout of each request [s].
        retries: Requests repeated after a timeout or a bad frame before giving up.
        bias_mode: "device" (the BI command) or "host" (average `bias_samples` frames here).
        bias_samples: Frames averaged by the host bias.
        R_base_sensor: Sensor-to-base rotation, shape (3, 3); default the interface's mounting.
        owns_port: Whether `close` closes the port.
    """

    device = "force controller"

    def __init__(
        self,
        port: serial.SerialBase,
        *,
        clock: Clock | None = None,
        timeout_s: float = 0.5,
        retries: int = 3,
        bias_mode: str = "device",
        bias_samples: int = 16,
        R_base_sensor: np.ndarray | None = None,
        owns_port: bool = True,
    ) -> None:
        if bias_mode not in ("device", "host"):
            raise ValueError(f"bias_mode must be 'device' or 'host', got {bias_mode!r}")
        super().__init__(port, owns_port=owns_port)
        self.clock = clock if clock is not None else WallClock()
        self.timeout_s = timeout_s
        self.retries = retries
        self.bias_mode = bias_mode
        self.bias_samples = bias_samples
        if R_base_sensor is not None:
            self.R_base_sensor = np.asarray(R_base_sensor, dtype=float)
        self._initialised = False
        self._bias_counts = np.zeros(6, dtype=np.int32)
        self._device_load: np.ndarray | None = None  # counts the last BI subtracts
        self._last_counter: int | None = None
        self.resyncs = 0
        """Times the driver dropped garbage or a bad-CRC frame and resynchronised (a count)."""
        self.missing_frames = 0
        """Frame requests that got no answer at all within the timeout (a count)."""

    @classmethod
    def from_url(cls, url: str, *, baudrate: int = 9600, timeout_s: float = 0.5, **options) -> SerialForceSensor:
        """A driver for the port at `url` (a device path or pyserial URL); not opened here."""
        port = serial.serial_for_url(url, do_not_open=True, baudrate=baudrate, timeout=timeout_s)
        return cls(port, timeout_s=timeout_s, **options)

    @classmethod
    def from_port(cls, port: serial.SerialBase, **options) -> SerialForceSensor:
        """A driver over an existing (possibly already open) serial-like object it does not own."""
        return cls(port, owns_port=False, **options)

    def open(self) -> SerialForceSensor:
        """Open the port (if not open yet). The controller still needs `initialise()`."""
        self._initialised = False
        return super().open()

    def close(self) -> None:
        """Close the port if this driver opened it or owns it; initialise again after opening."""
        super().close()
        self._initialised = False

    def hello(self) -> None:
        """Check that a force controller answers on the port (``OP``, which changes nothing a
        trace relies on: `initialise` still sends OP and FT), before anything moves.

        Raises:
            SerialTimeout: no answer (power, cable, port, or the robot controller's port, which
                waits for a LF the force controller's CR lines never send).
            ProtocolError: something else answers.
        """
        self._text_command("OP")

    def initialise(self) -> None:
        """Send ``OP`` then ``FT`` (each answered ``OK``); frames can be read afterwards.

        ``FT`` re-initialises the device: a device bias (``BI``) is gone until `bias` is called
        again (docs/protocol.md, section 2).

        Raises:
            SerialTimeout: the controller does not answer.
            ProtocolError: it answers with an error.
        """
        self._initialised = False
        for name in ("OP", "FT"):
            self._text_command(name)
        self._initialised = True
        self._bias_counts = np.zeros(6, dtype=np.int32)
        self._last_counter = None
        logger.info("force controller initialised (OP, FT)")

    def reinitialise(self) -> None:
        """`initialise` again, keeping the bias: a host bias (``bias_mode="host"``) as it is; a
        device bias, which ``FT`` makes the controller forget, as the load its ``BI`` subtracted
        (read just before it was sent), now subtracted here until the next `bias`. Without a
        bias before (nothing to keep) it is a plain `initialise`.

        Raises:
            SerialTimeout: the controller does not answer.
            ProtocolError: it answers with an error.
        """
        kept = self._bias_counts.copy() if self.bias_mode == "host" else self._device_load
        self.initialise()
        if kept is not None:
            self._bias_counts = kept.copy()
            logger.info("force controller re-initialised; %s bias %s counts kept", self.bias_mode,
                        kept.tolist())

    def bias(self) -> None:
        """Remove the present load (the table's weight) from later readings.

        Raises:
            SensorNotInitialised: before `initialise`.
        """
        self._require_initialised()
        if self.bias_mode == "device":
            frame = self._read_frame()  # the load BI is about to subtract (kept by reinitialise)
            load = frame.counts.astype(np.int32)
            if frame.status & STATUS_BIASED and self._device_load is not None:
                load = load + self._device_load  # a BI already active subtracted this much
            self._text_command("BI")
            self._device_load, self._bias_counts = load, np.zeros(6, dtype=np.int32)
            return
        frames = [self._read_frame().counts.astype(float) for _ in range(self.bias_samples)]
        self._bias_counts = np.rint(np.mean(frames, axis=0)).astype(np.int32)
        logger.info("host bias %s counts over %d frames", self._bias_counts.tolist(), self.bias_samples)

    def read(self) -> ForceReading:
        """One frame as a reading, bias removed, stamped by the clock.

        Raises:
            SensorNotInitialised: before `initialise`, or the controller says it is not.
            SerialTimeout, ProtocolError: no valid frame after `retries` repeated requests.
        """
        self._require_initialised()
        frame = self._read_frame()
        if frame.status & STATUS_SATURATED:
            logger.warning("force controller saturated: counts %s", frame.counts.tolist())
        raw = frame.counts.astype(np.int32)
        counts = np.clip(raw - self._bias_counts, -32768, 32767).astype(np.int16)
        return ForceReading(wrench=counts_to_wrench(counts), counts=counts, t_s=self.clock.now())

    def _require_initialised(self) -> None:
        if not self._initialised:
            raise SensorNotInitialised("the force controller is not initialised: call initialise() "
                                       "(it sends OP and FT) before bias() or read()")

    def _text_command(self, name: str) -> None:
        self._send(encode_command(Command(name), commands=SENSOR_COMMANDS, eol=b"\r"))
        line = self._read_line(self.timeout_s)
        if line is None:
            raise SerialTimeout(f"the force controller on {self.port_name} did not answer {name} "
                                f"within {self.timeout_s} s")
        self._check_text_reply(parse_reply(line), name)

    def _check_text_reply(self, reply: Reply, sent: str) -> None:
        if reply.kind == "OK":
            return
        if reply.kind == "E" and reply.code == ErrorCode.NOT_INITIALISED:
            self._initialised = False
            raise SensorNotInitialised(f"the force controller answered {sent} with: {reply.text}")
        detail = f"E {reply.code} {reply.text}" if reply.kind == "E" else reply.kind
        raise ProtocolError(f"the force controller on {self.port_name} answered {sent} with "
                            f"{detail}, expected OK")

    def _read_frame(self) -> Frame:
        """Request frames until one is valid, at most 1 + `retries` times."""
        for attempt in range(1 + self.retries):
            self._send(FRAME_REQUEST)
            resyncs = self.resyncs
            frame = self._await_frame()
            if frame is None and self.resyncs == resyncs:
                self.missing_frames += 1
            if frame is not None:
                self._check_counter(frame.counter)
                return frame
            logger.warning("no valid frame for request %d of %d", attempt + 1, 1 + self.retries)
        raise SerialTimeout(f"the force controller sent no valid frame in {1 + self.retries} requests "
                            f"of {self.timeout_s} s each (check the port, baud rate and cable)")

    def _await_frame(self) -> Frame | None:
        """Read until a valid frame arrives, the timeout expires or too much garbage came."""
        scanner = FrameScanner()
        deadline = time.monotonic() + self.timeout_s
        while scanner.dropped_bytes <= MAX_GARBAGE_BYTES:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            with self._link_errors("read from"):  # a dying peer: SerialLinkLost, never pyserial's own
                self._set_timeout(remaining)
                data = self._port.read(1)
                if not data:
                    break
                data += self._port.read(min(self._port.in_waiting, 4 * FRAME_SIZE))
            frames = scanner.feed(data)
            if frames:
                self._log_drops(scanner)
                return frames[0]
            error = scanner.error_line()
            if error is not None:
                self._check_text_reply(error, "a frame request")
        self._log_drops(scanner)
        return None

    def _check_counter(self, counter: int) -> None:
        expected = None if self._last_counter is None else (self._last_counter + 1) & 0xFF
        if expected is not None and counter != expected:
            logger.warning("frame counter %d, expected %d: a frame was lost or stale", counter, expected)
        self._last_counter = counter

    def _log_drops(self, scanner: FrameScanner) -> None:
        if scanner.dropped_bytes:
            self.resyncs += 1
            logger.warning("dropped %d bytes (%d bad frames) while resynchronising",
                           scanner.dropped_bytes, scanner.bad_frames)
