"""Never left loaded, never lied to (issue 14): the envelope sees the whole probe from all five
joints, every motion is watched for force, a jam is never a dead end, signals stop a trace
safely, and what is printed is strict JSON with the force a jam reached."""

from __future__ import annotations

import json
import os
import resource
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pexpect
import pytest

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, forward, inverse, tool_pose
from forcetrace.contour import Contour, ContourPoint
from forcetrace.errors import SafetyViolation, UsageError
from forcetrace.evaluation.metrics import probe_centre_path
from forcetrace.safety import Envelope, GuardedWorkstation, check_set_point
from forcetrace.safety.monitor import ForceMonitor
from forcetrace.shapes import load_shape
from forcetrace.sim import Workstation
from forcetrace.tracing.config import PAPER_CONFIG
from forcetrace.units import ozf_to_newtons

SRC = Path(__file__).resolve().parents[1] / "src"
ENV = {**os.environ, "PYTHONPATH": str(SRC)}
SAFE = PAPER_CONFIG.safe_p_base_m


def strict(line: str) -> dict:
    """A JSON line parsed strictly: NaN or Infinity fail the test."""
    return json.loads(line, parse_constant=lambda name: pytest.fail(f"{name} in {line}"))


def forcetrace(*args, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "forcetrace.cli", *map(str, args)], env=ENV,
                          capture_output=True, text=True, timeout=timeout)


# --- the whole probe from all five joints --------------------------------------------------------

def test_tool_pose_is_where_mujoco_puts_the_ball_with_any_wrist():
    rng = np.random.default_rng(4)
    with Workstation.from_profile("ideal", shape=load_shape("square")) as ws:  # true = nominal
        for q in rng.uniform([-1, 0.2, -2.0, -1.5, -3], [1, 1.2, -0.5, 1.5, 3], (20, 5)):
            ws.plant.set_motor_rad(q)
            assert np.allclose(tool_pose(q, DEFAULT_GEOMETRY).tip_m, ws.tip_true_base_m(), atol=1e-9)  # [m]


def test_a_wrist_turned_into_the_turret_is_refused_although_forward_looks_fine():
    q = inverse(np.array([0.13, 0.0, 0.02]), DEFAULT_GEOMETRY)
    q[3] -= np.pi / 2  # the tool now points back at the waist axis
    assert np.hypot(*forward(q, DEFAULT_GEOMETRY)[:2]) == pytest.approx(0.13)  # the shortcut would accept it
    assert np.hypot(*tool_pose(q, DEFAULT_GEOMETRY).tip_m[:2]) < 0.02
    with pytest.raises(SafetyViolation, match="turret|workspace radius"):
        check_set_point(Envelope(), q, None, geometry=DEFAULT_GEOMETRY)


def _square_contour(ws) -> Contour:
    """Joint angles on the probe-centre path round the placed square (a stored contour)."""
    path = probe_centre_path(load_shape("square").placed(ws.table_origin_m), ws.probe_radius_m)
    xy = [path.interpolate(d).coords[0] for d in np.arange(0.0, path.length, 0.002)]  # 2 mm apart
    contour = Contour()
    for i, (x, y) in enumerate(xy):
        p = np.array([x, y, PAPER_CONFIG.z_m])
        f = np.r_[ws.table_origin_m - p[:2], 0.0]
        contour.append(ContourPoint(inverse(p, DEFAULT_GEOMETRY), p, 3.0 * f / np.linalg.norm(f), 0.3 * i))
    return contour


def test_the_same_contour_with_theta4_turned_90_degrees_is_refused_before_the_arm_moves():
    from forcetrace.commands.retrace import replay_stored

    with Workstation.from_profile("ideal", shape=load_shape("square")) as sim:
        ws = GuardedWorkstation(sim)
        contour = _square_contour(sim)
        turned = Contour([ContourPoint(p.q_rad + [0, 0, 0, -np.pi / 2, 0], p.p_base_m, p.f_base_n,
                                       p.t_s) for p in contour.points])
        moves = sim.move_count
        with pytest.raises(SafetyViolation):
            replay_stored(ws, turned, safe_p_base_m=SAFE)
        assert sim.move_count == moves  # nothing was sent
        assert sim.sensor is not None and not _initialised(sim.sensor)


def _initialised(sensor) -> bool:
    try:
        sensor.read()
    except Exception:
        return False
    return True


