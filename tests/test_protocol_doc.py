"""docs/protocol.md as a third party reads it: a client written from the document alone.

The client below imports no forcetrace driver or protocol code: it writes raw bytes on the
pseudo-terminal (os.read / os.write), takes its numbers (zero units, directions, 100 units per
degree, link lengths) and formulas from the document, and checks the documented replies. Only
the server side (the emulator's device servers over the simulated workstation) is forcetrace.
Tolerances: the probe within 0.3 mm of the asked point (one controller unit is about 0.08 mm at
the probe; the ideal profile's compliance adds a little).
"""

import math
import os
import re
import select
import threading
from pathlib import Path

import numpy as np
import pytest

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, forward, inverse
from forcetrace.shapes import load_shape
from forcetrace.sim import Workstation
from forcetrace.sim.emulator import ArmControllerServer, ForceControllerServer, PseudoTerminal

DOC = (Path(__file__).parents[1] / "docs" / "protocol.md").read_text()

# ---- the third party's client: numbers and formulas copied from docs/protocol.md, section 1
ZERO = (0, 9000, -9000, 0, 0)
DIRECTION = (1, -1, 1, -1, 1)
UNITS_PER_DEG = 100
L1, L2, L3, L4, L5 = 0.230, 0.220, 0.220, 0.000, 0.120


def doc_inverse_deg(x, y, z):
    t1 = math.atan2(y, x)
    r, h = math.hypot(x, y) - L4, z + L5 - L1
    c3 = (r * r + h * h - L2 * L2 - L3 * L3) / (2 * L2 * L3)
    t3 = -math.acos(c3)
    t2 = math.atan2(h, r) - math.atan2(L3 * math.sin(t3), L2 + L3 * math.cos(t3))
    return [math.degrees(t) for t in (t1, t2, t3, -(t2 + t3), -t1)]


def doc_forward(theta_deg):
    t1, t2, t3 = (math.radians(t) for t in theta_deg[:3])
    r = L2 * math.cos(t2) + L3 * math.cos(t2 + t3) + L4
    return r * math.cos(t1), r * math.sin(t1), L1 + L2 * math.sin(t2) + L3 * math.sin(t2 + t3) - L5


def to_units(theta_deg):
    return [round(z + d * UNITS_PER_DEG * t) for z, d, t in zip(ZERO, DIRECTION, theta_deg)]


def to_deg(units):
    return [(u - z) / (UNITS_PER_DEG * d) for z, d, u in zip(ZERO, DIRECTION, units)]


def ask(fd, line: bytes, *, wait_s=0.3, move=False):
    """Send one line, return the reply line(s) that come within `wait_s` of silence."""
    os.write(fd, line)
    received = b""
    while select.select([fd], [], [], 10.0 if move and not received else wait_s)[0]:
        received += os.read(fd, 4096)
        if move and received.endswith(b"\n"):
            break
    return received


def open_raw(port):
    return os.open(port, os.O_RDWR | os.O_NOCTTY)


# ---- fixtures: the emulator's servers over the simulated workstation


@pytest.fixture(scope="module")
def emulated():
    yield from _emulator()


@pytest.fixture
def fresh():
    yield from _emulator()


def _emulator():
    with Workstation.from_profile("ideal", shape=load_shape("square"), seed=0) as ws, \
            PseudoTerminal() as arm_pty, PseudoTerminal() as sensor_pty:
        lock = threading.Lock()
        with ArmControllerServer(ws.arm, ws.nominal_geometry, clock=ws.clock, device_lock=lock).serving(
                arm_pty.master_fd), ForceControllerServer(ws.sensor, device_lock=lock).serving(
                sensor_pty.master_fd):
            arm, sensor = open_raw(arm_pty.port), open_raw(sensor_pty.port)
            try:
                yield ws, arm, sensor
            finally:
                os.close(arm)
                os.close(sensor)


# ---- the document against the code


def test_the_documents_joint_table_and_link_lengths_are_the_geometrys():
    g = DEFAULT_GEOMETRY
    rows = re.findall(r"^\| (\d) [a-z ]+ \| (-?\d+) \| ([+-]1) \| (-?\d+) \.\. (-?\d+) \| (-?\d+) \.\. (-?\d+) \|$",
                      DOC, flags=re.M)
    assert len(rows) == 5
    for i, (joint, zero, direction, low, high, u_low, u_high) in enumerate(rows):
        assert int(zero) == g.zero_units[i] and int(direction) == g.direction[i]
        assert g.units_per_rad[i] == pytest.approx(UNITS_PER_DEG * 180 / math.pi)
        assert (float(low), float(high)) == pytest.approx(np.degrees([g.lower_rad[i], g.upper_rad[i]]))
        assert sorted([int(u_low), int(u_high)]) == sorted(g.to_controller(
            np.where(np.arange(5) == i, [[g.lower_rad[i]], [g.upper_rad[i]]], 0.0))[:, i].tolist())
    lengths = dict(re.findall(r"(l[1-5]) = (\d\.\d{3}) m", DOC))
    assert {k: float(v) for k, v in lengths.items()} == pytest.approx(
        {"l1": g.l1, "l2": g.l2, "l3": g.l3, "l4": g.l4, "l5": g.l5})


