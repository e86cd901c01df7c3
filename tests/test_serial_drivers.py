"""SerialArm and SerialForceSensor against the device servers over real pseudo-terminals.

The servers front tiny fake devices (or tests/fakes.py's reference workstation), so these run
without MuJoCo. Tolerances: joint angles within one controller unit (0.01 deg); forces within
one count (0.01 ozf = 2.8 mN); lock-up detection within the move timeout plus 0.5 s.
"""

import contextlib
import os
import select
import threading
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import LinearRing, Point, box

from fakes import FakeWorkstation
from forcetrace.arm.kinematics import DEFAULT_GEOMETRY
from forcetrace.contour import TraceStatus
from forcetrace.errors import ControllerLocked, ProtocolError, SensorNotInitialised, SerialTimeout, Unreachable
from forcetrace.hardware.interfaces import Arm, Clock, ForceReading, ForceSensor
from forcetrace.hardware.protocol import FRAME_REQUEST, NEWTONS_PER_COUNT, encode_frame
from forcetrace.hardware.serial_arm import SerialArm
from forcetrace.hardware.serial_sensor import SerialForceSensor
from forcetrace.sim.emulator import ArmControllerServer, ForceControllerServer, PseudoTerminal
from forcetrace.tracing.paper import trace

ONE_UNIT_RAD = 1.0 / DEFAULT_GEOMETRY.units_per_rad[0]
Q_READY = np.array([0.1, 0.6, -1.2, 0.6, -0.1])


class TinyClock(Clock):
    def __init__(self):
        self.t_s = 0.0

    def now(self):
        return self.t_s


class TinyArm(Arm):
    """Jams (and locks) on any set point with theta2 above `jam_above_rad`."""

    def __init__(self, clock, *, jam_above_rad=1.5, move_s=0.0):
        self.clock, self.jam_above_rad, self.move_s = clock, jam_above_rad, move_s
        self.q, self.locked, self.moves, self.resets = np.zeros(5), False, 0, 0

    def move(self, q):
        if self.locked:
            raise ControllerLocked("locked")
        time.sleep(self.move_s)
        self.moves += 1
        self.clock.t_s += 0.25
        self.q = np.asarray(q, dtype=float).copy()
        if q[1] > self.jam_above_rad:
            self.locked = True
            raise ControllerLocked("jammed")

    def joints(self):
        if self.locked:
            raise ControllerLocked("locked")
        return self.q.copy()

    def reset(self):
        self.locked, self.resets = False, self.resets + 1


class TinySensor(ForceSensor):
    """A constant load: the table's weight plus `contact_n`."""

    WEIGHT = np.array([0.0, 0.0, 9.81, 0.05, -0.02, 0.0])

    def __init__(self, clock):
        self.clock, self.ready, self.reads, self.bias_calls = clock, False, 0, 0
        self.contact = np.zeros(6)
        self._bias = np.zeros(6)

    def initialise(self):
        self.ready, self._bias = True, np.zeros(6)

    def bias(self):
        if not self.ready:
            raise SensorNotInitialised("initialise first")
        self.bias_calls += 1
        self._bias = self.WEIGHT.copy()

    def read(self):
        if not self.ready:
            raise SensorNotInitialised("initialise first")
        self.reads += 1
        self.clock.t_s += 0.002
        wrench = self.WEIGHT + self.contact - self._bias
        return ForceReading(wrench, np.zeros(6, np.int16), self.clock.t_s)


@contextlib.contextmanager
def served(server, **driver_options):
    """A server on a pty master and a driver (SerialArm or SerialForceSensor) on its slave."""
    driver_class = SerialArm if isinstance(server, ArmControllerServer) else SerialForceSensor
    if driver_class is SerialArm:
        driver_options = {"geometry": DEFAULT_GEOMETRY, **driver_options}
    with PseudoTerminal() as pty, server.serving(pty.master_fd):
        with driver_class.from_url(pty.port, **driver_options) as driver:
            yield driver


