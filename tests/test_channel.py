"""The motion channel: the only component that moves the arm and reads the force sensor.

A source scan (the AST of every module of src/forcetrace) enforces that nothing but
`forcetrace.channel` calls `Arm.move`, `Arm.reset` or `ForceSensor.read`: the drivers and the
simulator implement them (exempt), and a wrapper of the interfaces (`GuardedArm`, `EchoArm`,
`PeakLog`, the fault injectors) may pass its own `move`/`reset`/`read` on to the device it
wraps. Behaviour tests of the channel follow.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from fakes import FakeWorkstation
from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, forward
from forcetrace.channel import CONTACT_STEP_M, CONTACT_SUB_STEP_M, WATCH_STEP_M, MotionChannel
from forcetrace.errors import ControllerLocked, ForceLimit
from forcetrace.safety import GuardedWorkstation
from forcetrace.shapes import load_shape
from forcetrace.tracing.config import PAPER_CONFIG

SRC = Path(__file__).resolve().parents[1] / "src" / "forcetrace"

DEVICE_METHODS = {"move", "reset", "read"}
"""`Arm.move`, `Arm.reset`, `ForceSensor.read`."""

EXEMPT_PACKAGES = ("channel", "sim", "hardware")
"""The channel itself; the simulator and the drivers, which implement the interfaces."""

EXEMPT_MODULES = {"safety/monitor.py", "lab/checks_interfaces.py"}
"""The fault monitor: the reading component the channel composes (`read_monitored`); the lab's
interfaces exercise, which drives a student's own controller drivers against the emulator (a
driver under test, as hardware/ is)."""

NOT_DEVICES = {"tracer", "_tracer", "io", "os", "regulator", "channel", "link", "handle"}
"""Receivers whose move/reset/read are not the devices': the tracer protocol (its reads go
through the channel), `os.read`, a force regulator's state, the channel itself, an open file
(`handle.read`), the student API's tracer (`_tracer.read`)."""

DEVICE_BASES = {"Arm", "ForceSensor"}


def _on_super(node: ast.Attribute) -> bool:
    """`super().reset(...)` and the like: a class's own base method (e.g. gymnasium.Env.reset),
    never a device."""
    value = node.value
    return isinstance(value, ast.Call) and isinstance(value.func, ast.Name) and value.func.id == "super"


def _receiver(node: ast.Attribute) -> str:
    value = node.value
    while isinstance(value, ast.Attribute):
        return value.attr
    return value.id if isinstance(value, ast.Name) else type(value).__name__


def device_calls_outside_the_channel() -> list[str]:
    """`file:line receiver.method` of every move/reset/read call that is not allowed."""
    found = []
    for path in sorted(SRC.rglob("*.py")):
        relative = path.relative_to(SRC).as_posix()
        if relative.split("/")[0] in EXEMPT_PACKAGES or relative in EXEMPT_MODULES:
            continue
        tree = ast.parse(path.read_text(), filename=str(path))
        found += _DeviceCalls(relative).visit_all(tree)
    return found


class _DeviceCalls(ast.NodeVisitor):
    """Collects the disallowed calls of one module (see `device_calls_outside_the_channel`)."""

    def __init__(self, relative: str) -> None:
        self.relative = relative
        self.classes: list[ast.ClassDef] = []
        self.functions: list[str] = []
        self.found: list[str] = []

    def visit_all(self, tree: ast.AST) -> list[str]:
        self.visit(tree)
        return self.found

    def visit_ClassDef(self, node: ast.ClassDef) -> None:
        self.classes.append(node)
        self.generic_visit(node)
        self.classes.pop()

    def visit_FunctionDef(self, node: ast.FunctionDef) -> None:
        self.functions.append(node.name)
        self.generic_visit(node)
        self.functions.pop()

    def visit_Call(self, node: ast.Call) -> None:
        func = node.func
        if isinstance(func, ast.Attribute) and func.attr in DEVICE_METHODS and not _on_super(func):
            receiver = _receiver(func)
            if receiver not in NOT_DEVICES and not self._delegating(func.attr):
                self.found.append(f"{self.relative}:{node.lineno} {receiver}.{func.attr}")
        self.generic_visit(node)

    def _delegating(self, method: str) -> bool:
        """Inside a wrapper's own `method` (a class deriving from Arm or ForceSensor)."""
        if not self.classes or not self.functions or self.functions[-1] != method:
            return False
        bases = {b.id if isinstance(b, ast.Name) else getattr(b, "attr", "") for b in self.classes[-1].bases}
        return bool(bases & DEVICE_BASES)


def test_only_the_channel_moves_the_arm_and_reads_the_sensor():
    assert device_calls_outside_the_channel() == []


