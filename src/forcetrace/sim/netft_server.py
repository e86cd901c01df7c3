"""`NetFTServer`: any `ForceSensor` served as an ATI Net F/T (docs/protocol.md, section 4).

RDT over UDP: requests of 8 bytes, records of 36 (`forcetrace.hardware.rdt`); the sensor's
``netftapi2.xml`` over HTTP on TCP, by default on the same port number as RDT (so the URL
``netft://127.0.0.1:PORT`` alone finds both). One thread serves RDT: a request for N records
(0x0002 or 0x0003) gets the first at once and the rest at `stream_hz` (N = 0: until 0x0000 or
another request); 0x0042 calls ``ForceSensor.bias()``. Each record is one ``ForceSensor.read()``,
so a client that asks for one record per reading sees exactly the in-process sensor.

Example:
    >>> with NetFTServer(ws.sensor).serving() as server:  # doctest: +SKIP
    ...     print(server.sensor_url, server.http_url)
"""

from __future__ import annotations

import contextlib
import logging
import select
import socket
import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np

from forcetrace.errors import ProtocolError, SerialTimeout, UsageError
from forcetrace.hardware.interfaces import ForceSensor
from forcetrace.hardware.rdt import (
    CMD_SET_SOFTWARE_BIAS,
    CMD_START_BUFFERED,
    CMD_START_REALTIME,
    CMD_STOP,
    COMMAND_NAMES,
    STATUS_SATURATED,
    Calibration,
    Record,
    decode_request,
    encode_record,
    format_settings,
)

logger = logging.getLogger(__name__)

POLL_S = 0.05
"""How often the RDT thread checks whether it should stop [s]."""

DEFAULT_CALIBRATION = Calibration(counts_per_force=1_000_000, counts_per_torque=1_000_000)
"""What the emulator's netftapi2.xml says: 1e6 counts per N and per N m (a typical ATI setting)."""

STATUS_SENSOR_FAILED = 0x80000000 | 0x10000000
"""Status of a record whose sample failed (error summary + analog board error); counts are 0."""