@pytest.fixture
def tiny():
    clock = TinyClock()
    return clock, TinyArm(clock), TinySensor(clock)


def test_moves_and_joint_readings_round_trip_within_one_controller_unit(tiny):
    clock, arm, _ = tiny
    arm.jam_above_rad = np.inf
    rng = np.random.default_rng(8)
    lower, upper = np.array(DEFAULT_GEOMETRY.lower_rad), np.array(DEFAULT_GEOMETRY.upper_rad)
    with served(ArmControllerServer(arm, geometry=DEFAULT_GEOMETRY), timeout_s=1.0, move_timeout_s=2.0) as serial_arm:
        for q in rng.uniform(lower, upper, size=(40, 5)):
            serial_arm.move(q)
            assert np.all(np.abs(arm.q - q) <= ONE_UNIT_RAD / 2 + 1e-12)
            assert np.all(np.abs(serial_arm.joints() - q) <= ONE_UNIT_RAD)
        assert arm.moves == 40


def test_a_silent_locked_controller_is_detected_within_the_timeout_and_reset_clears_it(tiny):
    _, arm, _ = tiny
    with served(ArmControllerServer(arm, geometry=DEFAULT_GEOMETRY), move_timeout_s=0.4, timeout_s=0.3) as serial_arm:
        serial_arm.move(Q_READY)
        start = time.monotonic()
        with pytest.raises(ControllerLocked, match="did not answer MJ within 0.4 s"):
            serial_arm.move(Q_READY + [0, 1.0, -1.0, 0, 0])
        assert 0.4 <= time.monotonic() - start < 0.9
        start = time.monotonic()
        with pytest.raises(ControllerLocked):
            serial_arm.joints()  # known locked: raised at once, nothing sent
        assert time.monotonic() - start < 0.1
        assert serial_arm.status() == "LOCKED"
        serial_arm.reset()
        assert arm.resets == 1 and serial_arm.status() == "READY"
        serial_arm.move(Q_READY)
        assert np.allclose(serial_arm.joints(), Q_READY, atol=ONE_UNIT_RAD)


def test_a_controller_that_reports_its_lock_is_detected_at_once(tiny):
    _, arm, _ = tiny
    with served(ArmControllerServer(arm, lock_mode="report", geometry=DEFAULT_GEOMETRY), move_timeout_s=5.0) as serial_arm:
        start = time.monotonic()
        with pytest.raises(ControllerLocked, match="reports"):
            serial_arm.move(Q_READY + [0, 1.0, -1.0, 0, 0])
        assert time.monotonic() - start < 1.0
        assert serial_arm.status() == "LOCKED"
        serial_arm.reset()
        assert serial_arm.status() == "READY"


def test_set_points_outside_the_travel_limits_are_refused_and_the_arm_stays(tiny):
    _, arm, _ = tiny
    with served(ArmControllerServer(arm, geometry=DEFAULT_GEOMETRY), move_timeout_s=2.0) as serial_arm:
        with pytest.raises(Unreachable, match="joint 3"):
            serial_arm.move(np.array([0.0, 0.5, 0.2, 0.0, 0.0]))  # elbow above its 0 deg limit
        with pytest.raises(Unreachable, match="range"):
            serial_arm.move(np.array([0.0, 0.5, -1.0, 0.0, 6.0]))  # 344 deg: beyond int16 units
        assert arm.moves == 0 and serial_arm.status() == "READY"


def test_workstation_time_comes_over_the_line(tiny):
    clock, arm, sensor = tiny
    with served(ArmControllerServer(arm, clock=clock, geometry=DEFAULT_GEOMETRY)) as serial_arm:
        serial_arm.move(Q_READY)
        assert serial_arm.clock().now() == pytest.approx(0.25, abs=1e-6)
    with served(ArmControllerServer(arm, geometry=DEFAULT_GEOMETRY)) as serial_arm:
        with pytest.raises(ProtocolError, match="E 1"):
            serial_arm.workstation_time()