def test_the_scan_finds_a_direct_move(tmp_path):
    """The scan is not blind: a module that moves the arm itself is reported."""
    source = ("class Search:\n    def step(self, q):\n        self.arm.move(q)\n"
              "        self.sensor.read()\n        ws.arm.reset()\n")
    found = _DeviceCalls("x.py").visit_all(ast.parse(source + "        super().reset()\n"))
    assert found == ["x.py:3 arm.move", "x.py:4 sensor.read", "x.py:5 arm.reset"]


def test_a_wrapper_may_pass_its_own_move_on_but_not_another_method():
    source = ("class Wrapped(Arm):\n    def move(self, q):\n        self.inner.move(q)\n"
              "    def joints(self):\n        self.inner.move(0)\n")
    assert _DeviceCalls("x.py").visit_all(ast.parse(source)) == ["x.py:5 inner.move"]


# --- watched motion ------------------------------------------------------------------------


def _channel(ws) -> MotionChannel:
    guarded = GuardedWorkstation(ws)
    return MotionChannel(guarded.arm, guarded.sensor, geometry=guarded.nominal_geometry)


def _ready(ws) -> MotionChannel:
    channel = _channel(ws)
    ws.sensor.initialise()
    ws.sensor.bias()
    return channel


SQUARE_AT = (0.30, 0.0)


def test_go_over_rises_crosses_and_comes_down_beside_the_part():
    """From the power-on pose to a point beside the part: every set point of the path is at
    the safe height until straight above the target (fake workstation: a jam would raise)."""
    ws = FakeWorkstation(load_shape("square").placed(SQUARE_AT))
    channel = _ready(ws)
    target = np.array([0.30 - 0.025 - 0.006, 0.008, 0.02])
    sent = []
    send = channel.send
    channel.send = lambda q: (sent.append(forward(q, channel.geometry)), send(q))[1]  # type: ignore[method-assign]
    assert channel.go_over(target, safe_z_m=0.09)
    path = np.array(sent)
    low = path[:, 2] < 0.09 - 1e-6
    assert np.allclose(path[low, :2], target[:2], atol=1e-9)  # below the safe height: only above the target
    assert np.allclose(path[-1], target, atol=1e-9)
    steps = np.linalg.norm(np.diff(path[low], axis=0), axis=1)
    assert steps.max() <= WATCH_STEP_M + 1e-9


def test_a_watched_motion_into_the_part_stops_within_a_short_step():
    """Sideways into the part's wall at tracing height: the free-motion watch (3-D, 5 oz)
    stops it within one short step, before the drives saturate; then it is parked."""
    ws = FakeWorkstation(load_shape("square").placed(SQUARE_AT))
    channel = _ready(ws)
    assert channel.go_over(np.array([0.26, 0.0, 0.02]), safe_z_m=0.09)
    with pytest.raises(ForceLimit):
        channel.line_to(np.array([0.29, 0.0, 0.02]), safe_z_m=0.09)
    assert np.linalg.norm(ws.force_base()) < ws.f_jam_max_n and not ws.locked
    report = channel.stop_safely(lift_z_m=0.09)
    assert report.parked, report.text


def test_a_long_move_in_contact_is_sent_in_bounded_sub_steps():
    channel = _channel(FakeWorkstation(load_shape("square").placed(SQUARE_AT)))
    steps = list(channel.bounded(np.zeros(3), np.array([0.035, 0.0, 0.0])))
    assert len(steps) == int(np.ceil(0.035 / CONTACT_SUB_STEP_M))
    assert np.allclose(steps[-1], [0.035, 0.0, 0.0])
    assert max(np.linalg.norm(np.diff(np.vstack([np.zeros(3), steps]), axis=0), axis=1)) <= CONTACT_SUB_STEP_M + 1e-12
    assert len(list(channel.bounded(np.zeros(3), np.array([CONTACT_STEP_M, 0, 0])))) == 1
    assert [list(p) for p in channel.bounded(np.zeros(3), np.array([0.001, 0, 0]))] == [[0.001, 0, 0]]


def test_a_lock_up_pressing_down_is_a_jam_on_the_full_force():
    """|F_xy| near zero but |F_z| large after the reset: the jam rule looks at all three axes."""

    class Pressed:
        R_base_sensor = np.eye(3)

        def read(self):
            from forcetrace.hardware.interfaces import ForceReading

            return ForceReading(np.array([0.1, 0.0, 7.6, 0, 0, 0]), np.zeros(6, dtype=np.int16), 0.0)

    class Locked:
        resets = 0

        def reset(self):
            self.resets += 1

    channel = MotionChannel(Locked(), Pressed(), geometry=DEFAULT_GEOMETRY)  # type: ignore[arg-type]
    jam, f = channel.unlock(np.zeros(3), config=PAPER_CONFIG)
    assert jam and f is not None and abs(f[2]) > 7.0
    assert not channel.unlock(np.array([0.0, 0.0, 7.0]), config=PAPER_CONFIG)[0]  # it was pressing before


