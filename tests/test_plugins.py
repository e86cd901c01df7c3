"""User algorithms as plug-ins (`--algorithm NAME | PATH.py:FACTORY | MODULE:FACTORY`): they
load, run behind the same loop, and every bad spec is a one-line usage error."""

from pathlib import Path

import numpy as np
import pytest
from shapely import affinity
from shapely.geometry import Point, box

from fakes import FakeWorkstation
from forcetrace import algorithms
from forcetrace.arm.kinematics import DEFAULT_GEOMETRY
from forcetrace.contour import TraceStatus
from forcetrace.errors import UsageError
from forcetrace.hardware.workstation import Devices
from forcetrace.improved.calibration import nominal_calibration
from forcetrace.tracing.pipeline import run
from forcetrace.tracing.runner import Approach
from forcetrace.tracing.strategies import AlgorithmSetup

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "custom_step.py"
SQUARE = affinity.translate(box(-0.02, -0.02, 0.02, 0.02), 0.30, 0.0)
START = Approach(start_xy_m=np.array([0.30 - 0.031, 0.001]), direction_xy=np.array([1.0, 0.0]))


def _trace(spec: str):
    ws = FakeWorkstation(SQUARE)
    algorithm = algorithms.resolve(spec).build(AlgorithmSetup(geometry=DEFAULT_GEOMETRY))
    outcome = run(Devices(ws.arm, ws.sensor, ws.clock, probe_radius_m=0.003, nominal_geometry=ws.nominal_geometry), algorithm, START)
    outcome.metrics["name"] = algorithm.name
    path = SQUARE.buffer(0.003, quad_segs=64).exterior
    errors = np.array([path.distance(Point(p)) for p in outcome.result.contour.p_base_m[:, :2]])
    return outcome, float(np.sqrt(np.mean(errors**2)))


def test_the_custom_step_example_closes_with_longer_steps_than_the_paper():
    paper, paper_rms = _trace("paper")
    custom, custom_rms = _trace(f"{EXAMPLE}:make_algorithm")
    assert custom.result.contour.status is TraceStatus.COMPLETE, custom.result.message
    assert custom.metrics["name"] == "custom-step" and paper.metrics["name"] == "paper"
    assert custom.metrics.keys() == paper.metrics.keys()  # the same figures
    # straight stretches in steps of up to 2.5 dr: clearly fewer points, accuracy of the same order
    assert len(custom.result.contour) < 0.75 * len(paper.result.contour)
    assert custom_rms < 2.0 * paper_rms + 0.1e-3


def test_module_factory_form_and_installed_entry_points(monkeypatch):
    assert algorithms.resolve("forcetrace.algorithms:paper").factory is algorithms.paper
    monkeypatch.setattr(algorithms, "_entry_points", lambda: {"mine": "forcetrace.algorithms:improved"})
    assert algorithms.resolve("mine").factory is algorithms.improved


@pytest.mark.parametrize("source, spec, says", [
    (None, "nosuch", "unknown; give one of improved, paper"),
    (None, "missing.py:make_algorithm", "no such file"),
    ("raise RuntimeError('boom')\n", "{path}:make_algorithm", "cannot import"),
    ("x = 1\n", "{path}:make_algorithm", "has no factory 'make_algorithm'"),
    ("def make_algorithm(setup):\n    return 42\n", "{path}:make_algorithm", "returned int, not"),
    ("def make_algorithm(setup):\n    raise ValueError('bad\\nsetup')\n", "{path}:make_algorithm",
     "the factory failed: ValueError: bad setup"),
    (None, "no_such_module_xyz:make", "cannot import 'no_such_module_xyz'"),
])
def test_bad_plugins_are_one_line_usage_errors(tmp_path, source, spec, says):
    path = tmp_path / "plugin.py"
    if source is not None:
        path.write_text(source)
    with pytest.raises(UsageError) as error:
        algorithms.resolve(spec.format(path=path)).build(AlgorithmSetup(geometry=DEFAULT_GEOMETRY))
    assert says in str(error.value) and "\n" not in str(error.value)


def test_a_plugin_strategy_must_be_one(tmp_path):
    path = tmp_path / "plugin.py"
    path.write_text("from dataclasses import replace\n"
                    "from forcetrace.tracing.paper import paper_algorithm\n"
                    "def make_algorithm(setup):\n"
                    "    return replace(paper_algorithm(geometry=setup.geometry), stepper=object())\n")
    with pytest.raises(UsageError, match="its stepper is not a Stepper"):
        algorithms.resolve(f"{path}:make_algorithm").build(AlgorithmSetup(geometry=DEFAULT_GEOMETRY))


def test_whether_an_algorithm_uses_a_calibration_is_the_algorithms_own_answer(tmp_path):
    path = tmp_path / "plugin.py"
    path.write_text("from forcetrace.algorithms import improved\n"
                    "def calibrated(setup):\n"
                    "    return improved(setup)\n")
    uses = {spec: algorithms.uses_calibration(algorithms.resolve(spec), geometry=DEFAULT_GEOMETRY) for spec in
            ("paper", "improved", f"{EXAMPLE}:make_algorithm", f"{path}:calibrated")}
    assert list(uses.values()) == [False, True, False, True]
    # a calibration kept outside the part library (a sweep's) has no id: used, and no id reported
    stored = {"id": None, "parameters": nominal_calibration(DEFAULT_GEOMETRY).parameters()}

    class OneArm:
        def latest_calibration(self, arm_key):
            return stored if arm_key == "sim:ideal:0" else None

    algorithm, calibration_id = algorithms.build_for_arm(
        algorithms.resolve("improved"), OneArm(), arm_key="sim:ideal:0", geometry=DEFAULT_GEOMETRY)
    assert algorithm.uses_calibration and calibration_id is None
