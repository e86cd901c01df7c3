"""A plug-in runs behind a boundary (`forcetrace.plugin`): whatever it does (raise, return None
or a string or NaN, sleep, loop, recurse, allocate gigabytes, exit) ends the trace parked and
aborted with one sentence naming it; Ctrl-C stops one that sleeps; a config that cannot run is
refused before anything moves."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from shapely import affinity
from shapely.geometry import box

from fakes import FakeWorkstation
from forcetrace import algorithms
from forcetrace.arm.kinematics import DEFAULT_GEOMETRY
from forcetrace.channel import MotionChannel
from forcetrace.contour import TraceStatus
from forcetrace.errors import UsageError
from forcetrace.hardware.workstation import Devices
from forcetrace.plugin.watch import PluginLimits
from forcetrace.tracing.config import PAPER_CONFIG
from forcetrace.tracing.pipeline import run
from forcetrace.tracing.runner import Approach
from forcetrace.tracing.strategies import AlgorithmSetup

SQUARE = affinity.translate(box(-0.02, -0.02, 0.02, 0.02), 0.30, 0.0)
START = Approach(start_xy_m=np.array([0.30 - 0.031, 0.001]), direction_xy=np.array([1.0, 0.0]))
SRC = str(Path(__file__).resolve().parents[1] / "src")

PLUGIN = '''
import os, time
from dataclasses import replace
import numpy as np
from forcetrace.tracing.paper import NominalKinematics, RightAngleStep, paper_algorithm

class Odd(BaseException):
    pass

class Bad(RightAngleStep):
    """The paper's stepper for 4 steps, then {body}"""
    n = 0
    def step(self, tracer, f):
        self.n += 1
        if self.n < 5:
            return super().step(tracer, f)
        if os.environ.get("PLUGIN_FLAG"):
            open(os.environ["PLUGIN_FLAG"], "w").close()
{body}
        return super().step(tracer, f)

class BadMeasure(NominalKinematics):
    def measure(self, q):
        return np.full(3, np.nan) if {nan_kinematics} else super().measure(q)

def make(setup):
    paper = paper_algorithm(geometry=setup.geometry, config=setup.config)
    return replace(paper, stepper=Bad(), kinematics=BadMeasure(setup.geometry))