def test_a_controller_that_does_not_answer_is_said_to_be_waited_for(monkeypatch):
    import threading

    import forcetrace.channel.channel as module

    monkeypatch.setattr(module, "WAITING_AFTER_S", 0.05)
    said, release = [], threading.Event()

    class Slow:
        def move(self, q):
            release.wait(2.0)

    channel = MotionChannel(Slow(), None, geometry=DEFAULT_GEOMETRY,  # type: ignore[arg-type]
                            on_waiting=lambda text: (said.append(text), release.set()))
    channel.send(np.zeros(5))
    assert said and "waiting" in said[0]


def test_a_jam_during_a_watched_motion_raises_for_the_caller_to_stop_safely():
    ws = FakeWorkstation(load_shape("square").placed(SQUARE_AT))
    channel = MotionChannel(ws.arm, ws.sensor, geometry=ws.nominal_geometry)  # sensor not biased: no watch
    channel.go_over(np.array([0.30, 0.0, 0.06]), safe_z_m=0.09)
    with pytest.raises((ControllerLocked, ForceLimit)):
        channel.line_to(np.array([0.30, 0.0, 0.0]), safe_z_m=0.09)


# --- on the simulator ----------------------------------------------------------------------

import json  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

RAM = '''
from dataclasses import replace
import numpy as np
from forcetrace.tracing.paper import paper_algorithm

class Ram:
    """After the first contact, one 35 mm move straight into the part."""

    def step(self, tracer, f_base_n):
        unit = f_base_n[:2] / np.hypot(f_base_n[0], f_base_n[1])
        tracer.move_xy(tracer.p_xy + 0.035 * unit)
        return tracer.read()

def make_algorithm(setup):
    return replace(paper_algorithm(geometry=setup.geometry), stepper=Ram(), name="ram")
'''


def _trace_json(tmp_path, *args: str) -> tuple[int, dict]:
    env = {**os.environ, "PYTHONPATH": str(SRC.parent)}
    done = subprocess.run([sys.executable, "-m", "forcetrace.cli", "trace", "--json", "--db",
                           str(tmp_path / "lib.db"), *args], env=env, capture_output=True,
                          text=True, timeout=600)
    return done.returncode, json.loads(done.stdout.splitlines()[-1])


def test_a_start_over_the_parts_top_counts_each_press_as_a_jam_and_finds_the_edge(tmp_path):
    """`trace --start 0.29,0` over the square's top: each descent presses down (|F| mostly in z)
    and the controller locks up; that is a jam (not plain lock-ups with max_force_oz near zero),
    after which the start moves back against the approach until the probe comes down beside
    the part, and the trace closes."""
    code, summary = _trace_json(tmp_path, "--shape", "square", "--profile", "paper", "--start", "0.29,0")
    assert code == 0 and summary["closed"], summary
    assert summary["jams"] >= 1 and "lockup" not in summary["faults_detected"], summary
    assert summary["max_force_oz"] > 15.0  # the press on the top, |F| in 3-D


def test_a_plugin_that_rams_35_mm_into_the_part_is_sub_stepped_and_stopped(tmp_path):
    """A plug-in's one 35 mm move in contact goes in channel-bounded sub-steps, each watched:
    the force stays below the drives' saturation (40 oz), never the 66 oz of the whole move."""
    plugin = tmp_path / "ram.py"
    plugin.write_text(RAM)
    code, summary = _trace_json(tmp_path, "--shape", "square", "--profile", "paper",
                                "--algorithm", f"{plugin}:make_algorithm")
    assert code == 1 and summary["points"] >= 1
    assert summary["max_force_oz"] < 40.0, summary
    assert summary["stopped_safely"] is True


def test_a_trace_started_with_the_probe_beside_the_part_lifts_before_it_crosses():
    """The probe left touching the square's near face at tracing height (as another program
    may leave it on a serial workstation), then `trace --start 0.26,0`: the setup rises
    straight up before it goes to SAFE, so nothing jams and the trace closes."""
    from forcetrace.sim.mujoco_workstation import Workstation
    from forcetrace.tracing.approach import approach_from
    from forcetrace.tracing.runner import run_trace

    with Workstation.from_profile("paper", shape=load_shape("square")) as ws:
        MotionChannel.of(ws).go_over(np.array([0.2722, 0.0, 0.02]), safe_z_m=0.09)
        sent = []
        guarded = GuardedWorkstation(ws)
        move = guarded.arm.move
        guarded.arm.move = lambda q: (sent.append(forward(q, ws.nominal_geometry)), move(q))[1]  # type: ignore[method-assign]
        outcome = run_trace(guarded.arm, ws.sensor, ws.clock, probe_radius_m=ws.probe_radius_m,
                            approach=approach_from((0.26, 0.0), None, table_origin_m=ws.table_origin_m),
                            geometry=ws.nominal_geometry)
    first = np.array(sent[:20])
    rising = first[: np.argmax(first[:, 2] >= 0.09 - 1e-9) + 1]
    assert len(rising) > 1 and np.allclose(rising[:, :2], rising[0, :2], atol=1e-9)  # straight up first
    assert np.allclose(rising[0, :2], [0.2722, 0.0], atol=2e-4)  # from where the probe stood
    assert outcome.metrics["jams"] == 0 and outcome.metrics["closed"], outcome.metrics


