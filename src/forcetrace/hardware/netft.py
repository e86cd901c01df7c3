"""`NetFTSensor`: the `ForceSensor` interface over an ATI Net F/T (RDT over UDP, no vendor SDK).

URL: ``netft://HOST[:PORT][?cpf=N&cpt=N&http=PORT&watchdog_ms=MS]``, PORT the RDT port (UDP,
default 49152). Counts per force and per torque come from ``cpf`` / ``cpt`` in the URL, or else
from the sensor's ``netftapi2.xml`` over HTTP: from ``http=PORT`` if given, otherwise port 80
(the real sensor's) and then the RDT port's number over TCP (where ``forcetrace emulate`` serves it).

Each `read` asks for one record (command 0x0002, sample count 1), as the paper's 68000 read its
port when it needed a value: the reading is the load now, never a backlog, and an emulator calls
its sensor exactly once per read. UDP may lose, duplicate or reorder datagrams: a record whose
``ft_sequence`` is not newer than the newest one seen is dropped and counted (duplicate or out of
order); of the new records that are queued the latest wins; a request that gets no record within
``watchdog_s`` is a dropout (counted, asked again), and after ``retries`` more the read raises
`SensorFault`: a silent sensor never hangs the tracer. A record whose status word is not 0 is a
`SensorFault` naming the status bits (a latched monitor condition, 0x80010000, only warns).

`bias` sends the software bias command (0x0042): the paper's bias step, done by the sensor.
"""

from __future__ import annotations

import http.client
import logging
import select
import socket
import time
from urllib.parse import parse_qs, urlsplit

import numpy as np

from forcetrace.errors import ProtocolError, SensorFault, SensorNotInitialised, UsageError
from forcetrace.hardware.interfaces import Clock, ForceReading, ForceSensor
from forcetrace.hardware.rdt import (
    CMD_SET_SOFTWARE_BIAS,
    CMD_START_REALTIME,
    CMD_STOP,
    RDT_PORT,
    STATUS_MONITOR_WARNING,
    Calibration,
    Record,
    Request,
    decode_records,
    describe_status,
    encode_request,
    newer,
    parse_settings,
)
from forcetrace.hardware.serial_sensor import WallClock

logger = logging.getLogger(__name__)

URL_OPTIONS = ("cpf", "cpt", "http", "watchdog_ms")
"""Query keys a ``netft://`` URL may carry."""

MAX_XML_BYTES = 1 << 16
"""Longest netftapi2.xml read [bytes] (the real one is about 4 kB)."""

HTTP_PORT = 80