def test_a_retrace_that_presses_into_the_part_stops_backed_off_and_lifted():
    """A stored contour 4 mm inside the part: the probe comes down on its top and jams or meets
    the force watch; either way the replay ends reset, lifted, and says so (exit 1 path)."""
    from forcetrace.channel import MotionChannel
    from forcetrace.commands.retrace import replay_stored

    with Workstation.from_profile("ideal", shape=load_shape("square")) as sim:
        ws = GuardedWorkstation(sim)
        inside = Contour()
        for p in _square_contour(sim).points:
            q = p.p_base_m.copy()
            towards = sim.table_origin_m - q[:2]
            q[:2] += 0.004 * towards / np.linalg.norm(towards)
            inside.append(ContourPoint(inverse(q, DEFAULT_GEOMETRY), q, p.f_base_n, p.t_s))
        summary = replay_stored(ws, inside, safe_p_base_m=SAFE)
        assert not summary["completed"] and summary["stopped_safely"], summary
        assert summary["max_force_oz"] > 20.0 and "lifted" in summary["message"]
        assert MotionChannel.of(ws).is_parked(lift_z_m=SAFE[2])


# --- the force watchdog -----------------------------------------------------------------------------

class _Reading:
    def __init__(self, f):
        self.force = np.asarray(f, dtype=float)
        self.counts = np.zeros(6)


class _Sensor:
    resyncs = missing_frames = 0

    def __init__(self, forces):
        self.forces = list(forces)

    def read(self):  # the listed forces, then the last one again (re-readings agree)
        return _Reading(self.forces.pop(0) if len(self.forces) > 1 else self.forces[0])


@pytest.mark.parametrize("step, trips", [((0.0, 0.0004), False), ((0.0004, 0.0), True)],
                         ids=["stepped-into-the-wall", "force-rose-sideways"])
def test_a_rise_the_probes_own_step_explains_is_contact_not_a_slip(step, trips):
    """28 oz along +y: a step towards +y (an inner corner's second wall) explains it; a step
    along x does not (the object moved): only that one trips the 27 oz watchdog."""
    monitor = ForceMonitor(f_jam_n=PAPER_CONFIG.f_jam_n, agree_n=100.0)
    f = float(ozf_to_newtons(28.0))
    sensor = _Sensor([(0.0, 3.0, 0.0), (0.0, f, 0.0)])
    monitor.read(sensor, position_m=np.zeros(2))
    reading = monitor.read(sensor, position_m=np.array(step))
    assert monitor.over_limit(reading.force) is trips
    hard = _Sensor([(0.0, 3.0, 0.0), (0.0, float(ozf_to_newtons(35.0)), 0.0)])
    monitor.forget()
    monitor.read(hard, position_m=np.zeros(2))
    assert monitor.over_limit(monitor.read(hard, position_m=np.array((0.0, 0.0004))).force)


# --- commands: stiff probe, signals, the shell ------------------------------------------------------