def test_the_worked_example_is_what_the_kinematics_give():
    block = DOC.split("<!-- worked-example -->")[1].split("```")[1]
    point = np.array([0.300, 0.050, 0.060])
    q = inverse(point, DEFAULT_GEOMETRY)
    mj = [int(u) for u in re.search(r"-> MJ ((?:-?\d+ ?){5})", block).group(1).split()]
    assert mj == DEFAULT_GEOMETRY.to_controller(q).tolist()
    angles = [float(a) for a in re.findall(r"= +(-?\d+\.\d{4}) deg", block)]
    assert angles == pytest.approx(np.degrees(q[[0, 2, 1, 3, 4]]), abs=1e-4)  # θ1, θ3, θ2, θ4, θ5
    back = [float(v) for v in re.search(r"\(x, y, z\) = \((.*)\) m", block).group(1).split(", ")]
    assert back == pytest.approx(forward(DEFAULT_GEOMETRY.from_controller(mj), DEFAULT_GEOMETRY), abs=1e-5)
    assert to_units(doc_inverse_deg(*point)) == mj  # the document's formulas, as the client has them


# ---- the client against the emulator


def test_the_start_up_pose_is_as_documented(emulated):
    ws, arm, _ = emulated
    assert ask(arm, b"MJ 0 9000 -9000 0 0\n", move=True) == b"OK\n"
    assert ask(arm, b"RJ\n") == b"J 0 9000 -9000 0 0\n"
    assert doc_forward(to_deg([0, 9000, -9000, 0, 0])) == pytest.approx((0.440, 0.0, 0.110))
    assert ws.tip_true_base_m() == pytest.approx([0.440, 0.0, 0.110], abs=3e-4)


@pytest.mark.parametrize("point", [(0.300, 0.050, 0.060), (0.250, -0.080, 0.040), (0.380, 0.020, 0.100)])
def test_a_client_from_the_document_moves_the_probe_to_a_cartesian_point(emulated, point):
    ws, arm, _ = emulated
    units = to_units(doc_inverse_deg(*point))
    assert ask(arm, ("MJ " + " ".join(map(str, units)) + "\n").encode(), move=True) == b"OK\n"
    reply = ask(arm, b"RJ\n")
    assert reply.startswith(b"J ") and reply.endswith(b"\n")
    read_back = [int(t) for t in reply.split()[1:]]
    assert np.abs(np.subtract(read_back, units)).max() <= 2
    assert doc_forward(to_deg(read_back)) == pytest.approx(point, abs=1e-4)
    assert ws.tip_true_base_m() == pytest.approx(point, abs=3e-4)  # where the simulated probe is


def test_the_documents_line_rules(emulated):
    _, arm, _ = emulated
    ask(arm, b"MJ 0 9000 -9000 0 0\n", move=True)
    start = b"J 0 9000 -9000 0 0\n"
    assert ask(arm, b"RJ\r") == start  # a lone CR ends a line
    assert ask(arm, b"RJ\r\n") == start  # CR LF: one line end, one reply
    assert ask(arm, b"\n") == b""  # empty line: no reply
    assert ask(arm, b"   \n") == b"E 1 not a command\n"
    assert ask(arm, b"  RJ   \n") == start  # spaces around and between tokens
    assert ask(arm, b"MJ  0  9000 -9000 0 0\n", move=True) == b"OK\n"
    assert ask(arm, b"rj\n") == b"E 1 unknown command rj\n"  # upper case only
    assert ask(arm, b"RJ\tx\n") == b"E 1 not a command\n"
    assert ask(arm, b"TM\n").startswith(b"T ")


class JammingArm:
    """An arm whose waist jams past 1 rad and whose drive breaks below -1 rad (no MuJoCo)."""

    def __init__(self):
        self.q = np.zeros(5)

    def move(self, q):
        from forcetrace.errors import ControllerLocked

        if q[0] > 1.0:
            raise ControllerLocked("controller locked up; reset() it")
        if q[0] < -1.0:
            raise RuntimeError("waist drive fault")
        self.q = np.array(q, dtype=float)

    def joints(self):
        return self.q.copy()

    def reset(self):
        pass