def test_a_driver_opens_nothing_until_asked_and_a_loopback_is_not_a_controller():
    serial_arm = SerialArm.from_url("loop://", timeout_s=0.2, geometry=DEFAULT_GEOMETRY)
    assert not serial_arm._port.is_open
    with pytest.raises(ProtocolError, match="not open"):
        serial_arm.joints()
    with serial_arm:
        with pytest.raises(ProtocolError, match="not a reply line"):
            serial_arm.joints()  # the loop-back echoes "RJ"
    assert not serial_arm._port.is_open


class ScriptedDevice:
    """A raw device on a pty master: answers each received byte/line with the next script item."""

    def __init__(self, master_fd, script):
        self.fd, self.script, self.requests = master_fd, list(script), 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(2)

    def _run(self):
        while not self._stop.is_set():
            if select.select([self.fd], [], [], 0.02)[0]:
                for _ in os.read(self.fd, 64).split(b"\n")[:1]:
                    self.requests += 1
                    if self.script:
                        os.write(self.fd, self.script.pop(0))


def scripted(script, driver_class, **options):
    """A driver over a pty whose far end plays `script`."""
    stack = contextlib.ExitStack()
    pty = stack.enter_context(PseudoTerminal())
    device = stack.enter_context(ScriptedDevice(pty.master_fd, script))
    if driver_class is SerialArm:
        options = {"geometry": DEFAULT_GEOMETRY, **options}
    driver = stack.enter_context(driver_class.from_url(pty.port, **options))
    return stack, driver, device


@pytest.mark.parametrize("reply, match", [(b"\x00\xff\x13junk\n", "not a reply line"),
                                          (b"J 1 2 3\n", "not a reply line"),
                                          (b"S " + b"X" * 100 + b"\n", "longer than 80"),
                                          (b"E 6 motor fault\n", "E 6 motor fault")])
def test_garbage_and_overlong_replies_raise_protocol_errors(reply, match):
    stack, serial_arm, _ = scripted([reply], SerialArm, timeout_s=0.3)
    with stack, pytest.raises(ProtocolError, match=match):
        serial_arm.joints()


def frame(counter, counts_n):
    return encode_frame(counter, np.rint(np.asarray(counts_n) / NEWTONS_PER_COUNT).astype(int))


F_CONTACT = np.array([1.0, -2.0, 0.5, 0, 0, 0])


def test_torn_frames_and_garbage_before_the_sync_are_dropped(caplog):
    good = frame(1, F_CONTACT)
    script = [b"OK\r\n", b"OK\r\n", b"\x13\x37" + frame(0, F_CONTACT * 0)[:7] + b"\xa5\x00" + good]
    stack, sensor, device = scripted(script, SerialForceSensor, timeout_s=0.3)
    with stack:
        sensor.initialise()
        reading = sensor.read()
    assert np.allclose(reading.wrench, F_CONTACT, atol=NEWTONS_PER_COUNT)
    assert device.requests == 3 and "dropped 11 bytes" in caplog.text


def test_a_corrupt_frame_is_requested_again():
    corrupt = bytearray(frame(0, F_CONTACT))
    corrupt[6] ^= 0x40
    script = [b"OK\r\n", b"OK\r\n", bytes(corrupt), frame(1, F_CONTACT)]
    stack, sensor, device = scripted(script, SerialForceSensor, timeout_s=0.2)
    with stack:
        sensor.initialise()
        assert np.allclose(sensor.read().wrench, F_CONTACT, atol=NEWTONS_PER_COUNT)
    assert device.requests == 4


def test_a_babbling_or_silent_sensor_gives_up_after_bounded_retries():
    script = [b"OK\r\n", b"OK\r\n"] + [bytes(range(7, 250))] * 3
    stack, sensor, device = scripted(script, SerialForceSensor, timeout_s=0.2, retries=2)
    with stack:
        sensor.initialise()
        start = time.monotonic()
        with pytest.raises(SerialTimeout, match="no valid frame in 3 requests"):
            sensor.read()
        assert time.monotonic() - start < 3 * 0.2 + 0.5
    assert device.requests == 5


