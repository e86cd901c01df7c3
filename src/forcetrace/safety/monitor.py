"""`ForceMonitor`: force readings the tracer can trust, and the force watchdog's limit.

Every reading the tracer takes goes through `ForceMonitor.read`, which detects and survives
sensor faults, reporting each through ``on_fault(kind, detail)``:

    * dropout: a read raises SerialTimeout / ProtocolError (frame missing): read again, up to
      `retries` times, then SensorFault;
    * spike: a reading that jumps by more than `spike_jump_n` from the last accepted one (or is
      above F_jam) is read again with the arm at rest; if the two disagree by more than
      `agree_n` a third reading decides, the odd one out is the spike (two that never agree:
      SensorFault);
    * stuck: the same 16-bit counts, all six, with a non-zero torque, as the last accepted
      reading although the probe moved at least `stuck_move_m` in between (in contact the
      torque of the force about the sensor changes by several counts per 0.1 mm of travel; with
      noise no two readings agree): re-initialise the sensor (not re-bias: the probe may be in
      contact) and read again; still the same: SensorFault. A noise-free sensor reading zero
      torque (out of contact in the ideal profile, or a sensor without torque channels) cannot
      be told stuck from steady, and is not checked, except that a force that repeats itself
      exactly while the probe moved at least `stuck_move_m` along it (deeper or out) is stuck;
    * slip: a jolt (one reading off, as for a spike) after which the force settles more than
      `spike_jump_n` away from the last accepted reading, in contact: the object was bumped (an
      impulse, then a new contact, nearer or farther); the band hold or the loss recovery takes
      the new contact on (a rise past the watchdog's limit is re-approached by the watchdog,
      which reports the slip itself when there was no jolt to see);
    * serial-noise: the sensor driver reports resynchronisations (``resyncs``) on its line;
      frames its driver requested again after no answer (``missing_frames``) are dropouts.

The watchdog's limit (`over_limit`) is checked by the tracer on every accepted reading. It has
two tiers. A rise past `f_watchdog_n` (27 oz) that the probe's own last move explains (it moved
into the direction the new force points: an inner corner's second wall met by a right-angle step)
is real contact, not a fault: the band hold backs off from it, and only `f_hard_n` (34 oz, below
the 40 oz at which the drives saturate) trips the watchdog. A rise the motion does not explain
(the force grew while the probe moved along the wall or away: the object was bumped into it)
trips at `f_watchdog_n` and is re-approached as a slip. Clean ideal-profile traces of l-notch and
star met 27.7 oz at their inner corners (a 0.4 mm step on the 20 N/mm probe adds ~12 oz to the
band's 15) and were counted as slips before this distinction.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from forcetrace.errors import ProtocolError, SensorFault, SerialTimeout
from forcetrace.hardware.interfaces import ForceReading, ForceSensor
from forcetrace.units import ozf_to_newtons

FaultSink = Callable[[str, str], None]

DEFAULT_WATCHDOG_N = float(ozf_to_newtons(27.0))
"""The watchdog's default limit on |F_xy| [N] (see `forcetrace.safety.Envelope.f_watchdog_n`)."""

DEFAULT_HARD_LIMIT_N = float(ozf_to_newtons(34.0))
"""The watchdog's limit on |F_xy| a move into the force may reach [N]: the largest the paper's
step makes at an inner corner (~31 oz head-on with the ideal profile's probe) plus margin, below
the 40 oz at which the simulated drives saturate."""

INTO_FORCE_COS = 0.5
"""A move explains a force rise if it went within 60 degrees of the new force's direction."""