'''

MISDEEDS = {
    "raises": ("raise RuntimeError('boom')", "its stepper.step raised RuntimeError: boom"),
    "returns None": ("return None", "its stepper.step returned None where it must return a force"),
    "returns a string": ("return 'left'", "returned a string 'left' where it must return a force"),
    "returns NaN": ("return np.array([np.nan, 1.0, 0.0])", "returned a non-finite number (nan)"),
    "recurses": ("def r(): return r()\n        r()", "raised RecursionError"),
    "exits": ("raise SystemExit(0)", "raised SystemExit: 0"),
    "raises a BaseException": ("raise Odd('odd')", "raised Odd: odd"),
    "allocates 7.45 GiB": ("return np.ones(10**9)", "asked for more than its 1 GiB of memory"),
    "sleeps": ("time.sleep(100)", "spent more than 0.3 s of its own time"),
    "loops, swallowing everything": ("while True:\n            try:\n                pass\n"
                                     "            except BaseException:\n                pass",
                                     "spent more than 0.3 s of its own time"),
    "swallows the stop": ("while True:\n            try:\n                tracer.stop_safely('x')\n"
                          "            except Exception:\n                return np.zeros(3)",
                          "caught forcetrace's stop"),
}


def _plugin(tmp_path: Path, body: str, *, nan_kinematics: bool = False) -> str:
    path = tmp_path / "plugin.py"
    indented = "\n".join("        " + line.strip() if not line.startswith(" ") else line
                         for line in body.splitlines())
    path.write_text(PLUGIN.format(body=indented, nan_kinematics=nan_kinematics))
    return f"{path}:make"


def _trace(spec: str, *, timeout_s: float = 0.3):
    ws = FakeWorkstation(SQUARE)
    algorithm = algorithms.resolve(spec).limited(PluginLimits(step_timeout_s=timeout_s)).build(AlgorithmSetup(geometry=DEFAULT_GEOMETRY))
    t0 = time.perf_counter()
    outcome = run(Devices(ws.arm, ws.sensor, ws.clock, probe_radius_m=0.003, nominal_geometry=DEFAULT_GEOMETRY), algorithm, START)
    return outcome, ws, time.perf_counter() - t0


def _parked(ws) -> bool:
    return MotionChannel(ws.arm, ws.sensor, geometry=DEFAULT_GEOMETRY).is_parked(lift_z_m=PAPER_CONFIG.safe_p_base_m[2])


@pytest.mark.parametrize("misdeed", list(MISDEEDS))
def test_a_misbehaving_plugin_ends_the_trace_parked_with_one_sentence_naming_it(tmp_path, misdeed):
    body, says = MISDEEDS[misdeed]
    spec = _plugin(tmp_path, body)
    outcome, ws, wall_s = _trace(spec)
    result = outcome.result
    assert result.contour.status is TraceStatus.ABORTED and result.stopped_safely, result.message
    assert f"plug-in {spec}" in result.message and says in result.message, result.message
    assert "\n" not in result.message
    assert len(result.contour) == 5  # the points recorded before the fault are kept
    assert _parked(ws)  # backed off, lifted, nothing pressing
    assert wall_s < 5.0  # the fault (a 0.3 s limit) and the park, well within 5 s


def test_nan_from_a_plugins_kinematics_stops_it_and_the_park_uses_the_nominal_kinematics(tmp_path):
    outcome, ws, _ = _trace(_plugin(tmp_path, "pass", nan_kinematics=True))
    assert outcome.result.contour.status is TraceStatus.ABORTED
    assert "its kinematics.measure returned a non-finite number (nan)" in outcome.result.message
    assert len(outcome.result.contour) == 0 and _parked(ws)


def test_the_boundary_changes_nothing_for_a_plugin_that_behaves():
    """The paper's algorithm as a plug-in (MODULE:FACTORY) traces the very same points."""
    built_in, _, _ = _trace("paper")
    plugged, _, _ = _trace("forcetrace.algorithms:paper", timeout_s=5.0)
    assert plugged.result.contour.status is TraceStatus.COMPLETE
    assert np.array_equal(built_in.result.contour.p_base_m, plugged.result.contour.p_base_m)
    assert np.array_equal(built_in.result.contour.f_base_n, plugged.result.contour.f_base_n)


def test_a_factory_that_sleeps_is_a_usage_error_within_its_time(tmp_path):
    path = tmp_path / "slow.py"
    path.write_text("import time\ndef make(setup):\n    time.sleep(100)\n")
    t0 = time.perf_counter()
    with pytest.raises(UsageError, match="the factory failed: .* spent more than 0.3 s"):
        algorithms.resolve(f"{path}:make").limited(PluginLimits(step_timeout_s=0.3)).build(AlgorithmSetup(geometry=DEFAULT_GEOMETRY))
    assert time.perf_counter() - t0 < 2.0


@pytest.mark.parametrize("field, value", [
    ("approach_step_m", 0.0), ("step_m", -0.0004), ("band_step_m", float("nan")),
    ("reapproach_step_m", 0.0), ("max_approach_m", float("inf")), ("max_points", 0),
    ("max_halvings", -1), ("f_jam_n", 1.0), ("z_m", 0.5), ("approach_step_m", 1e-12),
])
def test_configs_that_cannot_run_are_refused(field, value):
    from dataclasses import replace

    with pytest.raises(UsageError, match=f"config .*{field}"):
        replace(PAPER_CONFIG, **{field: value})


def test_a_plugins_config_with_a_zero_step_is_refused_before_anything_moves(tmp_path):
    path = tmp_path / "zero.py"
    path.write_text("from forcetrace.tracing.paper import paper_algorithm\n"
                    "from forcetrace.tracing.config import PAPER_CONFIG\n"
                    "from forcetrace.tracing.config import TraceConfig\n"
                    "def make(setup):\n"
                    "    config = TraceConfig()\n"
                    "    object.__setattr__(config, 'approach_step_m', 0.0)\n"
                    "    return paper_algorithm(geometry=setup.geometry, config=config)\n")
    # object.__setattr__ gets past the constructor's check: build checks again
    with pytest.raises(UsageError, match="approach_step_m = 0.0: valid: a length above 0"):
        algorithms.resolve(f"{path}:make").build(AlgorithmSetup(geometry=DEFAULT_GEOMETRY))


def _cli(*args: str, env: dict | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "forcetrace.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": SRC, **(env or {})})


def _strict(line: str) -> dict:
    def refuse(name: str):
        raise AssertionError(f"not strict JSON: {name}")
    return json.loads(line, parse_constant=refuse)


def test_cli_a_plugin_that_raises_exit_1_with_the_json_line_and_parked(tmp_path):
    spec = _plugin(tmp_path, "raise RuntimeError('boom')")
    process = _cli("trace", "--shape", "square", "--algorithm", spec, "--db", str(tmp_path / "t.db"), "--json")
    out, err = process.communicate(timeout=120)
    assert process.returncode == 1, err
    summary = _strict(out.strip().splitlines()[-1])
    assert summary["status"] == "aborted" and summary["stopped_safely"] is True
    assert f"plug-in {spec}: its stepper.step raised RuntimeError: boom" in summary["message"]
    assert "Traceback" not in err


def test_cli_sigint_during_a_plugins_sleep_stops_it_within_2_s_parked(tmp_path):
    flag = tmp_path / "sleeping"
    spec = _plugin(tmp_path, "time.sleep(100)")
    process = _cli("trace", "--shape", "square", "--algorithm", spec, "--db", str(tmp_path / "t.db"),
                   "--json", env={"PLUGIN_FLAG": str(flag)})
    try:
        deadline = time.monotonic() + 120
        while not flag.exists():
            assert process.poll() is None and time.monotonic() < deadline, process.stderr.read() if process.stderr else ""
            time.sleep(0.02)
        time.sleep(0.2)  # well inside the sleep
        sent = time.monotonic()
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=30)
        stopped_s = time.monotonic() - sent
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 1, err
    assert stopped_s < 2.0
    summary = _strict(out.strip().splitlines()[-1])
    assert summary["status"] == "aborted" and summary["interrupted_by"] == "SIGINT"
    assert summary["stopped_safely"] is True  # measured: at SAFE's height, nothing pressing
    assert f"while the plug-in {spec} was in its stepper.step" in summary["message"]


def test_cli_a_zero_approach_step_exit_2_before_any_motion(tmp_path):
    path = tmp_path / "zero.py"
    path.write_text("from dataclasses import replace\n"
                    "from forcetrace.tracing.paper import paper_algorithm\n"
                    "def make(setup):\n"
                    "    return replace(paper_algorithm(geometry=setup.geometry), config=replace(setup.config, approach_step_m=0.0))\n")
    db = tmp_path / "t.db"
    t0 = time.monotonic()
    process = _cli("trace", "--shape", "square", "--algorithm", f"{path}:make", "--db", str(db), "--json")
    out, err = process.communicate(timeout=120)
    assert process.returncode == 2 and time.monotonic() - t0 < 60
    assert "approach_step_m = 0.0: valid: a length above 0" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    if db.exists():  # nothing traced: no trace stored
        from forcetrace.store import Library

        with Library.open(db, readonly=True) as library:
            assert not library.traces()


def test_cli_a_plugin_that_sleeps_is_parked_within_5_s_with_the_default_limit(tmp_path):
    flag = tmp_path / "sleeping"
    spec = _plugin(tmp_path, "time.sleep(100)")
    process = _cli("trace", "--shape", "square", "--algorithm", spec, "--db", str(tmp_path / "t.db"),
                   "--json", env={"PLUGIN_FLAG": str(flag)})
    try:
        deadline = time.monotonic() + 120
        while not flag.exists():
            assert process.poll() is None and time.monotonic() < deadline
            time.sleep(0.02)
        began = time.monotonic()
        line = process.stdout.readline()  # the JSON line: printed once the arm is parked
        reported_s = time.monotonic() - began
        out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 1, err
    assert reported_s < 5.0  # the 3 s limit, the park, the figures
    summary = _strict(line)
    assert summary["stopped_safely"] is True and "spent more than 3 s of its own time" in summary["message"]