@pytest.mark.parametrize("locks, sent, handed", [(0, True, 0), (2, True, 2), (3, False, 2)])
def test_lock_up_retries_hand_each_lock_up_over_and_return_the_last(locks, sent, handed):
    """Two retries: a set point that locks up 0 or 2 times is sent; one that locks up 3 times
    is not, and the last lock-up is returned (the caller stops safely), the others handed on."""

    class Sticky:
        def __init__(self):
            self.left, self.moves = locks, 0

        def move(self, q):
            if self.left:
                self.left -= 1
                raise ControllerLocked("locked")
            self.moves += 1

    arm, seen, polls = Sticky(), [], []
    channel = MotionChannel(arm, None, geometry=DEFAULT_GEOMETRY)  # type: ignore[arg-type]
    last = channel.send_retrying(np.zeros(5), retries=2, on_lockup=seen.append,
                                 before_retry=lambda: polls.append(1))
    assert (last is None) == sent and arm.moves == int(sent)
    assert len(seen) == handed and len(polls) == min(locks, 2)


def test_a_sensor_frozen_with_zero_torque_is_flagged_stuck_when_the_probe_moves_along_the_force():
    """Counts repeated exactly (a force of 40 counts in x, zero torque) while the probe moved
    0.4 mm along that force: stuck. The same along a flat wall (across the force) or all zeros
    (noise-free, out of contact) cannot be told from steady and pass."""
    from forcetrace.errors import SensorFault
    from forcetrace.hardware.interfaces import ForceReading
    from forcetrace.safety.monitor import ForceMonitor

    class Frozen:
        R_base_sensor = np.eye(3)
        resyncs = missing_frames = 0

        def __init__(self, counts):
            self.counts, self.reinitialised = np.array(counts, dtype=np.int16), 0

        def read(self):
            return ForceReading(self.counts * 0.01, self.counts.copy(), 0.0)

        def reinitialise(self):
            self.reinitialised += 1

    def readings(counts, path):
        faults: list[str] = []
        monitor = ForceMonitor.for_config(PAPER_CONFIG, on_fault=lambda kind, detail: faults.append(kind))
        sensor = Frozen(counts)
        for xy in path:
            monitor.read(sensor, position_m=np.array(xy))  # type: ignore[arg-type]
        return faults

    with pytest.raises(SensorFault, match="stuck"):
        readings([40, 0, 0, 0, 0, 0], [(0.27, 0.0), (0.2704, 0.0)])
    assert readings([40, 0, 0, 0, 0, 0], [(0.27, 0.0), (0.27, 0.0004), (0.27, 0.0008)]) == []
    assert readings([0] * 6, [(0.27, 0.0), (0.2704, 0.0), (0.2708, 0.0)]) == []


def test_joint_travel_is_watched_within_short_tip_steps_below_the_safe_height():
    """A joint move (CORRECT, ZERO) whose tip path dips below the safe height: the tip moves at
    most WATCH_STEP_M between two readings there, LINE_STEP_M above (5 degree joint steps
    alone sweep the tip tens of mm)."""
    from forcetrace.arm.kinematics import inverse
    from forcetrace.arm.paths import LINE_STEP_M

    ws = FakeWorkstation(load_shape("square").placed(SQUARE_AT))
    channel = _ready(ws)
    ws.q = inverse(np.array([0.22, 0.0, 0.09]), DEFAULT_GEOMETRY)
    tips = [forward(ws.q, DEFAULT_GEOMETRY)]
    send = channel.send
    channel.send = lambda q: (tips.append(forward(q, DEFAULT_GEOMETRY)), send(q))[1]  # type: ignore[method-assign]
    assert channel.travel(inverse(np.array([0.40, 0.10, 0.03]), DEFAULT_GEOMETRY), safe_z_m=0.09)
    tips_m = np.array(tips)
    steps = np.linalg.norm(np.diff(tips_m, axis=0), axis=1)
    low = np.minimum(tips_m[:-1, 2], tips_m[1:, 2]) < 0.09 - 1e-4
    assert low.any() and steps[low].max() <= WATCH_STEP_M + 1e-9
    assert steps.max() <= LINE_STEP_M + 1e-9
