"""--place DX,DY,DEG: the shape rotated about the table origin, then shifted (table frame);
off the table or out of reach is one line, exit 2, before anything moves."""

from __future__ import annotations

import numpy as np
import pytest

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY
from forcetrace.cli import main
from forcetrace.errors import ShapeError
from forcetrace.shapes import Placement, check_reach, load_shape, parse_placement, place


def test_rotation_about_table_origin_then_shift():
    square = load_shape("square")  # centred on the table origin
    cx, cy = square.vertices_m[np.argmax(square.vertices_m.sum(axis=1))]  # the (+, +) corner
    placed = place(square, parse_placement("0.01,-0.02,90"))
    # (x, y) rotated 90 deg CCW is (-y, x), then shifted by (10, -20) mm
    expected = np.array([-cy + 0.010, cx - 0.020])
    assert np.min(np.linalg.norm(placed.vertices_m - expected, axis=1)) < 1e-12
    assert placed.name == square.name and placed.height_m == square.height_m
    assert np.isclose(placed.area_m2, square.area_m2, rtol=1e-12)


def test_rotation_is_about_the_table_origin_not_the_centroid():
    bar = Placement(0.0, 0.0, 180.0)
    xy = bar.apply_xy([[0.03, 0.01]])
    assert np.allclose(xy, [[-0.03, -0.01]], atol=1e-15)


@pytest.mark.parametrize("text", ["1,2", "a,b,c", "0,0,nan", "0,0,0,0", "5,0,0"])
def test_bad_placement_text(text):
    with pytest.raises(ShapeError, match="valid"):
        parse_placement(text)


def test_off_table_placement_refused():
    with pytest.raises(ShapeError, match="off the force table"):
        place(load_shape("square"), parse_placement("0.07,0,0"))


def test_out_of_reach_table_refused():
    with pytest.raises(ShapeError, match="reach"):
        check_reach(load_shape("square"), (0.60, 0.0), 0.003, geometry=DEFAULT_GEOMETRY)


@pytest.mark.parametrize("command", [
    ["trace", "--shape", "square"], ["shell", "--shape", "square"], ["calibrate", "--shape", "square"],
    ["emulate", "--shape", "square"], ["render", "--shape", "square", "-o", "{tmp}/x.png"],
    ["model", "--shape", "square", "--mjcf", "{tmp}/x.xml"]])
def test_every_command_refuses_an_off_table_placement_before_anything_moves(tmp_path, capsys, command):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in command]
    db = tmp_path / "lib.db"
    code = main([*argv, "--place", "0,-0.075,0", *(["--db", str(db)] if argv[0] in ("trace", "shell", "calibrate") else [])])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "off the force table" in err[0]
    assert not db.exists() and not list(tmp_path.iterdir())


def test_model_places_the_object_pieces(tmp_path):
    import mujoco

    out = tmp_path / "m.xml"
    assert main(["model", "--shape", "square", "--place", "0.02,0.03,45", "--mjcf", str(out)]) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geom = model.geom("object_0").id
    # the square's centre goes to (20, 30) mm from the table origin (0.30, 0) m
    assert np.allclose(data.geom_xpos[geom][:2], [0.32, 0.03], atol=1e-9)
