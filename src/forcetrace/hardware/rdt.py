"""ATI Net F/T packets: RDT requests and records over UDP, and the ``netftapi2.xml`` settings.

Layout as ATI publishes it for the Net F/T (and Schunk's re-badged boxes), all big-endian:

* request, 8 bytes: uint16 header ``0x1234``, uint16 command, uint32 sample count
  (0 = until stopped);
* record, 36 bytes: uint32 rdt_sequence, uint32 ft_sequence, uint32 status, then Fx, Fy, Fz, Tx,
  Ty, Tz as int32 counts; newtons = counts / cfgcpf, newton-metres = counts / cfgcpt when the
  configured units are N and N m (see `FORCE_UNITS_N`, `TORQUE_UNITS_NM` for the others).

``rdt_sequence`` numbers the records of one request's stream (1, 2, ...); ``ft_sequence`` is the
sensor's own sample counter and keeps counting across requests. Both wrap at 2**32.
Every parser here takes arbitrary bytes and returns a value or raises `ProtocolError`.
"""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass

import numpy as np

from forcetrace.errors import ProtocolError

RDT_PORT = 49152
"""The Net F/T's RDT port (UDP)."""

RDT_HEADER = 0x1234
CMD_STOP = 0x0000
CMD_START_REALTIME = 0x0002
CMD_START_BUFFERED = 0x0003
CMD_SET_SOFTWARE_BIAS = 0x0042
COMMAND_NAMES = {CMD_STOP: "stop streaming", CMD_START_REALTIME: "start real-time streaming",
                 CMD_START_BUFFERED: "start buffered streaming", CMD_SET_SOFTWARE_BIAS: "set software bias"}

_REQUEST = struct.Struct(">HHI")
_RECORD = struct.Struct(">III6i")
REQUEST_SIZE = _REQUEST.size
RECORD_SIZE = _RECORD.size
"""8 and 36 bytes."""

INT32_MAX = 2**31 - 1

STATUS_BITS = {
    0x80000000: "error (summary bit: another bit says which)",
    0x40000000: "CPU or RAM error",
    0x20000000: "digital board error",
    0x10000000: "analog board error",
    0x08000000: "serial link communication error",
    0x04000000: "program memory check failed",
    0x02000000: "halted: configuration errors",
    0x01000000: "settings validation error",
    0x00800000: "configuration does not fit the calibration",
    0x00400000: "network communication failure",
    0x00200000: "CAN communication error",
    0x00100000: "RDT communication error",
    0x00080000: "EtherNet/IP protocol failure",
    0x00040000: "DeviceNet protocol failure",
    0x00020000: "transducer saturated or A/D error",
    0x00010000: "monitor condition latched",
    0x00004000: "watchdog timeout",
    0x00002000: "stack check error",
    0x00001000: "serial EEPROM failure",
    0x00000800: "serial flash failure",
    0x00000400: "analog board watchdog timeout",
    0x00000200: "strain gage excitation current too high",
    0x00000100: "strain gage excitation current too low",
    0x00000080: "artificial analog ground out of range",
    0x00000040: "analog board power supply too high",
    0x00000020: "analog board power supply too low",
    0x00000010: "serial link data unavailable",
    0x00000008: "reference voltage or power monitoring error",
    0x00000004: "internal temperature error",
    0x00000002: "HTTP protocol failure",
}
"""Status word bit -> meaning (0 is healthy)."""

STATUS_SATURATED = 0x80020000
"""What the emulator sends when a count was clipped at the int32 range."""

STATUS_MONITOR_WARNING = 0x80010000
"""A latched monitor condition (a user threshold): a warning, the counts are still valid."""

FORCE_UNITS_N = {"N": 1.0, "kN": 1000.0, "lbf": 4.4482216152605, "klbf": 4448.2216152605,
                 "kgf": 9.80665, "gf": 0.00980665}
"""Force unit label (``scfgfu``) -> newtons per unit."""

TORQUE_UNITS_NM = {"Nm": 1.0, "N-m": 1.0, "Nmm": 0.001, "N-mm": 0.001, "kNm": 1000.0, "kN-m": 1000.0,
                   "lbf-in": 0.112984829027617, "lbfin": 0.112984829027617,
                   "lbf-ft": 1.3558179483314, "lbfft": 1.3558179483314,
                   "kgf-cm": 0.0980665, "kgfcm": 0.0980665}