class NetFTServer:
    """A `ForceSensor` behind RDT (UDP) and netftapi2.xml (HTTP) on one host address.

    Args:
        sensor: The sensor it reads (initialised when serving starts, as a powered Net F/T is).
        calibration: The count scales it uses and publishes.
        stream_hz: Record rate of a stream of more than one record [Hz].
        device_lock: Serialises device access with another server on the same workstation.
    """

    def __init__(self, sensor: ForceSensor, *, calibration: Calibration = DEFAULT_CALIBRATION,
                 stream_hz: float = 500.0, device_lock: threading.Lock | None = None) -> None:
        self.sensor = sensor
        self.calibration = calibration
        self.stream_hz = float(stream_hz)
        self._device_lock = device_lock if device_lock is not None else threading.Lock()
        self._stop = threading.Event()
        self._udp: socket.socket | None = None
        self._http: ThreadingHTTPServer | None = None
        self._threads: list[threading.Thread] = []
        self.host = "127.0.0.1"
        self.ft_sequence = 0
        """Samples taken so far (the last record's ft_sequence)."""
        self._client: tuple | None = None
        self._rdt_sequence = 0
        self._remaining: int | None = None  # records still due in the stream; None: until stopped
        self._streaming = False
        self._next_due = 0.0

    # -- addresses ----------------------------------------------------------------------------

    @property
    def rdt_port(self) -> int:
        """The UDP port RDT is served on."""
        return int(self._bound_udp().getsockname()[1])

    @property
    def http_port(self) -> int:
        """The TCP port netftapi2.xml is served on."""
        if self._http is None:
            raise UsageError("the Net F/T server is not serving")
        return int(self._http.server_address[1])

    @property
    def sensor_url(self) -> str:
        """``netft://HOST:PORT`` (with ``?http=N`` only if HTTP could not share the port number)."""
        url = f"netft://{self.host}:{self.rdt_port}"
        return url if self.http_port == self.rdt_port else f"{url}?http={self.http_port}"

    @property
    def http_url(self) -> str:
        """``http://HOST:PORT``: netftapi2.xml is at this address + ``/netftapi2.xml``."""
        return f"http://{self.host}:{self.http_port}"

    # -- serving ------------------------------------------------------------------------------

    def start(self, *, host: str = "127.0.0.1", rdt_port: int = 0, http_port: int | None = None) -> NetFTServer:
        """Bind and serve in daemon threads; initialise the sensor.

        Args:
            host: Address to bind.
            rdt_port: UDP port (0: a free one).
            http_port: TCP port of netftapi2.xml; None: RDT's number if free for TCP, else a free one.

        Raises:
            UsageError: `rdt_port` or `http_port` is in use.
        """
        if self._threads:
            raise RuntimeError("the Net F/T server is already serving")
        self.host = host
        self._udp, self._http = _bind(host, rdt_port, http_port, self._handler())
        with self._device_lock:
            self.sensor.initialise()
        self._stop.clear()
        self._threads = [threading.Thread(target=self._serve_rdt, name="netft-rdt", daemon=True),
                         threading.Thread(target=self._http.serve_forever, kwargs={"poll_interval": POLL_S},
                                          name="netft-http", daemon=True)]
        for thread in self._threads:
            thread.start()
        logger.info("Net F/T: RDT on udp %s:%d, netftapi2.xml on http %s:%d", host, self.rdt_port,
                    host, self.http_port)
        return self

    def stop(self, *, timeout_s: float = 5.0) -> None:
        """Stop both threads and close the sockets."""
        self._stop.set()
        if self._http is not None:
            self._http.shutdown()
        for thread in self._threads:
            thread.join(timeout_s)
        self._threads = []
        if self._http is not None:
            self._http.server_close()
            self._http = None
        if self._udp is not None:
            self._udp.close()
            self._udp = None

    @contextlib.contextmanager
    def serving(self, **addresses: int | str | None) -> Iterator[NetFTServer]:
        """Context manager: serve inside the block (`start` keywords), stop on exit."""
        self.start(**addresses)  # type: ignore[arg-type]
        try:
            yield self
        finally:
            self.stop()

    # -- RDT ----------------------------------------------------------------------------------

    def _serve_rdt(self) -> None:
        udp = self._bound_udp()
        while not self._stop.is_set():
            wait = POLL_S
            if self._streaming:
                wait = min(POLL_S, max(0.0, self._next_due - time.monotonic()))
            if select.select([udp], [], [], wait)[0]:
                try:
                    data, address = udp.recvfrom(2048)
                except OSError:  # e.g. ICMP from a client gone away
                    continue
                self._request(data, address)
            if self._streaming and time.monotonic() >= self._next_due:
                self._send_due()

    def _request(self, data: bytes, address: tuple) -> None:
        try:
            request = decode_request(data)
        except ProtocolError as error:
            logger.warning("Net F/T: ignored a datagram from %s: %s", address, error)
            return
        logger.debug("Net F/T <- %s %s", COMMAND_NAMES.get(request.command, hex(request.command)), request)
        if request.command == CMD_STOP:
            self._streaming = False
        elif request.command in (CMD_START_REALTIME, CMD_START_BUFFERED):
            self._client, self._rdt_sequence = address, 0
            self._remaining = request.sample_count or None
            self._streaming, self._next_due = True, time.monotonic()
            self._send_due()
        elif request.command == CMD_SET_SOFTWARE_BIAS:
            self._bias()
        else:
            logger.warning("Net F/T: command %#06x is not emulated (ignored)", request.command)

    def _send_due(self) -> None:
        """Send the record due now; end the stream when its count is reached."""
        self._next_due += 1.0 / self.stream_hz
        payload = self._sample()
        if payload is not None and self._client is not None:
            try:
                self._bound_udp().sendto(payload, self._client)
            except OSError as error:
                logger.warning("Net F/T: cannot send to %s: %s", self._client, error)
        if self._remaining is not None:
            self._remaining -= 1
            self._streaming = self._remaining > 0

    def _sample(self) -> bytes | None:
        """One sensor read as a record; None if the sensor had no sample (a dropout)."""
        status = 0
        try:
            with self._device_lock:
                wrench = np.asarray(self.sensor.read().wrench, dtype=float)
        except SerialTimeout as error:
            logger.warning("Net F/T: the sensor had no sample: %s", error)
            return None
        except Exception as error:  # a device fault must not kill the server thread
            logger.warning("Net F/T: sensor read failed: %s: %s", type(error).__name__, error)
            wrench, status = np.zeros(6), STATUS_SENSOR_FAILED
        counts, clipped = self.calibration.to_counts(wrench)
        if clipped:
            logger.warning("Net F/T: counts clipped at the int32 range")
            status |= STATUS_SATURATED
        self.ft_sequence = (self.ft_sequence + 1) & 0xFFFFFFFF
        self._rdt_sequence = (self._rdt_sequence + 1) & 0xFFFFFFFF
        return encode_record(Record(self._rdt_sequence, self.ft_sequence, status, counts))

    def _bias(self) -> None:
        try:
            with self._device_lock:
                self.sensor.bias()
        except Exception as error:  # a device fault must not kill the server thread
            logger.warning("Net F/T: bias failed: %s: %s", type(error).__name__, error)

    def _bound_udp(self) -> socket.socket:
        if self._udp is None:
            raise UsageError("the Net F/T server is not serving")
        return self._udp

    # -- HTTP ---------------------------------------------------------------------------------

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        document = format_settings(self.calibration, rdt_rate_hz=int(self.stream_hz)).encode("utf-8")

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802 (http.server's name)
                if self.path.split("?")[0] != "/netftapi2.xml":
                    self.send_error(404, "only /netftapi2.xml is served")
                    return
                self.send_response(200)
                self.send_header("Content-Type", "text/xml")
                self.send_header("Content-Length", str(len(document)))
                self.end_headers()
                self.wfile.write(document)

            def log_message(self, format: str, *args: object) -> None:  # noqa: A002
                logger.debug("Net F/T http: " + format, *args)

        return Handler


def _bind(host: str, rdt_port: int, http_port: int | None,
          handler: type[BaseHTTPRequestHandler]) -> tuple[socket.socket, ThreadingHTTPServer]:
    """A UDP socket and an HTTP server, on the same port number when `http_port` is None."""
    for _ in range(20):
        udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            udp.bind((host, rdt_port))
        except OSError as error:
            udp.close()
            raise UsageError(f"cannot serve RDT on udp {host}:{rdt_port}: {error}") from None
        wanted = http_port if http_port is not None else udp.getsockname()[1]
        try:
            return udp, ThreadingHTTPServer((host, wanted), handler)
        except OSError as error:
            if http_port is not None:
                udp.close()
                raise UsageError(f"cannot serve netftapi2.xml on tcp {host}:{http_port}: {error}") from None
            if rdt_port:  # a fixed RDT port whose number is taken for TCP: any free HTTP port
                return udp, ThreadingHTTPServer((host, 0), handler)
            udp.close()
    raise UsageError(f"found no port number free for both UDP and TCP on {host}")