def test_reading_before_initialise_raises_on_the_host_and_on_the_device(tiny):
    clock, _, sensor = tiny
    server = ForceControllerServer(sensor)
    with served(server, timeout_s=0.3) as serial_sensor:
        with pytest.raises(SensorNotInitialised, match="initialise"):
            serial_sensor.read()
        with pytest.raises(SensorNotInitialised):
            serial_sensor.bias()
        assert sensor.reads == 0
        serial_sensor.initialise()
        serial_sensor.read()
        server.initialised = False  # the force controller was power-cycled
        start = time.monotonic()
        with pytest.raises(SensorNotInitialised, match="not initialised"):
            serial_sensor.read()
        assert time.monotonic() - start < 0.3


@pytest.mark.parametrize("bias_mode", ["device", "host"])
def test_bias_removes_the_table_weight(tiny, bias_mode):
    clock, _, sensor = tiny
    with served(ForceControllerServer(sensor), bias_mode=bias_mode, bias_samples=4) as serial_sensor:
        serial_sensor.initialise()
        assert np.allclose(serial_sensor.read().wrench, TinySensor.WEIGHT, atol=NEWTONS_PER_COUNT)
        serial_sensor.bias()
        sensor.contact = F_CONTACT
        reading = serial_sensor.read()
    assert np.allclose(reading.wrench, F_CONTACT, atol=NEWTONS_PER_COUNT)
    assert np.allclose(reading.counts[:3] * NEWTONS_PER_COUNT, F_CONTACT[:3], atol=NEWTONS_PER_COUNT)
    assert sensor.bias_calls == (1 if bias_mode == "device" else 0)


@pytest.mark.parametrize("bias_mode", ["host", "device"])
def test_reinitialising_mid_trace_keeps_the_bias(tiny, bias_mode):
    """The fault monitor re-initialises a stuck sensor with the probe on the part (OP, FT
    again): the bias must not be lost, or the table's weight comes back into the readings
    (Fz 9.81 N more, and the table's torques): a host bias is kept, a device one (which FT
    clears) subtracted by the driver as the load read just before BI. A plain initialise
    forgets it."""
    clock, _, sensor = tiny
    with served(ForceControllerServer(sensor), bias_mode=bias_mode, bias_samples=4) as serial_sensor:
        serial_sensor.initialise()
        serial_sensor.bias()
        sensor.contact = F_CONTACT
        serial_sensor.reinitialise()
        kept = serial_sensor.read()
        serial_sensor.initialise()
        forgotten = serial_sensor.read()
    assert np.allclose(kept.wrench, F_CONTACT, atol=NEWTONS_PER_COUNT)
    assert np.allclose(forgotten.wrench, TinySensor.WEIGHT + F_CONTACT, atol=NEWTONS_PER_COUNT)


def test_readings_carry_the_workstation_time_from_the_arm_line(tiny):
    clock, arm, sensor = tiny
    with PseudoTerminal() as arm_pty, PseudoTerminal() as sensor_pty, \
            ArmControllerServer(arm, clock=clock, geometry=DEFAULT_GEOMETRY).serving(arm_pty.master_fd), \
            ForceControllerServer(sensor).serving(sensor_pty.master_fd), \
            SerialArm.from_url(arm_pty.port, geometry=DEFAULT_GEOMETRY) as serial_arm, \
            SerialForceSensor.from_url(sensor_pty.port, clock=serial_arm.clock()) as serial_sensor:
        serial_sensor.initialise()
        serial_arm.move(Q_READY)
        assert serial_sensor.read().t_s == pytest.approx(clock.t_s, abs=1e-6)
        assert clock.t_s == pytest.approx(0.252, abs=1e-9)


SQUARE = box(0.275, -0.025, 0.325, 0.025)


