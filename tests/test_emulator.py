"""The device servers byte by byte over pseudo-terminals, and `forcetrace emulate` as a process.

The servers run in threads behind a pty; the test writes raw bytes on the other side and checks
the documented replies (docs/protocol.md). Silence is checked with a 0.3 s wait.
"""

import json
import os
import select
import signal
import time

import numpy as np
import pytest
import serial

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY
from forcetrace.hardware import protocol as p
from forcetrace.hardware.interfaces import ForceReading, ForceSensor
from forcetrace.sim.emulator import ArmControllerServer, ForceControllerServer, PseudoTerminal
from processes import SRC, assert_like_the_in_process_trace, cli_json, running
from test_serial_drivers import TinyArm, TinyClock

READY_UNITS = DEFAULT_GEOMETRY.to_controller([0.1, 0.6, -1.2, 0.6, -0.1])
MJ_READY = b"MJ " + " ".join(map(str, READY_UNITS)).encode() + b"\n"


class StepArm(TinyArm):
    """TinyArm that also raises RuntimeError on theta1 < -1 rad (a broken drive)."""

    def __init__(self):
        super().__init__(TinyClock())

    def move(self, q):
        if q[0] < -1.0:
            raise RuntimeError("waist drive fault")
        super().move(q)


class LoadSensor(ForceSensor):
    def __init__(self):
        self.load, self.ready, self.bias_n = np.array([0.5, -0.25, 3.0, 0.0, 0.01, 0.0]), False, np.zeros(6)

    def initialise(self):
        self.ready = True

    def bias(self):
        self.bias_n = self.load.copy()

    def read(self):
        return ForceReading(self.load - self.bias_n, np.zeros(6, np.int16), 0.0)


def talk(fd, data, *, wait_s=0.3, until=None):
    """Write `data`, collect replies until `until` bytes (default: one whole line) arrived or
    `wait_s` of silence."""
    os.write(fd, data)
    received = b""
    while len(received) < until if until else not received.endswith(b"\n"):
        if not select.select([fd], [], [], wait_s)[0]:
            break
        received += os.read(fd, 4096)
    return received


def host_side(server):
    """Serve on a pty and yield the raw fd of its other side (the host's end, raw mode)."""
    with PseudoTerminal() as pty, server.serving(pty.master_fd):
        host = os.open(pty.port, os.O_RDWR | os.O_NOCTTY)
        try:
            yield host
        finally:
            os.close(host)


@pytest.fixture
def arm_line():
    arm = StepArm()
    server = ArmControllerServer(arm, clock=type("C", (), {"now": lambda self: 2.5})(), geometry=DEFAULT_GEOMETRY)
    for host in host_side(server):
        yield arm, host, server


def test_arm_server_answers_each_documented_command(arm_line):
    arm, host, _ = arm_line
    assert talk(host, MJ_READY) == b"OK\n"
    assert p.parse_reply(talk(host, b"RJ\r\n")).units == tuple(READY_UNITS)
    assert talk(host, b"ST\n") == b"S READY\n"
    assert talk(host, b"TM\n") == b"T 2.500000\n"
    assert talk(host, b"RS\n") == b"OK\n"


def test_arm_server_reassembles_lines_sent_byte_by_byte(arm_line):
    _, host, _ = arm_line
    for byte in MJ_READY[:-1]:
        os.write(host, bytes([byte]))
    assert talk(host, b"\n") == b"OK\n"


@pytest.mark.parametrize("line, code", [(b"HELLO\n", 1), (b"\xff\x00\x13\n", 1), (b"MJ 1 2\n", 2),
                                        (b"MJ 0 9000 -9000 0 99999\n", 3), (b"MJ 0 9000 0 0 30000\n", 3),
                                        (b"MJ " + b"1 " * 60 + b"\n", 4)])
def test_arm_server_rejects_bad_lines_with_their_code_and_keeps_serving(arm_line, line, code):
    _, host, _ = arm_line
    reply = p.parse_reply(talk(host, line))
    assert reply.kind == "E" and reply.code == code
    assert talk(host, b"ST\n") == b"S READY\n"


