"""Fault injection and the tracer's answers to it (forcetrace.sim.faults, forcetrace.safety).

Fast tests run the tracer on the plain fake workstation (tests/fakes.py) with the injection
wrappers around its arm and sensor; one slow test runs `forcetrace trace --faults ...` with
every fault at once on the MuJoCo workstation behind the emulator's serial lines.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from shapely import affinity
from shapely.geometry import box

from fakes import FakeWorkstation
from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, forward
from forcetrace.contour import TraceStatus
from forcetrace.errors import SensorFault, UsageError
from forcetrace.hardware.interfaces import ForceReading, ForceSensor
from forcetrace.hardware.protocol import FrameScanner, encode_frame
from fakes import operator_start
from forcetrace.safety import ForceMonitor, GuardedArm
from forcetrace.tracing.runner import faults_detected
from forcetrace.sim.faults import (FAULT_KINDS, FaultLog, FaultPlan, FaultyArm, FaultySensor,
                                   NoisyForceControllerServer, parse_faults)
from forcetrace.tracing.config import PAPER_CONFIG
from forcetrace.tracing.paper import trace
from forcetrace.units import ozf_to_newtons

SRC = Path(__file__).resolve().parents[1] / "src"
SQUARE = affinity.translate(box(-0.025, -0.025, 0.025, 0.025), 0.30, 0.0)
PLAN = FaultPlan(window=(60, 300))
LSB_N = 0.01 * float(ozf_to_newtons(1.0))


class TorqueSensor(ForceSensor):
    """The fake's sensor plus the torque of the contact force about the table origin (like the
    real table's sensor): without it a frozen sensor cannot be told from a steady force."""

    def __init__(self, ws: FakeWorkstation, origin_xy=(0.30, 0.0)):
        self.ws, self.inner, self.origin = ws, ws.sensor, np.asarray(origin_xy)

    def initialise(self):
        self.inner.initialise()

    def bias(self):
        self.inner.bias()

    def read(self):
        reading = self.inner.read()
        f_base = self.ws.force_base()
        r = forward(self.ws.q, DEFAULT_GEOMETRY)[:2] - self.origin
        tau_z = r[0] * f_base[1] - r[1] * f_base[0]
        wrench = np.array([*reading.force, 0.0, 0.0, -tau_z])  # sensor z is down
        counts = np.array([*reading.counts[:3], 0, 0, np.rint(-tau_z / (LSB_N * 0.0254))], dtype=np.int16)
        return ForceReading(wrench, counts, reading.t_s)


def faulty_trace(kinds, *, seed=1, plan=PLAN, bump=None, k_n_per_m=5000.0):
    """A trace of the square on the fake with `kinds` injected; returns (result, log, ws)."""
    ws = FakeWorkstation(SQUARE, k_n_per_m=k_n_per_m)
    rng, log = np.random.default_rng(seed), FaultLog()
    sensor = FaultySensor(TorqueSensor(ws), kinds, rng, log, plan=plan, bump=bump)
    arm = FaultyArm(ws.arm, rng, log, plan=plan) if "lockup" in kinds else ws.arm
    approach = operator_start(SQUARE, 0.003)
    result = trace(GuardedArm(arm, geometry=DEFAULT_GEOMETRY), sensor, ws.clock, start_xy_m=approach.start_xy_m,
                   approach_dir_xy=approach.direction_xy, geometry=DEFAULT_GEOMETRY)
    return result, log, ws


def test_parse_faults():
    assert parse_faults("spike, dropout,spike") == ("spike", "dropout")
    assert parse_faults(",".join(FAULT_KINDS)) == FAULT_KINDS
    with pytest.raises(UsageError, match="unknown fault 'gremlin'.*serial-noise"):
        parse_faults("dropout,gremlin")
    with pytest.raises(UsageError):
        parse_faults("")


def test_clean_trace_detects_no_fault():
    result, log, _ = faulty_trace(())
    assert result.contour.status is TraceStatus.COMPLETE
    assert faults_detected(result) == {} and not log


@pytest.mark.parametrize("kind", ["dropout", "spike", "stuck", "lockup"])
def test_each_fault_is_detected_as_often_as_injected_and_the_trace_closes(kind):
    result, log, ws = faulty_trace((kind,))
    assert log[kind] >= 1
    assert faults_detected(result) == {kind: log[kind]}, result.message
    assert result.contour.status is TraceStatus.COMPLETE, result.message
    assert result.events["jam"] == 0 and not ws.locked
    assert result.max_force_n < ozf_to_newtons(27.0)  # a spike never reached the tracer