def test_a_stiff_probe_jam_exits_1_with_the_force_it_reached_and_stopped_safely(tmp_path):
    result = forcetrace("trace", "--shape", "square", "--probe", "stiff", "--start", "0.264,0",
                        "--toward", "1,0", "--json", "--db", tmp_path / "lib.db")
    assert result.returncode == 1, result.stderr
    line = strict(result.stdout.strip().splitlines()[-1])
    # the ideal arm with a rigid tip is so stiff that even a hard probe's 0.1 mm approach step
    # presses past the watchdog (or jams) at first touch: stopped, parked, no points
    assert line["status"] in ("failed", "aborted") and (line["jams"] >= 1 or "watchdog" in line["message"])
    assert line["max_force_oz"] > 20.0 and line["stopped_safely"] is True
    assert line["rms_error_mm"] is None  # no points: no figure, and no NaN


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_a_signal_after_25_points_stops_safely_keeps_every_point_and_exits_1(tmp_path, signame):
    db = tmp_path / "lib.db"
    process = subprocess.Popen([sys.executable, "-m", "forcetrace.cli", "trace", "--shape", "square",
                                "--json", "--progress", "--db", str(db)], env=ENV, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    lines = []
    for line in process.stdout:
        lines.append(line)
        if len(lines) == 25:
            process.send_signal(getattr(signal, signame))
            break
    lines += process.stdout.read().splitlines()
    process.wait(timeout=120)
    last = strict(lines[-1])
    progress = [strict(line)["progress"] for line in lines[:-1]]
    assert process.returncode == 1, process.stderr.read()
    assert last["status"] == "aborted" and last["stopped_safely"] is True
    assert last["interrupted_by"] == signame and last["points"] == len(progress) >= 25
    raw = sqlite3.connect(db)
    stored = raw.execute("SELECT x_m, y_m FROM points ORDER BY idx").fetchall()
    assert raw.execute("SELECT status FROM traces").fetchone()[0] == "aborted"
    assert np.allclose(stored, [p["p_base_m"][:2] for p in progress], rtol=0, atol=0)


def test_a_move_into_the_part_leaves_a_shell_in_which_here_works(tmp_path):
    child = pexpect.spawn(sys.executable, ["-m", "forcetrace.cli", "shell", "--db",
                                           str(tmp_path / "lib.db")], env={**ENV, "TERM": "xterm"},
                          encoding="utf-8", timeout=120, dimensions=(40, 250))
    child.expect_exact("forcetrace> ")
    child.sendline("MOVE 0.3 0 0.02")  # inside the default square
    child.expect(r"motion stopped .*(jammed|pressed on something).*lifted to .*z 90\.0 mm")
    child.expect_exact("forcetrace> ")
    child.sendline("HERE")
    child.expect(r"hand\s+x (\d\.\d+)\s+y (-?\d\.\d+)\s+z (\d\.\d+) m")
    assert float(child.match.group(3)) == pytest.approx(SAFE[2], abs=1e-3)
    child.expect_exact("forcetrace> ")
    child.sendline("FORCE")
    child.expect(r"oz\s+(-?\d+\.\d\d)\s+(-?\d+\.\d\d)\s+(-?\d+\.\d\d)")
    assert np.linalg.norm([float(v) for v in child.match.groups()]) < 2.5  # unloaded [oz]
    child.expect_exact("forcetrace> ")
    child.sendline("RESET")
    child.expect("arm reset: the controller was reset")
    child.expect_exact("forcetrace> ")
    child.sendline("q")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0 and "Traceback" not in child.before


def test_force_will_not_bias_with_the_probe_down(monkeypatch, capsys):
    from fakes import FakeWorkstation
    from forcetrace.shell import ShellContext, commands

    shape = load_shape("square")
    origin = np.array([0.30, 0.0])
    ws = FakeWorkstation(shape.placed(origin))
    ws.table_origin_m, ws.probe_radius_m, ws.nominal_geometry = origin, 0.003, DEFAULT_GEOMETRY
    ws.q = inverse(np.array([0.27, 0.0, 0.02]), DEFAULT_GEOMETRY)  # pressed against the square's side
    ctx = ShellContext(ws=ws, shape=shape, profile="fake", seed=0, db=":memory:")
    answers = iter(["y", "n"])
    monkeypatch.setattr("builtins.input", lambda prompt="": next(answers))
    commands.force(ctx, "")
    assert "bias it with the probe lifted" in capsys.readouterr().out
    assert not _initialised(ws.sensor)


# --- inputs that cannot inject or explode -----------------------------------------------------------

EVIL = ('x"><option><flag contact="disable"/></option><include file="/etc/passwd"/>'
        '<geom name="&amp;')


def test_a_shape_name_with_xml_in_it_is_just_a_name(tmp_path):
    import mujoco

    from forcetrace.shapes import shape_from_outline

    import xml.etree.ElementTree as ET

    shape = shape_from_outline(EVIL, load_shape("square").outline)
    with Workstation.from_profile("ideal", shape=load_shape("square")) as plain:
        geoms = plain.model.ngeom
    with Workstation.from_profile("ideal", shape=shape) as ws:
        assert ws.model.opt.disableflags == 0  # contact still on
        assert ws.model.ngeom == geoms  # nothing added
        root = ET.fromstring(ws.mjcf())
        assert root.get("model") == f"forcetrace-ideal-{EVIL}" and root.find("include") is None
    path = tmp_path / "evil.json"
    path.write_text(json.dumps({"name": EVIL, "outline": load_shape("square").to_json_dict()["outline"]}))
    out = tmp_path / "m.xml"
    result = forcetrace("model", "--shape", path, "--mjcf", out)
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.opt.disableflags == 0
    assert model.names.split(b"\0")[0].decode() == f"forcetrace-ideal-{EVIL}"  # the name, as typed


def test_the_svg_bomb_is_refused_before_it_is_flattened(tmp_path):
    """4 kB of cubic curves with 1e6 control points: refused on the vertex budget, never built
    (timing: benchmarks/input_limits.py)."""
    curve = "C 1000000 1000000 -1000000 1000000 0 0 "
    d = "M 0 0 " + curve * ((4000 - 100) // len(curve)) + "Z"
    path = tmp_path / "bomb.svg"
    path.write_text(f'<svg xmlns="http://www.w3.org/2000/svg"><path d="{d}"/></svg>')
    assert path.stat().st_size < 4096
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    result = forcetrace("trace", "--shape", path, "--db", tmp_path / "lib.db")
    peak_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    assert result.returncode == 2 and "segments" in result.stderr, result.stderr
    assert max(peak_kb, before) < 600 * 1024  # [kB]: well under 600 MB


def test_a_part_lower_than_the_tracing_height_is_refused(tmp_path):
    from forcetrace.tracing.runner import check_tall_enough

    with pytest.raises(UsageError, match="pass over it"):
        check_tall_enough(0.01, 0.003)
    check_tall_enough(0.04, 0.003)
    path = tmp_path / "flat.json"
    path.write_text(json.dumps({"name": "flat", "height_m": 0.01,
                                "outline": load_shape("square").to_json_dict()["outline"]}))
    result = forcetrace("trace", "--shape", path, "--db", tmp_path / "lib.db")
    assert result.returncode == 2 and "pass over it" in result.stderr