def test_a_locked_controller_is_silent_except_to_reset_and_clock(arm_line):
    arm, host, server = arm_line
    jam = DEFAULT_GEOMETRY.to_controller([0.0, 1.6, -1.7, 0.1, 0.0])
    assert talk(host, b"MJ " + " ".join(map(str, jam)).encode() + b"\n") == b""
    assert server.locked
    for line in (b"RJ\n", b"ST\n", MJ_READY, b"X" * 100 + b"\n"):
        assert talk(host, line) == b""
    assert talk(host, b"TM\n") == b"T 2.500000\n"
    assert talk(host, b"RS\n") == b"OK\n"
    assert talk(host, b"ST\n") == b"S READY\n"


def test_a_device_fault_is_reported_and_the_server_survives(arm_line):
    _, host, _ = arm_line
    fault = DEFAULT_GEOMETRY.to_controller([-1.2, 0.6, -1.2, 0.6, 1.2])
    reply = p.parse_reply(talk(host, b"MJ " + " ".join(map(str, fault)).encode() + b"\n"))
    assert reply.code == p.ErrorCode.DEVICE_FAULT and "waist drive fault" in reply.text
    assert talk(host, MJ_READY) == b"OK\n"


@pytest.fixture
def sensor_line():
    sensor = LoadSensor()
    server = ForceControllerServer(sensor)
    for host in host_side(server):
        yield sensor, host, server


def test_sensor_server_needs_op_then_ft_before_frames(sensor_line):
    _, host, _ = sensor_line
    assert p.parse_reply(talk(host, p.FRAME_REQUEST)).code == p.ErrorCode.NOT_INITIALISED
    assert p.parse_reply(talk(host, b"FT\r")).code == p.ErrorCode.NOT_INITIALISED
    assert p.parse_reply(talk(host, b"BI\r")).code == p.ErrorCode.NOT_INITIALISED
    assert talk(host, b"OP\r") == b"OK\r\n"
    assert talk(host, b"FT\r") == b"OK\r\n"
    assert len(talk(host, p.FRAME_REQUEST, until=p.FRAME_SIZE)) == p.FRAME_SIZE


def test_sensor_frames_count_up_carry_the_load_and_flag_bias_and_saturation(sensor_line):
    sensor, host, _ = sensor_line
    talk(host, b"OP\rFT\r", until=8)
    frames = [p.decode_frame(talk(host, p.FRAME_REQUEST, until=p.FRAME_SIZE)) for _ in range(3)]
    assert [f.counter for f in frames] == [0, 1, 2] and frames[0].status == 0
    assert np.allclose(p.counts_to_wrench(frames[0].counts), sensor.load, atol=p.NEWTONS_PER_COUNT)
    assert talk(host, b"BI\r") == b"OK\r\n"
    biased = p.decode_frame(talk(host, p.FRAME_REQUEST, until=p.FRAME_SIZE))
    assert biased.status == p.STATUS_BIASED and not biased.counts.any()
    sensor.load = np.array([200.0, 0, 0, 0, 0, 0])  # 719 ozf: beyond the int16 range
    saturated = p.decode_frame(talk(host, p.FRAME_REQUEST, until=p.FRAME_SIZE))
    assert saturated.status & p.STATUS_SATURATED and saturated.counts[0] == 32767


def test_requests_in_one_burst_get_one_frame_each(sensor_line):
    _, host, _ = sensor_line
    talk(host, b"OP\rFT\r", until=8)
    burst = talk(host, p.FRAME_REQUEST * 5, until=5 * p.FRAME_SIZE)
    assert [f.counter for f in p.FrameScanner().feed(burst)] == [0, 1, 2, 3, 4]


def test_a_server_serves_a_pyserial_port_and_stops_promptly():
    with PseudoTerminal() as pty:
        port = serial.serial_for_url(pty.port, timeout=0.1)
        server = ArmControllerServer(StepArm(), geometry=DEFAULT_GEOMETRY).start(port)
        try:
            assert talk(pty.master_fd, b"ST\n") == b"S READY\n"
        finally:
            start = time.monotonic()
            server.stop()
            port.close()
        assert time.monotonic() - start < 0.5