class NetFTSensor(ForceSensor):
    """An ATI Net F/T (or the emulator's) on the network; open it with `open()` or ``with``.

    Args:
        host: The sensor's address (name or IP).
        port: Its RDT port (UDP).
        calibration: Count scales; None reads them from netftapi2.xml at `initialise`.
        http_ports: HTTP ports tried in turn for netftapi2.xml; default 80, then `port`.
        clock: Stamps each reading; default a `WallClock`.
        watchdog_s: Longest wait for the record a request asks for [s]; longer is a dropout.
        retries: Requests repeated after a dropout before `read` raises `SensorFault`.
        R_base_sensor: Sensor-to-base rotation, shape (3, 3); default the interface's mounting.
    """

    def __init__(self, host: str, *, port: int = RDT_PORT, calibration: Calibration | None = None,
                 http_ports: tuple[int, ...] | None = None, clock: Clock | None = None,
                 watchdog_s: float = 0.25, retries: int = 2,
                 R_base_sensor: np.ndarray | None = None) -> None:
        self.host, self.port = host, int(port)
        self.calibration = calibration
        self.http_ports = http_ports if http_ports is not None else tuple(dict.fromkeys((HTTP_PORT, self.port)))
        self.clock = clock if clock is not None else WallClock()
        self.watchdog_s, self.retries = float(watchdog_s), int(retries)
        if R_base_sensor is not None:
            self.R_base_sensor = np.asarray(R_base_sensor, dtype=float)
        self._socket: socket.socket | None = None
        self._initialised = False
        self._newest_ft: int | None = None
        self.resyncs = 0
        """Datagrams dropped as duplicate, out of order or malformed (a count)."""
        self.missing_frames = 0
        """Requests that got no record within `watchdog_s` and were asked again (dropouts)."""
        self.duplicates = 0
        self.out_of_order = 0
        self.malformed = 0
        self.late = 0
        """New records that came only after a later request had been sent (dropped: stale)."""

    @staticmethod
    def check_url(url: str) -> None:
        """Raise UsageError if `url` is not a valid netft URL (before anything opens)."""
        parse_url(url)

    @classmethod
    def from_url(cls, url: str, *, clock: Clock | None = None) -> NetFTSensor:
        """A driver for ``netft://HOST[:PORT][?cpf=N&cpt=N&http=PORT&watchdog_ms=MS]``; not opened.

        Raises:
            UsageError: not such a URL (the message says what is valid).
        """
        host, port, options = parse_url(url)
        calibration = None
        if "cpf" in options:
            calibration = Calibration(options["cpf"], options["cpt"])
        http_ports = (int(options["http"]),) if "http" in options else None
        watchdog_s = options.get("watchdog_ms", 250.0) / 1000.0
        return cls(host, port=port, calibration=calibration, http_ports=http_ports, clock=clock,
                   watchdog_s=watchdog_s)

    # -- connection ---------------------------------------------------------------------------

    def open(self) -> NetFTSensor:
        """Make the UDP socket, bound to this sensor's address. The sensor still needs `initialise()`.

        Raises:
            UsageError: the host name cannot be resolved.
        """
        if self._socket is None:
            try:
                family, kind, proto, _, address = socket.getaddrinfo(self.host, self.port, type=socket.SOCK_DGRAM)[0]
            except socket.gaierror as error:
                raise UsageError(f"netft://{self.host}:{self.port}: cannot resolve the host ({error})") from None
            self._socket = socket.socket(family, kind, proto)
            self._socket.connect(address)  # only this sensor's datagrams are received
            self._socket.setblocking(False)
        self._initialised = False
        logger.info("Net F/T at %s:%d", self.host, self.port)
        return self

    def close(self) -> None:
        """Stop any stream and close the socket; initialise again after opening."""
        if self._socket is not None:
            self._send(Request(CMD_STOP))
            self._socket.close()
            self._socket = None
        self._initialised = False

    def __enter__(self) -> NetFTSensor:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- ForceSensor --------------------------------------------------------------------------

    def initialise(self) -> None:
        """Read the count scales (unless given), stop any stream another client left running.

        Does not touch the sensor's software bias (RDT has no reset): `bias` sets it anew.

        Raises:
            SensorFault: netftapi2.xml cannot be read or has no count scales.
        """
        if self._socket is None:
            self.open()
        self._initialised = False
        if self.calibration is None:
            self.calibration = fetch_calibration(self.host, self.http_ports, timeout_s=max(1.0, self.watchdog_s))
            logger.info("Net F/T counts per force %g, per torque %g", self.calibration.counts_per_force,
                        self.calibration.counts_per_torque)
        self._send(Request(CMD_STOP))
        self._discard_queued()
        self._newest_ft = None
        self._initialised = True

    def bias(self) -> None:
        """Send the software bias command (0x0042): the sensor subtracts its present load.

        RDT does not acknowledge it; the sensor handles requests in order, so the next read
        is biased.

        Raises:
            SensorNotInitialised: before `initialise`.
        """
        self._require_initialised()
        self._send(Request(CMD_SET_SOFTWARE_BIAS))
        logger.info("Net F/T software bias sent")

    def read(self) -> ForceReading:
        """One fresh record as a reading (sensor frame, bias removed by the sensor).

        Raises:
            SensorNotInitialised: before `initialise`.
            SensorFault: no record after 1 + `retries` requests of `watchdog_s` each, or a record
                whose status word reports an error.
        """
        self._require_initialised()
        for attempt in range(1 + self.retries):
            self._discard_queued()
            self._send(Request(CMD_START_REALTIME, 1))
            record = self._await_new(time.monotonic() + self.watchdog_s)
            if record is not None:
                return self._reading(record)
            self.missing_frames += 1
            logger.warning("Net F/T: no record within %.3f s (request %d of %d): dropout",
                           self.watchdog_s, attempt + 1, 1 + self.retries)
        raise SensorFault(f"the Net F/T at {self.host}:{self.port} sent no record in {1 + self.retries} "
                          f"requests of {self.watchdog_s:g} s each (dropout): check the address, the "
                          "cable and that no other client streams from it")

    # -- records ------------------------------------------------------------------------------

    def _reading(self, record: Record) -> ForceReading:
        if record.status and record.status != STATUS_MONITOR_WARNING:
            raise SensorFault(f"the Net F/T reports status {record.status:#010x}: "
                              f"{describe_status(record.status)}")
        if record.status:
            logger.warning("Net F/T status %#010x: %s", record.status, describe_status(record.status))
        if self.calibration is None:
            raise SensorNotInitialised("the Net F/T has no count scales: call initialise()")
        wrench = self.calibration.to_wrench(record.counts)
        return ForceReading(wrench=wrench, counts=record.counts.copy(), t_s=self.clock.now())

    def _await_new(self, deadline: float) -> Record | None:
        """The newest new record that arrives before `deadline` (monotonic [s]), with any
        others already queued behind it; None if none came."""
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not select.select([self._sock()], [], [], remaining)[0]:
                return None
            fresh = self._take_queued()
            if fresh:  # each is newer than the one before it: the latest wins
                return fresh[-1]

    def _discard_queued(self) -> None:
        """Drop what arrived since the last read: stale records (late answers, extra stream records)."""
        stale = self._take_queued()
        if stale:
            self.late += len(stale)
            logger.info("Net F/T: dropped %d late record(s)", len(stale))

    def _take_queued(self) -> list[Record]:
        """Every queued datagram's new records; duplicates, reordered and malformed ones counted."""
        fresh: list[Record] = []
        while True:
            try:
                data = self._sock().recv(4096)
            except (BlockingIOError, InterruptedError):
                return fresh
            except ConnectionRefusedError:  # ICMP port unreachable: nothing listens there (yet)
                continue
            try:
                records = decode_records(data)
            except ProtocolError as error:
                self.malformed += 1
                self.resyncs += 1
                logger.warning("Net F/T: dropped a malformed datagram: %s", error)
                continue
            fresh += [r for r in records if self._is_new(r)]

    def _is_new(self, record: Record) -> bool:
        newest = self._newest_ft
        if newest is not None and not newer(record.ft_sequence, newest):
            if record.ft_sequence == newest:
                self.duplicates += 1
            else:
                self.out_of_order += 1
            self.resyncs += 1
            logger.warning("Net F/T: dropped a %s record (ft_sequence %d, newest %d)",
                           "duplicate" if record.ft_sequence == newest else "reordered",
                           record.ft_sequence, newest)
            return False
        self._newest_ft = record.ft_sequence
        return True

    def _send(self, request: Request) -> None:
        try:
            self._sock().send(encode_request(request))
        except OSError as error:  # e.g. no route: the read that follows times out
            logger.warning("Net F/T: cannot send %s: %s", request, error)

    def _sock(self) -> socket.socket:
        if self._socket is None:
            raise ProtocolError(f"the Net F/T at {self.host}:{self.port} is not open: use open() or a with block")
        return self._socket

    def _require_initialised(self) -> None:
        if not self._initialised:
            raise SensorNotInitialised("the Net F/T is not initialised: call initialise() before bias() or read()")