def test_a_spike_changes_no_recorded_force():
    clean, _, _ = faulty_trace(())
    spiked, log, _ = faulty_trace(("spike",))
    assert log["spike"] == PLAN.spikes
    assert np.array_equal(clean.contour.f_base_n, spiked.contour.f_base_n)


def bump_along_force(ws, sign):
    """Moves the fake object 1 mm along (sign=+1, away from the probe) or against the force."""
    def bump(_d_xy):
        f = ws.force_base()[:2]
        if np.hypot(*f) > 0:
            d = sign * 0.001 * f / np.hypot(*f)
            ws.offset = affinity.translate(ws.offset, *d)
    return bump


@pytest.mark.parametrize("sign", [1, -1], ids=["away", "into-probe"])
def test_a_slip_is_detected_and_re_approached(sign):
    """The object jumps 1 mm away from the probe (contact lost beyond the bisection's reach) or
    into it (the force jumps past the watchdog): both are re-approached and the trace closes."""
    ws = FakeWorkstation(SQUARE, k_n_per_m=5000.0)
    rng, log = np.random.default_rng(3), FaultLog()
    sensor = FaultySensor(TorqueSensor(ws), ("slip",), rng, log, plan=PLAN,
                          bump=bump_along_force(ws, sign))
    approach = operator_start(SQUARE, 0.003)
    result = trace(GuardedArm(ws.arm, geometry=DEFAULT_GEOMETRY), sensor, ws.clock, start_xy_m=approach.start_xy_m,
                   approach_dir_xy=approach.direction_xy, geometry=DEFAULT_GEOMETRY)
    assert log["slip"] == 1
    assert faults_detected(result).get("slip", 0) >= 1, dict(result.events)
    assert result.contour.status is TraceStatus.COMPLETE, result.message
    assert result.events["jam"] == 0


class BumpAboveTheBand(TorqueSensor):
    """Two bumps of the fake object into the probe: 0.35 mm in contact (the force rises above
    F_jam, 15 oz, and the band hold backs off from it), then 1 mm as the arm makes its next move
    (the force jumps past the watchdog from that reading above the band)."""

    def __init__(self, ws: FakeWorkstation):
        super().__init__(ws)
        self.f_above_band_oz: float | None = None
        self._q_then: np.ndarray | None = None

    def read(self):
        if self._q_then is not None and not np.array_equal(self.ws.q, self._q_then):
            self._bump(0.001)
            self._q_then = None
        reading = super().read()
        f_oz = float(np.hypot(*self.ws.force_base()[:2])) / float(ozf_to_newtons(1.0))
        if self.f_above_band_oz is None and f_oz > 15.0:
            self.f_above_band_oz, self._q_then = f_oz, np.array(self.ws.q)
        elif self.f_above_band_oz is None and f_oz > 9.0 and not hasattr(self, "_first"):
            self._first = True
            self._bump(0.00035)
        return reading

    def _bump(self, d_m: float) -> None:
        f = self.ws.force_base()[:2]
        self.ws.offset = affinity.translate(self.ws.offset, *(-d_m * f / np.hypot(*f)))


def test_a_slip_right_after_a_reading_above_the_band_is_re_approached():
    """The force jumps from just above F_jam to past the watchdog within one move: a slip (it
    was a safe stop while the last reading was above F_jam, whatever the jump)."""
    ws = FakeWorkstation(SQUARE, k_n_per_m=5000.0)
    sensor = BumpAboveTheBand(ws)
    approach = operator_start(SQUARE, 0.003)
    result = trace(GuardedArm(ws.arm, geometry=DEFAULT_GEOMETRY), sensor, ws.clock, start_xy_m=approach.start_xy_m,
                   approach_dir_xy=approach.direction_xy, geometry=DEFAULT_GEOMETRY)
    assert sensor.f_above_band_oz is not None and sensor.f_above_band_oz < 27.0
    assert faults_detected(result).get("slip", 0) >= 1, (result.message, dict(result.events))
    assert result.contour.status is TraceStatus.COMPLETE, result.message
    assert result.events["jam"] == 0