def test_emulate_prints_its_ports_serves_them_and_ends_cleanly_on_sigterm():
    from forcetrace.hardware.serial_arm import SerialArm
    from forcetrace.hardware.serial_sensor import SerialForceSensor

    env = {**os.environ, "PYTHONPATH": SRC}
    with running("emulate", "--shape", "square", "--profile", "ideal", "--seed", "3", "--json",
                 env=env) as process:
        ports = json.loads(process.stdout.readline())
        assert set(ports) == {"arm_port", "sensor_port"}
        with SerialArm.from_url(ports["arm_port"], timeout_s=5.0, geometry=DEFAULT_GEOMETRY) as arm, \
                SerialForceSensor.from_url(ports["sensor_port"], timeout_s=5.0, clock=arm.clock()) as sensor:
            assert arm.status() == "READY"
            q = arm.joints()
            arm.move(q)
            assert np.allclose(arm.joints(), q, atol=2.0 / DEFAULT_GEOMETRY.units_per_rad[0])
            sensor.initialise()
            sensor.bias()
            reading = sensor.read()
            assert np.all(np.abs(reading.force) < 0.5)  # biased, not touching: noise only
            assert reading.t_s >= 0.0
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=10) == 0, process.stderr.read()


@pytest.mark.slow
def test_a_trace_over_the_serial_line_gives_the_in_process_contour():
    """What `forcetrace emulate` serves (same servers, same lock), in threads of this process so
    both runs use one version of the simulator."""
    import threading

    from shapely.geometry import LinearRing, Point

    from forcetrace.contour import TraceStatus
    from forcetrace.hardware.serial_arm import SerialArm
    from forcetrace.hardware.serial_sensor import SerialForceSensor
    from fakes import operator_start
    from forcetrace.shapes import load_shape
    from forcetrace.sim import Workstation
    from forcetrace.tracing.runner import run_trace

    shape = load_shape("l-notch")
    with Workstation.from_profile("paper", shape=shape, seed=5) as ws:
        outline = shape.placed(ws.table_origin_m)
        approach = operator_start(outline, ws.probe_radius_m)
        options = dict(probe_radius_m=ws.probe_radius_m, approach=approach,
                       geometry=ws.nominal_geometry)
        direct = run_trace(ws.arm, ws.sensor, ws.clock, **options).result
    lock = threading.Lock()
    with Workstation.from_profile("paper", shape=shape, seed=5) as ws, \
            PseudoTerminal() as arm_pty, PseudoTerminal() as sensor_pty, \
            ArmControllerServer(ws.arm, ws.nominal_geometry, clock=ws.clock, device_lock=lock).serving(
                arm_pty.master_fd), \
            ForceControllerServer(ws.sensor, device_lock=lock).serving(sensor_pty.master_fd), \
            SerialArm.from_url(arm_pty.port, geometry=DEFAULT_GEOMETRY) as arm, \
            SerialForceSensor.from_url(sensor_pty.port, clock=arm.clock()) as sensor:
        served = run_trace(arm, sensor, arm.clock(), **options).result
    assert direct.contour.status is TraceStatus.COMPLETE and served.contour.status is TraceStatus.COMPLETE
    ring = LinearRing(direct.contour.p_base_m[:, :2])
    distances = [ring.distance(Point(p)) for p in served.contour.p_base_m[:, :2]]
    assert np.sqrt(np.mean(np.square(distances))) < 1e-4  # rms within 0.1 mm (the bound)
    assert served.sim_time_s == pytest.approx(direct.sim_time_s, rel=0.01)


def _calibrate_at_two_places(ports: dict, tmp_path) -> list[str]:
    """The arguments of `forcetrace calibrate` of the square at the centre and turned 45
    degrees, over the emulator's serial ports `ports` (its --json line), into a library in
    tmp_path."""
    return ["calibrate", "--shape", "square",
            "--place", "0,0,0", "--place", "0,0,45", "--profile", "paper",
            "--robot", f"serial:{ports['arm_port']}", "--sensor", f"serial:{ports['sensor_port']}",
            "--db", str(tmp_path / "s.db"), "--json", "--quiet"]


