"""Force peaks between recorded points: what the force plot needs besides the recorded forces.

The tracer records one force per contour point, after the band hold; the largest forces of a
trace come in between (the approach's first push, concave corners, a step that pressed in too
far) and are counted only in ``max_force_oz``. `PeakLog` sits between the tracer and the force
sensor, passes every reading through unchanged and reports each excursion above a threshold
(the band's top, F_jam) once, with its largest |F_xy| and the workstation time of that reading.
`forcetrace.jobs.session` stores them as ``force_peak`` events, which `forcetrace plot` draws.

It only watches: nothing that moves the arm reads it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from forcetrace.hardware.interfaces import ForceReading, ForceSensor

PEAK_EVENT = "force_peak"
"""Event kind of a stored peak; its detail is ``"<|F_xy|> N"``."""


def peak_detail(f_xy_n: float) -> str:
    """The stored detail of a peak of |F_xy| = f_xy_n [N]."""
    return f"{f_xy_n:.6g} N"


def parse_peak_detail(detail: str) -> float | None:
    """|F_xy| [N] from a stored peak's detail, or None if it is not one."""
    try:
        value = float(detail.removesuffix(" N"))
    except ValueError:
        return None
    return value if np.isfinite(value) else None


class PeakLog(ForceSensor):
    """A force sensor that notes force peaks and otherwise is the sensor it wraps (every
    `ForceSensor` member delegated explicitly).

    Args:
        sensor: The force sensor (a `forcetrace.hardware.interfaces.ForceSensor`).
        threshold_n: An excursion starts when |F_xy| in the base frame exceeds this [N].
        on_peak: Called with (t_s [s], |F_xy| [N]) of each excursion's largest reading, when the
            excursion ends (a reading at or below the threshold) or on `flush`.
    """

    def __init__(self, sensor: ForceSensor, *, threshold_n: float,
                 on_peak: Callable[[float, float], None]) -> None:
        self._sensor = sensor
        self.threshold_n = float(threshold_n)
        self.on_peak = on_peak
        self.peaks = 0
        self.max_n = 0.0
        """Largest |F_xy| of every reading passed through [N] (peaks or not)."""
        self._open: tuple[float, float] | None = None  # (t_s, |F_xy|) of the excursion so far

    def read(self) -> ForceReading:
        """One reading of the wrapped sensor, passed through; peaks noted on the way."""
        reading = self._sensor.read()
        f_base = np.asarray(self._sensor.R_base_sensor, dtype=float) @ np.asarray(reading.force, dtype=float)
        magnitude = float(np.hypot(f_base[0], f_base[1]))
        self.max_n = max(self.max_n, magnitude)
        if magnitude > self.threshold_n:
            if self._open is None or magnitude > self._open[1]:
                self._open = (float(reading.t_s), magnitude)
        else:
            self.flush()
        return reading

    def flush(self) -> None:
        """Report the excursion in progress, if any (call when the trace ends)."""
        if self._open is not None:
            t_s, magnitude = self._open
            self._open = None
            self.peaks += 1
            self.on_peak(t_s, magnitude)

    @property
    def R_base_sensor(self) -> np.ndarray:
        """The wrapped sensor's rotation from sensor to base frame, (3, 3)."""
        return self._sensor.R_base_sensor

    @R_base_sensor.setter
    def R_base_sensor(self, value: np.ndarray) -> None:
        self._sensor.R_base_sensor = value

    @property
    def resyncs(self) -> int:
        """The wrapped sensor's link resynchronisations."""
        return self._sensor.resyncs

    @resyncs.setter
    def resyncs(self, value: int) -> None:
        self._sensor.resyncs = value

    @property
    def missing_frames(self) -> int:
        """The wrapped sensor's frames asked for again."""
        return self._sensor.missing_frames

    @missing_frames.setter
    def missing_frames(self, value: int) -> None:
        self._sensor.missing_frames = value

    def initialise(self) -> None:
        """Initialise the wrapped sensor."""
        self._sensor.initialise()

    def reinitialise(self) -> None:
        """Initialise the wrapped sensor again, keeping its bias."""
        self._sensor.reinitialise()

    def bias(self) -> None:
        """Bias the wrapped sensor."""
        self._sensor.bias()

    def clear_bias(self) -> None:
        """Clear the wrapped sensor's bias (if it can)."""
        self._sensor.clear_bias()