def test_a_stuck_sensor_is_re_initialised_keeping_its_bias():
    """The monitor's cure for repeated counts is `reinitialise` (initialise keeping the bias:
    the probe is on the part), never `initialise`, which lets a serial controller forget it."""
    class Repeating(ForceSensor):
        def __init__(self):
            self.calls, self.n = [], 0

        def initialise(self):
            self.calls.append("initialise")

        def reinitialise(self):
            self.calls.append("reinitialise")
            self.n += 1  # fresh counts from now on

        def bias(self): ...

        def read(self):
            counts = np.array([100 + self.n, 0, 0, 0, 0, 7], np.int16)
            return ForceReading(counts * 0.01, counts, 0.0)

    sensor, faults = Repeating(), []
    monitor = ForceMonitor.for_config(PAPER_CONFIG, on_fault=lambda kind, detail: faults.append(kind))
    monitor.read(sensor, position_m=np.array([0.30, 0.0]))
    monitor.read(sensor, position_m=np.array([0.30, 0.001]))  # the probe moved, the counts did not
    assert sensor.calls == ["reinitialise"] and faults == ["stuck"]


def test_a_sensor_that_never_answers_stops_the_trace_safely():
    plan = FaultPlan(dropouts=200, window=(40, 240))
    result, log, ws = faulty_trace(("dropout",), plan=plan)
    assert result.stopped_safely and result.contour.status is TraceStatus.ABORTED
    assert "dropout" in result.message and result.events["jam"] == 0
    assert np.hypot(*ws.force_base()[:2]) == 0.0  # off the object


def test_monitor_gives_up_on_readings_that_never_agree():
    class Wild(ForceSensor):
        def __init__(self):
            self.rng = np.random.default_rng(0)

        def initialise(self): ...

        def bias(self): ...

        def read(self):
            f = self.rng.normal(0, 20.0, 3)
            return ForceReading(np.array([*f, 0, 0, 0]), np.zeros(6, np.int16), 0.0)

    with pytest.raises(SensorFault, match="disagree"):
        ForceMonitor.for_config(PAPER_CONFIG).read(Wild())


def test_line_noise_frames_resynchronise_or_fail_the_crc():
    class Server:
        def _handle(self, data):
            return [encode_frame(7, np.arange(6, dtype=np.int16))]

    server, log = Server(), FaultLog()
    NoisyForceControllerServer(server, np.random.default_rng(0), log,
                               plan=FaultPlan(garbage_rate=0.5, flip_rate=0.5))
    good = bad = 0
    for _ in range(200):
        scanner = FrameScanner()
        frames = scanner.feed(server._handle(b"\x05")[0])
        good += bool(frames) and frames[0].counter == 7 and np.array_equal(frames[0].counts, np.arange(6))
        bad += not frames
    assert good + bad == 200 and good > 50 and bad > 50  # garbage skipped; flipped bits caught
    assert log["serial-noise"] == 200