def parse_url(url: str) -> tuple[str, int, dict[str, float]]:
    """Host, RDT port and numeric options of ``netft://HOST[:PORT][?cpf=N&cpt=N&http=PORT&watchdog_ms=MS]``.

    Raises:
        UsageError: another form, an unknown option, or cpf without cpt (or the other way).
    """
    valid = "give netft://HOST[:PORT][?cpf=N&cpt=N&http=PORT&watchdog_ms=MS], e.g. netft://192.168.1.1"
    try:
        parts = urlsplit(url)
        host, port = parts.hostname, parts.port
    except ValueError as error:
        raise UsageError(f"{url!r}: {error}; {valid}") from None
    if parts.scheme != "netft" or not host or parts.path not in ("", "/") or parts.fragment:
        raise UsageError(f"{url!r} is not a Net F/T URL: {valid}")
    options: dict[str, float] = {}
    for key, values in parse_qs(parts.query, keep_blank_values=True, strict_parsing=False).items():
        if key not in URL_OPTIONS:
            raise UsageError(f"{url!r}: unknown option {key!r}; the options are {', '.join(URL_OPTIONS)}")
        if len(values) != 1:
            raise UsageError(f"{url!r}: option {key!r} given {len(values)} times; give it once")
        try:
            options[key] = float(values[0])
        except ValueError:
            raise UsageError(f"{url!r}: {key}={values[0]!r} is not a number") from None
        if not options[key] > 0 or not np.isfinite(options[key]):
            raise UsageError(f"{url!r}: {key} must be a positive number")
    if ("cpf" in options) != ("cpt" in options):
        raise UsageError(f"{url!r}: give both cpf and cpt (counts per force and per torque) or neither")
    if "http" in options and not (options["http"] == int(options["http"]) and options["http"] < 65536):
        raise UsageError(f"{url!r}: http must be a TCP port number")
    return host, port if port is not None else RDT_PORT, options


def fetch_calibration(host: str, ports: tuple[int, ...], *, timeout_s: float) -> Calibration:
    """Count scales from ``http://HOST:PORT/netftapi2.xml``, trying `ports` in turn.

    Raises:
        SensorFault: none of them serves a usable netftapi2.xml (the message lists each failure).
    """
    failures = []
    for port in ports:
        connection = http.client.HTTPConnection(host, port, timeout=timeout_s)  # no proxy for a lab device
        try:
            connection.request("GET", "/netftapi2.xml")
            response = connection.getresponse()
            if response.status != 200:
                raise ProtocolError(f"HTTP {response.status} {response.reason}")
            return parse_settings(response.read(MAX_XML_BYTES))
        except (OSError, http.client.HTTPException, ProtocolError) as error:
            failures.append(f"http://{host}:{port}/netftapi2.xml: {error}")
        finally:
            connection.close()
    raise SensorFault("cannot read the Net F/T's counts per force and torque (" + "; ".join(failures)
                      + "); give them in the URL as ?cpf=N&cpt=N")
