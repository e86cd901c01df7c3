"""`forcetrace --help` starts without MuJoCo: building the parser imports no heavy module.

Every subcommand's ``register`` only declares options; what a command needs to run (MuJoCo,
shapely, matplotlib, Dask, ...) is imported by its run function. Checked in a fresh interpreter
(this test process has imported everything already).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src"
HEAVY = ("mujoco", "shapely", "matplotlib", "ezdxf", "rich", "dask", "distributed", "pyarrow",
         "serial", "imageio", "PIL", "scipy")
"""Modules a parser must not need (numpy stays allowed: units and kinematics use it)."""

PROBE = """
import json, sys
from forcetrace.cli import build_parser
parser = build_parser()
heavy = [m for m in json.loads(sys.argv[1]) if m in sys.modules]
print(json.dumps({"heavy": heavy, "help_chars": len(parser.format_help())}))
"""


def test_building_the_parser_imports_no_heavy_module():
    done = subprocess.run([sys.executable, "-c", PROBE, json.dumps(HEAVY)], capture_output=True,
                          text=True, env={"PYTHONPATH": str(SRC), "PATH": ""}, check=True)
    found = json.loads(done.stdout.strip().splitlines()[-1])
    assert found["heavy"] == [], f"building the parser imported {found['heavy']}"
    assert found["help_chars"] > 200  # the parser really was built, every command registered


def test_help_lists_every_command_without_importing_mujoco():
    done = subprocess.run([sys.executable, "-X", "importtime", "-m", "forcetrace.cli", "--help"],
                          capture_output=True, text=True, env={"PYTHONPATH": str(SRC), "PATH": ""})
    assert done.returncode == 0
    for command in ("trace", "calibrate", "sweep", "sweep-plot", "parts", "shell"):
        assert command in done.stdout
    imported = {line.split("|")[-1].strip() for line in done.stderr.splitlines() if "|" in line}
    assert "mujoco" not in imported and "shapely" not in imported


def test_inspects_default_tolerance_is_the_inspection_modules():
    from forcetrace.commands.inspect import DEFAULT_TOLERANCE_MM
    from forcetrace.evaluation.inspection import DEFAULT_TOLERANCE_M

    assert DEFAULT_TOLERANCE_MM * 1e-3 == DEFAULT_TOLERANCE_M