"""Torque unit label (``scfgtu``) -> newton-metres per unit."""

_FORCE_CODES = {1: "lbf", 2: "N", 3: "klbf", 4: "kN", 5: "kgf", 6: "gf"}
_TORQUE_CODES = {1: "lbf-in", 2: "lbf-ft", 3: "N-m", 4: "N-mm", 5: "kgf-cm", 6: "kN-m"}
"""``cfgfu`` / ``cfgtu`` unit codes -> labels (used when the label fields are absent)."""


@dataclass(frozen=True)
class Request:
    """One RDT request: a command and the number of records asked for (0 = until stopped)."""

    command: int
    sample_count: int = 0


@dataclass(frozen=True)
class Record:
    """One RDT record.

    Attributes:
        rdt_sequence: Position in the stream of the request that produced it (1 first).
        ft_sequence: The sensor's sample counter (counts across requests).
        status: Status word (0 healthy; `STATUS_BITS`).
        counts: Fx, Fy, Fz, Tx, Ty, Tz, shape (6,), int32 counts in the sensor frame.
    """

    rdt_sequence: int
    ft_sequence: int
    status: int
    counts: np.ndarray


def encode_request(request: Request) -> bytes:
    """The 8 bytes of a request.

    Raises:
        ProtocolError: a command or count outside uint16 / uint32.
    """
    if not 0 <= request.command <= 0xFFFF or not 0 <= request.sample_count <= 0xFFFFFFFF:
        raise ProtocolError(f"cannot encode {request}: command is uint16, sample count uint32")
    return _REQUEST.pack(RDT_HEADER, request.command, request.sample_count)


def decode_request(data: bytes) -> Request:
    """Parse one request datagram.

    Raises:
        ProtocolError: not 8 bytes, or a header other than 0x1234.
    """
    if len(data) != REQUEST_SIZE:
        raise ProtocolError(f"an RDT request is {REQUEST_SIZE} bytes, got {len(data)}")
    header, command, count = _REQUEST.unpack(data)
    if header != RDT_HEADER:
        raise ProtocolError(f"RDT request header {header:#06x}, expected {RDT_HEADER:#06x}")
    return Request(command, count)


def encode_record(record: Record) -> bytes:
    """The 36 bytes of a record.

    Raises:
        ProtocolError: counts not six int32 values.
    """
    counts = np.asarray(record.counts)
    if counts.shape != (6,) or np.any(np.abs(counts.astype(np.int64)) > INT32_MAX):
        raise ProtocolError(f"a record carries six int32 counts, got {counts!r}")
    return _RECORD.pack(record.rdt_sequence & 0xFFFFFFFF, record.ft_sequence & 0xFFFFFFFF,
                        record.status & 0xFFFFFFFF, *(int(c) for c in counts))


def decode_records(data: bytes) -> list[Record]:
    """The records of one datagram (one, or several in buffered mode).

    Raises:
        ProtocolError: a length that is not a positive multiple of 36 bytes.
    """
    if not data or len(data) % RECORD_SIZE:
        raise ProtocolError(f"an RDT datagram holds 36-byte records, got {len(data)} bytes")
    records = []
    for offset in range(0, len(data), RECORD_SIZE):
        rdt, ft, status, *counts = _RECORD.unpack_from(data, offset)
        records.append(Record(rdt, ft, status, np.array(counts, dtype=np.int32)))
    return records


def describe_status(status: int) -> str:
    """The meanings of the set bits of a status word, e.g. "transducer saturated or A/D error"."""
    if status == 0:
        return "healthy"
    names = [name for bit, name in STATUS_BITS.items() if status & bit and bit != 0x80000000]
    unknown = status & ~sum(STATUS_BITS)
    if unknown:
        names.append(f"undocumented bits {unknown:#010x}")
    return ", ".join(names) or STATUS_BITS[0x80000000]


def newer(a: int, b: int) -> bool:
    """Whether sequence number `a` comes after `b`, modulo 2**32 (serial-number arithmetic)."""
    return 0 < ((a - b) & 0xFFFFFFFF) < 0x80000000


# ---------------------------------------------------------------- netftapi2.xml