@pytest.mark.slow
def test_calibrating_at_several_places_on_hardware_asks_the_operator_to_move_the_reference(tmp_path):
    """Over serial the program cannot move the artefact: after the first place it asks on
    stderr; with nobody there (stdin closed) it stores nothing, says why, exit 1, parked."""
    import subprocess

    env = {**os.environ, "PYTHONPATH": SRC}
    with running("emulate", "--shape", "square", "--profile", "paper", "--seed", "4", "--json", env=env) as emulator:
        ports = json.loads(emulator.stdout.readline())
        with running(*_calibrate_at_two_places(ports, tmp_path), env=env, stdin=subprocess.DEVNULL) as process:
            out, err = process.communicate(timeout=300)
    assert process.returncode == 1, err
    assert "set the reference square at 0,0,45" in err and "press Enter" in err
    said = json.loads(out.strip().splitlines()[-1])
    assert said["calibration_id"] is None and said["parked"] is True
    assert said["message"] == "the reference was not set at 0,0,45"


@pytest.mark.slow
def test_an_interrupt_while_the_operator_is_asked_to_move_the_reference_stops_parked(tmp_path):
    """Ctrl-C while calibrate waits for the operator (stdin open, no Enter): it does not hang
    on the terminal; it ends aborted, parked, nothing stored, exit 1."""
    import subprocess

    env = {**os.environ, "PYTHONPATH": SRC}
    with running("emulate", "--shape", "square", "--profile", "paper", "--seed", "4", "--json", env=env) as emulator:
        ports = json.loads(emulator.stdout.readline())
        with running(*_calibrate_at_two_places(ports, tmp_path), env=env, stdin=subprocess.PIPE) as process:
            asked = ""
            while "press Enter" not in asked:
                line = process.stderr.readline()
                assert line, "calibrate ended before asking for the next place"
                asked += line
            process.send_signal(signal.SIGINT)
            out, _ = process.communicate(timeout=60)
    assert process.returncode == 1
    said = json.loads(out.strip().splitlines()[-1])
    assert said["status"] == "aborted" and said["parked"] is True and said["calibration_id"] is None


@pytest.mark.slow
def test_forcetrace_trace_against_forcetrace_emulate_matches_the_in_process_trace(tmp_path):
    """The issue's end-to-end check, as a user runs it: `forcetrace emulate` in one process,
    `forcetrace trace --robot serial:... --sensor serial:...` (then `retrace`) in another,
    against a plain `forcetrace trace` of the same shape, profile and seed."""
    env = {**os.environ, "PYTHONPATH": SRC}
    common = ["--profile", "paper", "--seed", "4"]
    with running("emulate", "--shape", "triangle", *common, "--json", env=env) as emulator:
        ports = json.loads(emulator.stdout.readline())
        serial_options = ["--robot", f"serial:{ports['arm_port']}", "--sensor", f"serial:{ports['sensor_port']}",
                          "--db", str(tmp_path / "s.db")]
        served = cli_json("trace", *common, *serial_options, env=env)  # no --shape: a real table's part
        assert served["truth"] is None and served["rms_error_mm"] is None  # nothing to measure against
        assert served["start"]["from"] == "search"
        # the same arm, straight after: the trace left the probe off the object, so it retraces
        replayed = cli_json("retrace", str(served["trace_id"]), *serial_options, env=env)
        assert replayed["completed"] and replayed["moves"] == served["points"]
        # paper: retrace took about half; the force watch (a read every 2nd point) costs ~0.05
        assert replayed["sim_time_s"] <= 0.65 * served["sim_time_s"]
        emulator.send_signal(signal.SIGTERM)
        assert emulator.wait(timeout=10) == 0
    assert_like_the_in_process_trace(served, tmp_path / "s.db", shape="triangle", common=common,
                                     tmp_path=tmp_path, env=env)