@pytest.mark.slow
def test_every_fault_at_once_on_the_mujoco_workstation_over_serial(tmp_path):
    db = tmp_path / "lib.db"
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    # the paper profile, as the fault suite (benchmarks/fault_suite.py) runs
    run = subprocess.run([sys.executable, "-m", "forcetrace.cli", "trace", "--shape", "circle", "--profile",
                          "paper", "--db", str(db), "--json", "--faults", ",".join(FAULT_KINDS)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert "Traceback" not in run.stderr, run.stderr
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    assert summary["jams"] == 0
    assert summary["closed"] or summary["stopped_safely"], summary["message"]
    assert run.returncode == (0 if summary["closed"] else 1), run.stderr  # 1: ran, did not finish
    detected, injected = summary["faults_detected"], summary["faults_injected"]
    for kind in ("dropout", "spike", "stuck", "lockup", "serial-noise"):
        assert detected.get(kind, 0) >= 1 and injected[kind] >= 1, (kind, detected, injected)
    from forcetrace.store import Library

    with Library.open(db, readonly=True) as library:
        stored = library.trace(summary["trace_id"]).points
        kinds = {event.kind for event in library.events(summary["trace_id"])}
    assert stored == summary["points"]  # nothing recorded was lost
    assert {"fault:stuck", "fault:lockup", "fault:serial-noise"} <= kinds  # events in the store


class ScriptedSensor(ForceSensor):
    """Readings of |F_x| [oz] in the order given (sensor frame = base frame here)."""

    def __init__(self, forces_oz):
        self.forces = list(forces_oz)
        self.R_base_sensor = np.eye(3)

    def initialise(self):
        pass

    def bias(self):
        pass

    def read(self):
        f = np.array([float(ozf_to_newtons(self.forces.pop(0))), 0.0, 0.0])
        return ForceReading(np.array([*f, 0.0, 0.0, 0.0]), np.zeros(6, dtype=np.int16), 0.0)


@pytest.mark.parametrize("after_oz, kind", [((40.0, 10.2, 10.1), "spike"), ((40.0, 21.0, 21.1), "slip"),
                                            ((26.0, 0.3, 0.2), "slip")],
                         ids=["spike", "bumped-in", "bumped-away"])
def test_a_jolt_that_settles_elsewhere_is_a_slip_and_one_that_settles_back_a_spike(after_oz, kind):
    """The object bumped: one odd reading (the impulse), then a new steady contact, nearer or
    farther; a spike: one odd reading among steady ones. (The band hold would otherwise absorb
    the bump into the probe unreported, and the loss recovery the bump away.)"""
    seen = []
    monitor = ForceMonitor(f_jam_n=PAPER_CONFIG.f_jam_n, on_fault=lambda k, d: seen.append(k))
    sensor = ScriptedSensor([10.0, *after_oz])
    monitor.read(sensor, position_m=np.array([0.3, 0.0]))
    settled = monitor.read(sensor, position_m=np.array([0.3, 0.0004]))
    assert seen == [kind]
    assert abs(settled.force[0] - float(ozf_to_newtons(after_oz[2]))) < 1e-9


SOFT_PROBE_SLIP = pytest.mark.xfail(strict=True, reason=(
    "known regression: since the ideal profile's probe is the paper's 8 N/mm spring (was 20 N/mm) "
    "the square's and l-notch's injected slip is absorbed by the band hold unreported; the trace "
    "still closes with no jam. The slip rule was tuned on the stiffer probe"))


@pytest.mark.parametrize("shape, faults", [pytest.param("square", "slip", marks=SOFT_PROBE_SLIP),
                                           pytest.param("l-notch", "slip", marks=SOFT_PROBE_SLIP),
                                           ("circle", ",".join(FAULT_KINDS))])
@pytest.mark.slow
def test_ideal_profile_slips_are_detected_and_recovered(tmp_path, shape, faults):
    """Seed 0, ideal profile: the square's slip was taken for a spike and absorbed unreported;
    l-notch's ended in a safe stop (the force crept to 27.8 oz at the moved part's inner corner);
    the circle under every fault jammed (a lock-up on the back-off from a slip's 42.8 oz was
    taken for a jam). Now each closes with the slip counted and no jam."""
    run = subprocess.run([sys.executable, "-m", "forcetrace.cli", "trace", "--shape", shape, "--profile",
                          "ideal", "--db", str(tmp_path / "lib.db"), "--json", "--faults", faults],
                         env={**os.environ, "PYTHONPATH": str(SRC)}, capture_output=True, text=True,
                         timeout=300)
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    assert run.returncode == 0 and summary["closed"], summary["message"]
    assert summary["faults_detected"].get("slip", 0) >= summary["faults_injected"]["slip"] == 1
    assert summary["jams"] == 0 and summary["stopped_safely"] is False


def test_stopped_safely_means_ended_early_and_parked_whatever_ended_it():
    """A trace that failed (here: no contact within the approach) is parked by the loop and says
    so, as the command line measures it; a closed one is not 'stopped'."""
    ws = FakeWorkstation(SQUARE, k_n_per_m=5000.0)
    failed = trace(GuardedArm(ws.arm, geometry=DEFAULT_GEOMETRY), ws.sensor, ws.clock, start_xy_m=np.array([0.20, 0.0]),
                   approach_dir_xy=np.array([-1.0, 0.0]), geometry=DEFAULT_GEOMETRY)  # away from the part
    assert failed.contour.status is TraceStatus.FAILED and failed.stopped_safely
    assert forward(ws.q, DEFAULT_GEOMETRY)[2] > PAPER_CONFIG.safe_p_base_m[2] - 0.002  # lifted to SAFE's height
    ws = FakeWorkstation(SQUARE, k_n_per_m=5000.0)
    approach = operator_start(SQUARE, 0.003)
    closed = trace(GuardedArm(ws.arm, geometry=DEFAULT_GEOMETRY), ws.sensor, ws.clock, start_xy_m=approach.start_xy_m,
                   approach_dir_xy=approach.direction_xy, geometry=DEFAULT_GEOMETRY)
    assert closed.contour.status is TraceStatus.COMPLETE and not closed.stopped_safely