class ForceMonitor:
    """Fault-tolerant force reading for one trace.

    Args:
        f_jam_n: F_jam [N]: a reading above it is always confirmed by a second one.
        f_contact_n: F_contact_min [N]: a last reading above it is in contact (slips are told
            only in contact).
        f_watchdog_n: The watchdog's limit on |F_xy| [N] for a rise the last move does not
            explain.
        f_hard_n: The watchdog's limit on |F_xy| [N] for any reading.
        spike_jump_n: A change of |F| larger than this from the last accepted reading is
            confirmed by a second reading [N] (8 oz: a 0.4 mm step on the 8 N/mm probe changes
            the force by at most about 3 N = 11 oz on a corner, usually far less).
        agree_n: Two readings at rest agreeing within this are the same force [N] (3 oz, 8 sigma
            of the paper profile's difference of two noisy readings).
        retries: Reads tried after a dropout before giving up.
        stuck_move_m: Probe travel between two readings above which identical counts mean a
            frozen sensor [m] (two controller units at the tip).
        on_fault: Called with (kind, detail) for each detected fault.
    """

    def __init__(self, *, f_jam_n: float, f_contact_n: float = float(ozf_to_newtons(5.0)),
                 f_watchdog_n: float = DEFAULT_WATCHDOG_N,
                 f_hard_n: float = DEFAULT_HARD_LIMIT_N,
                 spike_jump_n: float = float(ozf_to_newtons(8.0)),
                 agree_n: float = float(ozf_to_newtons(3.0)), retries: int = 3,
                 stuck_move_m: float = 0.00015, on_fault: FaultSink | None = None) -> None:
        self.f_jam_n, self.f_watchdog_n, self.f_contact_n = f_jam_n, f_watchdog_n, f_contact_n
        self.f_hard_n = max(f_hard_n, f_watchdog_n)
        self._moved_m: np.ndarray | None = None
        self.spike_jump_n, self.agree_n = spike_jump_n, agree_n
        self.retries, self.stuck_move_m = retries, stuck_move_m
        self.on_fault = on_fault or (lambda kind, detail: None)
        self._last: ForceReading | None = None
        self._last_position: np.ndarray | None = None
        self._line_counts: dict[str, int] = {}

    @classmethod
    def for_config(cls, config, **options) -> ForceMonitor:
        """A monitor for a TraceConfig (its F_jam and F_contact_min)."""
        return cls(f_jam_n=config.f_jam_n, f_contact_n=config.f_contact_min_n, **options)

    def read(self, sensor: ForceSensor, *, position_m: np.ndarray | None = None) -> ForceReading:
        """One trustworthy reading, taken where the probe's set point is `position_m` (2,) [m].

        Raises:
            SensorFault: the faults persist after the retries described in the module doc.
        """
        reading = self._unstuck(sensor, self._read_once(sensor), position_m)
        reading = self._despiked(sensor, reading)
        position = None if position_m is None else np.array(position_m, dtype=float)
        self._moved_m = (None if position is None or self._last_position is None
                         else position - self._last_position)
        self._last, self._last_position = reading, position
        self._check_line(sensor)
        return reading

    def over_limit(self, f_base_n: np.ndarray) -> bool:
        """True if |F_xy| of the last accepted reading, (3,) [N] in the base frame, trips the
        watchdog: over `f_hard_n`, or over `f_watchdog_n` without a move into it (module doc)."""
        magnitude = float(np.hypot(f_base_n[0], f_base_n[1]))
        if magnitude > self.f_hard_n:
            return True
        return magnitude > self.f_watchdog_n and not self._moved_into(f_base_n)

    def _moved_into(self, f_base_n: np.ndarray) -> bool:
        """True if the move before the last reading went towards the force's xy direction."""
        moved = self._moved_m
        if moved is None:
            return False
        length = float(np.hypot(moved[0], moved[1]))
        magnitude = float(np.hypot(f_base_n[0], f_base_n[1]))
        if length < 1e-7 or magnitude <= 0.0:
            return False
        cos = float(moved[0] * f_base_n[0] + moved[1] * f_base_n[1]) / (length * magnitude)
        return cos >= INTO_FORCE_COS

    def forget(self) -> None:
        """Drop the last accepted reading (after the sensor was re-initialised or the arm parked)."""
        self._last = self._last_position = self._moved_m = None

    # -- faults -----------------------------------------------------------------------------

    def _read_once(self, sensor: ForceSensor) -> ForceReading:
        """sensor.read(), read again after a dropout (SerialTimeout, ProtocolError)."""
        for attempt in range(self.retries + 1):
            try:
                return sensor.read()
            except (SerialTimeout, ProtocolError) as error:
                self.on_fault("dropout", f"read {attempt + 1} failed: {error}")
        raise SensorFault(f"the force sensor sent no reading in {self.retries + 1} tries (dropout)")

    def _despiked(self, sensor: ForceSensor, first: ForceReading) -> ForceReading:
        """`first`, or the agreeing re-reading if it jumped implausibly (spike)."""
        if not self._suspicious(first):
            return first
        second = self._read_once(sensor)
        if self._agree(first, second):
            return second
        third = self._read_once(sensor)
        for odd, pair in ((first, (second, third)), (second, (first, third))):
            if self._agree(*pair):
                jump = float(np.linalg.norm(odd.force - pair[1].force))
                if odd is first and self._moved_object(pair[1]):
                    self.on_fault("slip", f"the force settled {self._change_n(pair[1]) / ozf_to_newtons(1.0):.1f} "
                                  f"oz from the last reading after a {jump / ozf_to_newtons(1.0):.1f} oz "
                                  "jolt: the object moved")
                else:
                    self.on_fault("spike", f"one reading {jump / ozf_to_newtons(1.0):.1f} oz off its "
                                  "neighbours, read again")
                return pair[1]
        raise SensorFault("the force sensor's readings at rest disagree by more than "
                          f"{self.agree_n / ozf_to_newtons(1.0):.1f} oz three times running")

    def _moved_object(self, settled: ForceReading) -> bool:
        """Whether a jolt (one odd reading) followed by a force that settled more than
        `spike_jump_n` away from the last accepted one, in contact, was the object moving
        (slip: a bump is an impulse, then a new contact) rather than a spike (one bad reading
        among steady ones)."""
        return (self._last is not None and _norm(self._last.force) > self.f_contact_n
                and self._change_n(settled) > self.spike_jump_n)

    def _change_n(self, reading: ForceReading) -> float:
        """|F - F_last| [N] from the last accepted reading (0 without one)."""
        return 0.0 if self._last is None else _norm(reading.force - self._last.force)

    def _suspicious(self, reading: ForceReading) -> bool:
        force = reading.force
        if _norm(force) > self.f_jam_n:
            return True
        return self._last is not None and _norm(force - self._last.force) > self.spike_jump_n

    def _agree(self, a: ForceReading, b: ForceReading) -> bool:
        return _norm(a.force - b.force) <= self.agree_n

    def _unstuck(self, sensor: ForceSensor, reading: ForceReading,
                 position_m: np.ndarray | None) -> ForceReading:
        """`reading`, or a fresh one after re-initialising a sensor that repeats itself."""
        if not self._frozen(reading, position_m, sensor):
            return reading
        self.on_fault("stuck", f"counts {np.asarray(reading.counts).tolist()} repeated exactly while "
                      f"the probe moved; sensor re-initialised")
        sensor.reinitialise()
        self._last = None  # frozen since the episode began: no baseline for a jump (no slip)
        fresh = self._read_once(sensor)
        if np.array_equal(fresh.counts, reading.counts):
            raise SensorFault("the force sensor repeats the same counts even after re-initialising "
                              "(stuck)")
        return fresh

    def _frozen(self, reading: ForceReading, position_m: np.ndarray | None,
                sensor: ForceSensor) -> bool:
        """True if the counts repeat the last accepted ones exactly although the probe moved
        (module doc): with a torque, any move; with a force but zero torque, a move along the
        force (deeper into the contact or out of it must change it; along a flat wall a
        noise-free sensor without torque may repeat itself). The cheap count checks come first:
        they almost never pass."""
        if self._last is None or position_m is None or self._last_position is None:
            return False
        counts = np.asarray(reading.counts)
        if not (_same_counts(counts, np.asarray(self._last.counts)) and np.any(counts != 0)):
            return False
        step = np.asarray(position_m, dtype=float)[:2] - self._last_position[:2]
        if np.any(counts[3:] != 0):
            return float(np.linalg.norm(step)) >= self.stuck_move_m
        f_xy = (np.asarray(sensor.R_base_sensor, dtype=float) @ np.asarray(reading.force, dtype=float))[:2]
        magnitude = float(np.hypot(f_xy[0], f_xy[1]))
        return magnitude > 0 and abs(float(step @ f_xy)) / magnitude >= self.stuck_move_m

    def _check_line(self, sensor: ForceSensor) -> None:
        """Report what a serial sensor driver survived on its own: resynchronisations after
        garbage or a bad CRC (serial-noise), frames requested again after no answer (dropout)."""
        for counter, kind, what in _LINE_COUNTERS:
            count = getattr(sensor, counter)  # ForceSensor.resyncs / missing_frames
            for _ in range(count - self._line_counts.get(counter, count)):
                self.on_fault(kind, f"{what} on the force controller's line")
            self._line_counts[counter] = count


_LINE_COUNTERS = (("resyncs", "serial-noise", "a resynchronisation after garbage or a bad CRC"),
                  ("missing_frames", "dropout", "a frame requested again after no answer"))
"""What `ForceMonitor._check_line` reports: (sensor counter, fault kind, what one count means)."""


def _norm(v: np.ndarray) -> float:
    """|v| of a vector, the same float as np.linalg.norm(v) without its argument handling.

    np.linalg.norm of a contiguous 1-D float64 vector is the square root of v.dot(v) (a BLAS
    dot, whose rounding a Python sum of squares does not reproduce); anything else goes to it.
    """
    v = np.asarray(v)
    if v.dtype != np.float64 or v.ndim != 1 or not v.flags.c_contiguous:
        return float(np.linalg.norm(v))
    return math.sqrt(v.dot(v))


def _same_counts(a: np.ndarray, b: np.ndarray) -> bool:
    """np.array_equal(a, b) for integer counts, on Python lists (faster for six values)."""
    return a.shape == b.shape and a.tolist() == b.tolist()