def test_a_trace_over_the_serial_drivers_matches_the_in_process_trace():
    direct = FakeWorkstation(SQUARE)
    expected = trace(direct.arm, direct.sensor, direct.clock, start_xy_m=(0.264, 0.001), approach_dir_xy=(1, 0), geometry=DEFAULT_GEOMETRY)
    ws = FakeWorkstation(SQUARE)
    lock = threading.Lock()
    with PseudoTerminal() as arm_pty, PseudoTerminal() as sensor_pty, \
            ArmControllerServer(ws.arm, clock=ws.clock, device_lock=lock, geometry=DEFAULT_GEOMETRY).serving(arm_pty.master_fd), \
            ForceControllerServer(ws.sensor, device_lock=lock).serving(sensor_pty.master_fd), \
            SerialArm.from_url(arm_pty.port, geometry=DEFAULT_GEOMETRY) as serial_arm, \
            SerialForceSensor.from_url(sensor_pty.port, clock=serial_arm.clock()) as serial_sensor:
        result = trace(serial_arm, serial_sensor, serial_arm.clock(), start_xy_m=(0.264, 0.001),
                       approach_dir_xy=(1, 0), geometry=DEFAULT_GEOMETRY)
    assert expected.contour.status is TraceStatus.COMPLETE
    assert result.contour.status is TraceStatus.COMPLETE, result.message
    ring = LinearRing(expected.contour.p_base_m[:, :2])
    distances = [ring.distance(Point(p)) for p in result.contour.p_base_m[:, :2]]
    assert np.sqrt(np.mean(np.square(distances))) < 1e-4  # rms within 0.1 mm
    assert abs(len(result.contour) - len(expected.contour)) <= 0.05 * len(expected.contour)
    assert result.sim_time_s == pytest.approx(expected.sim_time_s, rel=0.05)


def test_a_jam_over_the_serial_line_stops_the_trace_within_the_move_timeout():
    ws = FakeWorkstation(SQUARE, f_jam_max_n=1.5)  # jams as soon as it touches
    with PseudoTerminal() as arm_pty, PseudoTerminal() as sensor_pty, \
            ArmControllerServer(ws.arm, clock=ws.clock, geometry=DEFAULT_GEOMETRY).serving(arm_pty.master_fd), \
            ForceControllerServer(ws.sensor).serving(sensor_pty.master_fd), \
            SerialArm.from_url(arm_pty.port, move_timeout_s=0.5, geometry=DEFAULT_GEOMETRY) as serial_arm, \
            SerialForceSensor.from_url(sensor_pty.port, clock=serial_arm.clock()) as serial_sensor:
        start = time.monotonic()
        result = trace(serial_arm, serial_sensor, serial_arm.clock(), start_xy_m=(0.264, 0.001),
                       approach_dir_xy=(1, 0), geometry=DEFAULT_GEOMETRY)
        elapsed_s = time.monotonic() - start
        assert serial_arm.status() == "READY"  # the tracer reset the controller and backed off
        assert not ws.locked
    assert result.contour.status is TraceStatus.FAILED
    assert result.events["jam"] == 1 and "locked" in result.message
    assert elapsed_s < 0.5 + 1.0  # one move timeout, plus the trace's own fast moves


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=120))
def test_any_bytes_from_the_controller_end_in_a_reply_or_a_clear_error_within_the_timeout(reply):
    stack, serial_arm, _ = scripted([reply], SerialArm, timeout_s=0.1)
    with stack:
        start = time.monotonic()
        try:
            serial_arm.joints()
        except (ProtocolError, ControllerLocked, Unreachable):
            pass
        assert time.monotonic() - start < 0.1 + 0.3


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.binary(max_size=80), min_size=2, max_size=2))
def test_any_bytes_from_the_force_controller_end_in_a_frame_or_a_clear_error(replies):
    script = [b"OK\r\n", b"OK\r\n", *replies]
    stack, sensor, _ = scripted(script, SerialForceSensor, timeout_s=0.1, retries=1)
    with stack:
        sensor.initialise()
        start = time.monotonic()
        try:
            reading = sensor.read()
            assert reading.counts.shape == (6,)
        except (SerialTimeout, ProtocolError, SensorNotInitialised):
            pass
        assert time.monotonic() - start < 2 * 0.1 + 0.3
