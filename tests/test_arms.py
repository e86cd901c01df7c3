"""Arms as data: the registry's TOML files, `forcetrace arms list/show`, and --arm NAME|FILE.toml.

The default arm's file gives the geometry forcetrace always had, to the last bit; `arms show
--toml` round-trips; an edited copy (l2 20 mm longer, l3 10 mm shorter) traces a square on the
simulator; a file with a negative link or an upper limit below the lower one is exit 2, one line.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from forcetrace.arms import KEYS, ArmDescription, arm_names, default_arm, load_arm, named_arm
from forcetrace.cli import main
from forcetrace.errors import ArmError

_DEG = np.pi / 180.0


def _forcetrace(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "forcetrace.cli", *args], capture_output=True, text=True,
                          timeout=600)


def test_the_default_arm_is_the_geometry_forcetrace_always_had_to_the_last_bit():
    g = default_arm().geometry
    assert (g.l1, g.l2, g.l3, g.l4, g.l5) == (0.230, 0.220, 0.220, 0.000, 0.120)
    assert g.lower_rad == (-150 * _DEG, -30 * _DEG, -160 * _DEG, -135 * _DEG, -180 * _DEG)
    assert g.upper_rad == (150 * _DEG, 120 * _DEG, 0.0, 135 * _DEG, 180 * _DEG)
    assert g.zero_units == (0, 9000, -9000, 0, 0) and g.direction == (1, -1, 1, -1, 1)
    assert g.units_per_rad == (100 / _DEG,) * 5
    assert "nnk" in arm_names() and default_arm().key.startswith("nnk@")


def test_arms_show_toml_round_trips(tmp_path, capsys):
    assert main(["arms", "show", "nnk", "--toml"]) == 0
    text = capsys.readouterr().out
    assert ArmDescription.from_toml(text) == named_arm("nnk")
    copy = tmp_path / "copy.toml"
    copy.write_text(text)
    assert main(["arms", "show", str(copy), "--toml"]) == 0
    assert capsys.readouterr().out == text
    assert load_arm(str(copy)).key == named_arm("nnk").key


def test_arms_list_and_show_json_are_one_strict_json_object(capsys):
    assert main(["arms", "list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert listed["default"] == "nnk" and {"name": "nnk", "key": default_arm().key, "default": True} in listed["arms"]
    assert main(["arms", "show", "nnk", "--json"]) == 0
    shown = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(shown) == set(KEYS) | {"key"} and shown["l2_m"] == 0.22


def _edited(tmp_path, old: str, new: str):
    text = default_arm().to_toml()
    assert old in text
    path = tmp_path / "edited.toml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize("old, new, says", [
    ("l3_m = 0.22", "l3_m = -0.05", "l3_m = -0.05: valid: a number > 0 and <= 10 [m]"),
    ("upper_deg = [150, 120, 0,", "upper_deg = [150, 120, -170,",
     "upper_deg of the elbow = -170 is not above lower_deg = -160: valid: lower < upper [deg]"),
    ("units_per_deg = [100, 100,", "units_per_deg = [100, 0,", "units_per_deg[1] (shoulder) = 0: valid"),
    ("direction = [1, -1, 1, -1, 1]", "direction = [1, -1, 1, -1]", "direction = [1, -1, 1, -1]: valid: five"),
    ('name = "nnk"', 'name = "NNK arm"', "name = 'NNK arm': valid"),
    ("l5_m = 0.12", "l5_m = 0.12\nl6_m = 0.1", "unknown l6_m: valid keys: name, l1_m"),
    ("l5_m = 0.12", "", "missing l5_m: valid keys"),
    ("l5_m = 0.12", "l5_m = [0.12", "not valid TOML"),
])
def test_a_bad_arm_file_is_exit_2_with_one_line_naming_the_key(tmp_path, old, new, says):
    path = _edited(tmp_path, old, new)
    for command in (["arms", "show", str(path)], ["trace", "--shape", "square", "--arm", str(path)],
                    ["workspace", "-o", str(tmp_path / "w.png"), "--arm", str(path)]):
        done = _forcetrace(*command)
        assert done.returncode == 2, done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and says in lines[0] and str(path) in lines[0], done.stderr
        assert done.stdout == ""


def test_an_unknown_arm_name_or_a_missing_file_names_what_is_valid(tmp_path):
    for spec, says in (("puma", "no arm named 'puma': valid: nnk"), (str(tmp_path / "no.toml"), "cannot read")):
        done = _forcetrace("model", "--mjcf", str(tmp_path / "m.xml"), "--arm", spec)
        assert done.returncode == 2 and says in done.stderr and len(done.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_a_copy_with_a_longer_upper_arm_and_a_shorter_forearm_traces_a_square(tmp_path):
    text = default_arm().to_toml().replace('name = "nnk"', 'name = "nnk-long"')
    text = text.replace("l2_m = 0.22", "l2_m = 0.24").replace("l3_m = 0.22", "l3_m = 0.21")
    path = tmp_path / "nnk-long.toml"
    path.write_text(text)
    arm = load_arm(str(path))
    assert math.isclose(arm.l2_m - default_arm().l2_m, 0.020) and math.isclose(default_arm().l3_m - arm.l3_m, 0.010)
    done = _forcetrace("trace", "--shape", "square", "--arm", str(path), "--db", str(tmp_path / "t.db"),
                       "--json", "--quiet")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["closed"] is True and summary["rms_error_mm"] < 1.0
    mjcf = tmp_path / "m.xml"
    assert _forcetrace("model", "--mjcf", str(mjcf), "--arm", str(path)).returncode == 0
    assert "0.24" in mjcf.read_text()  # the simulated arm is built from the file's links


_NUMBER = st.floats(-1e6, 1e6, allow_nan=False) | st.integers(-10**6, 10**6)
_FIVE = st.lists(_NUMBER, min_size=5, max_size=5)


@st.composite
def _descriptions(draw):
    """Valid arm descriptions: links in range, ordered limits, nonzero gears, +-1 directions."""
    lows = draw(st.lists(st.floats(-720, 720), min_size=5, max_size=5))
    spans = draw(st.lists(st.floats(0.01, 720), min_size=5, max_size=5))
    gears = draw(st.lists(st.floats(1e-3, 1e4) | st.floats(-1e4, -1e-3) | st.integers(1, 10**5), min_size=5, max_size=5))
    return ArmDescription(
        name=draw(st.from_regex(r"[a-z0-9][a-z0-9_-]{0,20}", fullmatch=True)),
        l1_m=draw(st.floats(1e-4, 10)), l2_m=draw(st.floats(1e-4, 10)), l3_m=draw(st.floats(1e-4, 10)),
        l4_m=draw(st.floats(-10, 10)), l5_m=draw(st.floats(0, 10)),
        lower_deg=tuple(lows), upper_deg=tuple(low + span for low, span in zip(lows, spans)),
        zero_units=tuple(draw(_FIVE)), units_per_deg=tuple(gears),
        direction=tuple(draw(st.lists(st.sampled_from([1, -1]), min_size=5, max_size=5))))


@given(_descriptions())
def test_any_valid_description_round_trips_through_its_toml(arm):
    again = ArmDescription.from_toml(arm.to_toml())
    assert again == arm and again.key == arm.key and again.geometry == arm.geometry


_VALUES = (_NUMBER | st.booleans() | st.text(max_size=5) | st.lists(_NUMBER | st.text(max_size=2), max_size=6)
           | st.floats(allow_nan=True, allow_infinity=True))


@given(st.sampled_from(KEYS), _VALUES)
def test_any_value_under_any_key_is_a_valid_arm_or_one_line_naming_the_key(key, value):
    table = default_arm().as_dict()
    table[key] = value
    try:
        arm = ArmDescription.from_mapping(table)
    except ArmError as error:
        assert key in str(error) and "\n" not in str(error)
        return
    assert ArmDescription.from_toml(arm.to_toml()) == arm
    g = arm.geometry
    assert all(low < high for low, high in zip(g.lower_rad, g.upper_rad)) and 0 not in g.units_per_rad


def test_calibrations_are_keyed_by_the_arm_and_an_old_library_is_read_for_the_arm_it_was_made_with(tmp_path, capsys):
    from forcetrace.algorithms import LEGACY_ARM_DIGEST, arm_key_for, latest_for_arm
    from forcetrace.store import Library

    other = ArmDescription.from_toml(default_arm().to_toml().replace("l2_m = 0.22", "l2_m = 0.24"))
    nnk_key, other_key = (arm_key_for("sim", "paper", 3, arm) for arm in (default_arm(), other))
    assert default_arm().digest == LEGACY_ARM_DIGEST  # nnk's numbers are the arm of every old library
    assert nnk_key == f"sim:paper:3:{default_arm().key}" and other_key != nnk_key
    assert arm_key_for("serial:/dev/ttyUSB0", "paper", 3, other) == f"serial:/dev/ttyUSB0:{other.key}"
    with Library.open(tmp_path / "old.db") as library:
        old = library.save_calibration(arm_key="sim:paper:3", parameters={"l2": 0.221}, residual_mm=0.4)
        assert latest_for_arm(library, other_key) is None  # another arm never gets nnk's calibration
        assert latest_for_arm(library, nnk_key)["id"] == old
        assert "is stored under 'sim:paper:3' (before arms had names)" in capsys.readouterr().err
        new = library.save_calibration(arm_key=nnk_key, parameters={"l2": 0.2205}, residual_mm=0.3)
        assert latest_for_arm(library, nnk_key)["id"] == new and capsys.readouterr().err == ""


@pytest.mark.slow
def test_a_trace_records_its_arm_and_retrace_refuses_another(tmp_path):
    db = str(tmp_path / "t.db")
    assert _forcetrace("trace", "--shape", "square", "--start", "0.24,0.0", "--db", db, "--quiet").returncode == 0
    from forcetrace.store import Library

    with Library.open(db, readonly=True) as library:
        assert library.trace(1).parameters["arm"] == default_arm().record()
    other = _edited(tmp_path, "l2_m = 0.22", "l2_m = 0.23")
    done = _forcetrace("retrace", "1", "--db", db, "--arm", str(other))
    assert done.returncode == 2 and f"recorded on arm {default_arm().key}" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_the_fixed_point_constants_come_from_the_same_description():
    from forcetrace.fixedpoint import DEFAULT_FIXED_GEOMETRY

    assert default_arm().fixed_geometry == DEFAULT_FIXED_GEOMETRY
    longer = ArmDescription.from_toml(default_arm().to_toml().replace("l2_m = 0.22", "l2_m = 0.24"))
    assert longer.fixed_geometry.l2 == 2400 and longer.fixed_geometry.l3 == DEFAULT_FIXED_GEOMETRY.l3
