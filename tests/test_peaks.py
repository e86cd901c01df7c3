"""Force peaks between recorded points are noted once per excursion above F_jam."""

from __future__ import annotations

import numpy as np

from forcetrace.hardware.interfaces import ForceReading
from forcetrace.peaks import PeakLog, parse_peak_detail, peak_detail


class _Sensor:
    """Replays |F| along sensor y (= base x under the default mounting) in [N]."""

    R_base_sensor = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])

    def __init__(self, forces_n):
        self.forces, self.t = list(forces_n), 0.0
        self.resyncs = 7

    def read(self) -> ForceReading:
        self.t += 0.1
        return ForceReading(np.array([0.0, self.forces.pop(0), 0.0, 0, 0, 0]), np.zeros(6, np.int16), self.t)


def test_each_excursion_above_the_threshold_gives_its_largest_reading_once():
    sensor = _Sensor([1.0, 5.0, 7.5, 6.0, 2.0, 4.5, 9.0])
    peaks: list[tuple[float, float]] = []
    log = PeakLog(sensor, threshold_n=4.17, on_peak=lambda t, f: peaks.append((t, f)))
    readings = [log.read() for _ in range(7)]
    log.flush()
    assert np.allclose(peaks, [(0.3, 7.5), (0.7, 9.0)])  # the open one is flushed at the end
    assert [r.force[1] for r in readings] == [1.0, 5.0, 7.5, 6.0, 2.0, 4.5, 9.0]  # unchanged
    assert log.resyncs == 7 and log.peaks == 2  # the rest of the sensor shows through


def test_peak_detail_round_trips_and_rejects_other_text():
    assert parse_peak_detail(peak_detail(7.589)) == 7.589
    assert parse_peak_detail("contact vanished") is None and parse_peak_detail("nan N") is None


def test_the_log_is_a_force_sensor_delegating_every_member():
    from forcetrace.hardware.interfaces import ForceSensor

    calls = []

    class _Full(_Sensor):
        missing_frames = 3

        def initialise(self):
            calls.append("initialise")

        def bias(self):
            calls.append("bias")

        def clear_bias(self):
            calls.append("clear_bias")

    log = PeakLog(_Full([1.0]), threshold_n=5.0, on_peak=lambda t, f: None)
    log.initialise(), log.bias(), log.clear_bias()
    assert isinstance(log, ForceSensor) and calls == ["initialise", "bias", "clear_bias"]
    assert (log.resyncs, log.missing_frames) == (7, 3) and log.R_base_sensor[0, 1] == 1.0