@dataclass(frozen=True)
class Calibration:
    """Count scales of the active configuration.

    Attributes:
        counts_per_force: ``cfgcpf``: counts per force unit.
        counts_per_torque: ``cfgcpt``: counts per torque unit.
        newtons_per_unit: Newtons per force unit (1 for N).
        newton_metres_per_unit: Newton-metres per torque unit (1 for N m).
    """

    counts_per_force: float
    counts_per_torque: float
    newtons_per_unit: float = 1.0
    newton_metres_per_unit: float = 1.0

    def to_wrench(self, counts: np.ndarray) -> np.ndarray:
        """Record counts, shape (6,) -> Fx, Fy, Fz [N], Tx, Ty, Tz [N m], shape (6,)."""
        scale = np.array([self.newtons_per_unit / self.counts_per_force] * 3
                         + [self.newton_metres_per_unit / self.counts_per_torque] * 3)
        return np.asarray(counts, dtype=float) * scale

    def to_counts(self, wrench: np.ndarray) -> tuple[np.ndarray, bool]:
        """SI wrench, shape (6,) -> int32 counts, and whether one was clipped at the int32 range."""
        scale = np.array([self.counts_per_force / self.newtons_per_unit] * 3
                         + [self.counts_per_torque / self.newton_metres_per_unit] * 3)
        raw = np.rint(np.nan_to_num(np.asarray(wrench, dtype=float) * scale))
        clipped = np.clip(raw, -INT32_MAX, INT32_MAX)
        return clipped.astype(np.int32), bool(np.any(clipped != raw))


def parse_settings(text: bytes | str) -> Calibration:
    """The count scales of a ``netftapi2.xml`` document (root ``netft``).

    Reads ``cfgcpf`` and ``cfgcpt``, and the units from ``scfgfu`` / ``scfgtu`` (labels) or
    ``cfgfu`` / ``cfgtu`` (codes); without either, N and N m.

    Raises:
        ProtocolError: not XML, no positive ``cfgcpf`` / ``cfgcpt``, or an unknown unit.
    """
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as error:
        raise ProtocolError(f"netftapi2.xml is not XML: {error}") from None
    fields = {child.tag: (child.text or "").strip() for child in root}
    cpf, cpt = _positive(fields, "cfgcpf"), _positive(fields, "cfgcpt")
    force_unit = fields.get("scfgfu") or _FORCE_CODES.get(_code(fields, "cfgfu"), "N")
    torque_unit = fields.get("scfgtu") or _TORQUE_CODES.get(_code(fields, "cfgtu"), "N-m")
    if force_unit not in FORCE_UNITS_N or torque_unit not in TORQUE_UNITS_NM:
        raise ProtocolError(f"netftapi2.xml units {force_unit!r} / {torque_unit!r}: known are "
                            f"{sorted(FORCE_UNITS_N)} and {sorted(TORQUE_UNITS_NM)}")
    return Calibration(cpf, cpt, FORCE_UNITS_N[force_unit], TORQUE_UNITS_NM[torque_unit])


def format_settings(calibration: Calibration, *, rdt_rate_hz: int) -> str:
    """A ``netftapi2.xml`` document in N and N m with these count scales (what the emulator serves)."""
    return ("<?xml version=\"1.0\" encoding=\"utf-8\"?>\n<netft>\n"
            "<prodname>forcetrace emulated Net F/T</prodname>\n"
            f"<cfgcpf>{int(calibration.counts_per_force)}</cfgcpf>\n"
            f"<cfgcpt>{int(calibration.counts_per_torque)}</cfgcpt>\n"
            "<cfgfu>2</cfgfu>\n<cfgtu>3</cfgtu>\n<scfgfu>N</scfgfu>\n<scfgtu>Nm</scfgtu>\n"
            f"<comrdtrate>{int(rdt_rate_hz)}</comrdtrate>\n<runstat>0x00000000</runstat>\n</netft>\n")


def _positive(fields: dict[str, str], tag: str) -> float:
    try:
        value = float(fields[tag])
    except (KeyError, ValueError):
        raise ProtocolError(f"netftapi2.xml has no number in <{tag}> (counts per unit)") from None
    if not value > 0 or not np.isfinite(value):
        raise ProtocolError(f"netftapi2.xml <{tag}> is {value}, counts per unit must be > 0")
    return value


def _code(fields: dict[str, str], tag: str) -> int:
    try:
        return int(fields.get(tag, "0"))
    except ValueError:
        return 0