def test_every_error_example_of_the_document(emulated, caplog):
    _, arm, sensor = emulated
    table = DOC.split("### Error replies")[1].split("### Lock-up")[0]
    examples = re.findall(r"`> ([^`]+)` `< (E \d [^`]+)`", table)
    assert sorted({reply[:3] for _, reply in examples}) == [f"E {code}" for code in range(1, 8)]
    with PseudoTerminal() as pty, ArmControllerServer(JammingArm(), lock_mode="report", geometry=DEFAULT_GEOMETRY).serving(pty.master_fd):
        reporting = open_raw(pty.port)
        try:
            for sent, reply in examples:
                sent = {"XXXX...": "X" * 100, "RJ<TAB>x": "RJ\tx"}.get(sent, sent)
                if reply.startswith("E 6"):
                    sent = "MJ -15000 9000 -9000 0 0"  # the broken drive: -150 deg
                if reply.startswith("E 5"):  # jam it first (report mode), then the example
                    assert ask(reporting, b"MJ 6000 9000 -9000 0 0\n", move=True) == b"E 5 controller locked, send RS\n"
                    assert ask(reporting, b"ST\n") == b"S LOCKED\n"
                fd = sensor if reply.startswith("E 7") else reporting if reply[:3] in ("E 5", "E 6") else arm
                eol = b"\r" if fd == sensor else b"\n"
                assert ask(fd, sent.encode() + eol, move=True).rstrip(b"\r\n") == reply.encode(), sent
                if reply.startswith("E 5"):
                    assert ask(reporting, b"RS\n") == b"OK\n" and ask(reporting, b"ST\n") == b"S READY\n"
        finally:
            os.close(reporting)
    logged = " ".join(record.getMessage() for record in caplog.records)
    assert "locked" in logged and "reset() it" not in logged  # the emulator's stderr: what to send


def test_the_force_controller_session_of_the_document(fresh):
    _, _, sensor = fresh
    session = DOC.split("status bit 0x02 is 0) until the next `BI`.")[1].split("```")[1]
    for sent, reply in re.findall(r"^> (\S+) +< ([^(\n]+?)\s*(?:\(|$)", session, flags=re.M):
        if sent == "05":
            answer = ask(sensor, b"\x05")
            if reply.startswith("E"):
                assert answer == reply.encode() + b"\r\n"
            else:
                assert answer == bytes.fromhex(reply), answer.hex(" ")
        else:
            assert ask(sensor, sent.encode() + b"\r") == reply.encode() + b"\r\n"


# ---- section 1, "Moving the arm safely" and the full forward formula, against the code

def test_the_documents_home_and_safe_poses_are_the_codes():
    from forcetrace.tracing.config import PAPER_CONFIG

    rows = dict(re.findall(r"^\| (home|safe) .*?\| `(MJ[-\d ]+)` \|$", DOC, flags=re.M))
    safe_units = DEFAULT_GEOMETRY.to_controller(inverse(np.array(PAPER_CONFIG.safe_p_base_m), DEFAULT_GEOMETRY))
    assert rows["safe"] == "MJ " + " ".join(str(int(u)) for u in safe_units)
    assert rows["home"] == "MJ " + " ".join(map(str, ZERO))
    assert "(0.220, 0.000, 0.090)" in DOC and tuple(PAPER_CONFIG.safe_p_base_m) == (0.22, 0.0, 0.09)
    assert f"z = {PAPER_CONFIG.z_m:.3f} m" in DOC  # the tracing height


def doc_full_forward(theta_deg, l4=L4):
    """The document's full forward formula (any theta4)."""
    t1, t2, t3, t4 = (math.radians(t) for t in theta_deg[:4])
    phi = t2 + t3 + t4
    r = L2 * math.cos(t2) + L3 * math.cos(t2 + t3) + l4 * math.cos(phi) + L5 * math.sin(phi)
    z = L1 + L2 * math.sin(t2) + L3 * math.sin(t2 + t3) + l4 * math.sin(phi) - L5 * math.cos(phi)
    return r * math.cos(t1), r * math.sin(t1), z


@pytest.mark.parametrize("theta_deg", [(0, 0, 0, 0, 0), (20, 40, -90, 30, 5), (-35, 60, -120, 80, -30),
                                       (10, 30, -60, 0, 0)])
@pytest.mark.parametrize("l4", [0.0, 0.03])
def test_the_full_forward_formula_is_tool_pose(theta_deg, l4):
    from dataclasses import replace

    from forcetrace.arm.kinematics import tool_pose

    geometry = replace(DEFAULT_GEOMETRY, l4=l4)
    expected = tool_pose(np.radians(theta_deg), geometry).tip_m
    assert doc_full_forward(theta_deg, l4) == pytest.approx(tuple(expected), abs=1e-12)


def test_the_torque_reference_point_is_the_sensor_site():
    import mujoco

    ws = Workstation.from_profile("ideal", shape=None)
    model = ws.spec().compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    site = data.site("force_sensor").xpos
    assert "(0.300, 0.000, -0.010) m in the base frame" in DOC
    assert site == pytest.approx([0.300, 0.0, -0.010], abs=1e-9)
