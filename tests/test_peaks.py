"""Force peaks between recorded points are noted once per excursion above F_jam."""

from __future__ import annotations

import numpy as np

from forcetrace.hardware.interfaces import ForceReading
from forcetrace.tracing.peaks import PeakLog, parse_peak_detail, peak_detail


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


def test_the_peak_force_is_one_figure_in_the_json_the_record_the_events_and_the_plot(tmp_path):
    """max_force_oz counts every reading of the trace (the peak log's too: approach, corners,
    parking), so no stored force_peak event exceeds it and the force plot's title gives it."""
    import json
    import subprocess
    import sys

    import matplotlib

    matplotlib.use("Agg")
    from test_bad_input import ENV

    from forcetrace.commands.plot import stored_figure
    from forcetrace.store import Library
    from forcetrace.tracing.peaks import PEAK_EVENT, parse_peak_detail
    from forcetrace.units import newtons_to_ozf

    db = tmp_path / "lib.db"
    run = subprocess.run([sys.executable, "-m", "forcetrace.cli", "trace", "--shape", "l-notch",
                          "--db", str(db), "--json"], env=ENV, capture_output=True, text=True, timeout=300)
    summary = json.loads(run.stdout.splitlines()[-1])
    with Library.open(db, readonly=True) as library:
        record = library.trace(summary["trace_id"])
        peaks_oz = [float(newtons_to_ozf(parse_peak_detail(e.detail))) for e in library.events(record.trace_id)
                    if e.kind == PEAK_EVENT]
        title = stored_figure(library, record.trace_id, "force").axes[0].get_title()
    assert record.metrics["max_force_oz"] == summary["max_force_oz"]
    assert all(peak <= summary["max_force_oz"] + 1e-4 for peak in peaks_oz)  # 6 digits stored
    assert f"max {summary['max_force_oz']:.1f} oz" in title
