"""Shapes from DXF drawings (ezdxf): entities, units, layers, bad files, and a traced twin."""

from __future__ import annotations

import json
import math

import ezdxf
import numpy as np
import pytest
from shapely.geometry import LineString, Point
from test_bad_input import assert_one_line_exit_2, forcetrace

from forcetrace.errors import ShapeError
from forcetrace.shapes import load_shape
from forcetrace.shapes.dxf import FLATTEN_M, read_dxf_outline

CHORD = FLATTEN_M + 1e-12
"""Flattened outlines are within the chord tolerance of the drawn curve [m]."""


def drawing(path, *entities, units: int | None = 4):
    """Write a DXF file; each entity is a callable taking the modelspace."""
    doc = ezdxf.new("R2010", units=6)
    if units is None:
        del doc.header["$INSUNITS"]
    else:
        doc.header["$INSUNITS"] = units
    for add in entities:
        add(doc.modelspace())
    doc.saveas(path)
    return str(path)


def slot_with_arc(msp, layer="0"):
    """A 40 x 20 mm rectangle whose right side bulges out 4 mm (bulge 0.4 on a 20 mm chord)."""
    msp.add_lwpolyline([(0, 0, 0), (40, 0, 0.4), (40, 20, 0), (0, 20, 0)], format="xyb",
                       close=True, dxfattribs={"layer": layer})


def test_lwpolyline_bulge_is_an_arc_in_millimetres(tmp_path):
    outline = read_dxf_outline(drawing(tmp_path / "slot.dxf", slot_with_arc))
    xy_mm = outline.vertices_m * 1e3
    assert outline.units == "mm" and outline.entity == "LWPOLYLINE"
    assert 44.0 - FLATTEN_M * 1e3 <= xy_mm[:, 0].max() <= 44.0  # sagitta = bulge * chord / 2
    # every arc vertex on the arc's circle: centre (40 - d, 10), radius R from bulge 0.4
    theta = 4 * math.atan(0.4)
    radius = 10.0 / math.sin(theta / 2)
    centre = np.array([44.0 - radius, 10.0])
    on_arc = xy_mm[xy_mm[:, 0] > 40.0 + 1e-9]
    assert len(on_arc) > 5
    assert np.abs(np.linalg.norm(on_arc - centre, axis=1) - radius).max() < 1e-6


def test_circle_ellipse_spline_flattened_within_the_chord_tolerance(tmp_path):
    circle = read_dxf_outline(drawing(tmp_path / "c.dxf", lambda m: m.add_circle((5, -3), 20)))
    radii = np.linalg.norm(circle.vertices_m - [0.005, -0.003], axis=1)
    assert np.abs(radii - 0.020).max() < 1e-9  # vertices on the circle
    ring = LineString(np.vstack([circle.vertices_m, circle.vertices_m[:1]]))
    assert 0.020 - ring.distance(Point(0.005, -0.003)) <= FLATTEN_M  # chords within 5 um
    ellipse = read_dxf_outline(drawing(tmp_path / "e.dxf",
                                       lambda m: m.add_ellipse((0, 0), major_axis=(25, 0), ratio=0.4)))
    x, y = ellipse.vertices_m.T * 1e3
    assert np.abs((x / 25) ** 2 + (y / 10) ** 2 - 1).max() < 1e-6
    spline = read_dxf_outline(drawing(tmp_path / "s.dxf", lambda m: m.add_spline(
        fit_points=[(0, 0), (30, 0), (30, 30), (0, 30), (0, 0)])))
    assert spline.entity == "SPLINE" and len(spline.vertices_m) > 20


def test_periodic_closed_spline_is_read_over_its_valid_domain(tmp_path):
    def periodic(msp):
        msp.add_spline().set_closed([(0, 0, 0), (30, 0, 0), (30, 30, 0), (0, 30, 0)])

    outline = read_dxf_outline(drawing(tmp_path / "p.dxf", periodic))
    xy_mm = outline.vertices_m * 1e3
    # a uniform cubic B-spline on the square (0,0)-(30,30): symmetric about (15, 15), inside it
    assert np.allclose(xy_mm.mean(axis=0), [15.0, 15.0], atol=0.5)
    assert xy_mm.min() > 0.0 and xy_mm.max() < 30.0
    assert 25.0 < xy_mm[:, 0].max() - xy_mm[:, 0].min() < 30.0


def test_polyline_2d_and_units_from_insunits(tmp_path):
    square = [(0, 0), (2, 0), (2, 2), (0, 2)]
    in_cm = load_shape(drawing(tmp_path / "cm.dxf", lambda m: m.add_polyline2d(square, close=True), units=5))
    assert in_cm.bounds_m == pytest.approx((0.0, 0.0, 0.02, 0.02), abs=1e-12)
    inch = load_shape(drawing(tmp_path / "in.dxf", lambda m: m.add_lwpolyline(
        [(0, 0), (1, 0), (1, 1), (0, 1)], close=True), units=1))
    assert inch.bounds_m == pytest.approx((0.0, 0.0, 0.0254, 0.0254), abs=1e-12)
    absent = load_shape(drawing(tmp_path / "none.dxf", lambda m: m.add_circle((0, 0), 15), units=None))
    assert absent.extent_m == pytest.approx((0.030, 0.030), abs=2 * CHORD)  # mm when absent


def test_coordinates_as_drawn_corner_at_the_origin(tmp_path):
    shape = load_shape(drawing(tmp_path / "slot.dxf", slot_with_arc))
    assert shape.bounds_m == pytest.approx((0.0, 0.0, 0.044, 0.020), abs=CHORD)
    assert shape.name == "slot"


def test_layer_picks_the_first_closed_entity_on_it(tmp_path):
    path = drawing(tmp_path / "two.dxf", lambda m: m.add_circle((0, 0), 10, dxfattribs={"layer": "HOLE"}),
                   lambda m: slot_with_arc(m, layer="Part"),
                   lambda m: m.add_circle((0, 0), 30, dxfattribs={"layer": "Part"}))
    with pytest.raises(ShapeError, match="--layer"):
        load_shape(path)
    assert load_shape(path, layer="PART").bounds_m == pytest.approx((0, 0, 0.044, 0.020), abs=CHORD)
    assert load_shape(path, layer="hole").extent_m == pytest.approx((0.02, 0.02), abs=2 * CHORD)
    with pytest.raises(ShapeError, match="nothing on layer"):
        load_shape(path, layer="DIMENSIONS")


def test_block_reference_is_read_where_it_is_inserted(tmp_path):
    doc = ezdxf.new("R2010", units=4)
    block = doc.blocks.new("SLOT")
    slot_with_arc(block)
    doc.modelspace().add_blockref("SLOT", (5, 3), dxfattribs={"layer": "PART", "rotation": 90})
    doc.saveas(tmp_path / "block.dxf")
    shape = load_shape(str(tmp_path / "block.dxf"), layer="PART")
    # the slot (0..44 x 0..20) turned 90 degrees about its origin, then moved to (5, 3)
    assert shape.bounds_m == pytest.approx((-0.015, 0.003, 0.005, 0.047), abs=CHORD)


def test_binary_dxf_is_read(tmp_path):
    doc = ezdxf.new("R2010", units=4)
    slot_with_arc(doc.modelspace())
    doc.saveas(tmp_path / "bin.dxf", fmt="bin")
    assert load_shape(str(tmp_path / "bin.dxf")).bounds_m == pytest.approx((0, 0, 0.044, 0.02), abs=CHORD)


BAD_DXF = {
    "no closed entity": (lambda m: m.add_line((0, 0), (30, 30)), 4, "no closed outline"),
    "open polyline": (lambda m: m.add_lwpolyline([(0, 0), (40, 0), (40, 20), (0, 20)]), 4, "open"),
    "unknown units": (lambda m: m.add_circle((0, 0), 15), 3, "$INSUNITS"),
    "3-D polyline": (lambda m: m.add_polyline3d([(0, 0, 0), (30, 0, 5), (30, 30, 0)], close=True), 4, "3-D"),
    "3-D face": (lambda m: m.add_3dface([(0, 0, 0), (30, 0, 0), (30, 30, 9)]), 4, "3-D"),
    "tilted circle": (lambda m: m.add_circle((0, 0), 15, dxfattribs={"extrusion": (0, 1, 1)}), 4, "3-D"),
    "empty drawing": (lambda m: None, 4, "no closed outline"),
    "too large": (lambda m: m.add_circle((0, 0), 15), 6, "too large"),  # 15 m
}


@pytest.mark.parametrize("case", sorted(BAD_DXF))
def test_bad_dxf_is_one_line_exit_2(tmp_path, case):
    add, units, mentions = BAD_DXF[case]
    path = drawing(tmp_path / "bad.dxf", add, units=units)
    assert_one_line_exit_2(forcetrace("trace", "--shape", path, "--db", str(tmp_path / "l.db")),
                           mentions=mentions)


@pytest.mark.parametrize("content", [bytes(range(256)) * 16, b"", b"0\nSECTION\n2\nENTITIES\n0\nEOF\n"])
def test_garbage_dxf_is_one_line_exit_2(tmp_path, content):
    path = tmp_path / "garbage.dxf"
    path.write_bytes(content)
    assert_one_line_exit_2(forcetrace("trace", "--shape", str(path), "--db", str(tmp_path / "l.db")))


def test_missing_dxf_and_two_closed_outlines_through_the_cli(tmp_path):
    assert_one_line_exit_2(forcetrace("trace", "--shape", str(tmp_path / "nope.dxf")),
                           mentions="does not exist")
    two = drawing(tmp_path / "two.dxf", lambda m: m.add_circle((0, 0), 10),
                  lambda m: m.add_circle((0, 0), 20, dxfattribs={"layer": "B"}))
    assert_one_line_exit_2(forcetrace("trace", "--shape", two, "--db", str(tmp_path / "l.db")),
                           mentions="--layer")


L_MM = [(0, 0), (24, 0), (24, 10), (12, 10), (12, 20), (0, 20)]
"""A small L (24 x 20 mm, corner at the origin): concave, so the trace turns both ways."""


@pytest.mark.slow
def test_dxf_drawing_traces_like_its_json_twin(tmp_path, capsys):
    """The same outline drawn in DXF (mm, as drawn) and written as JSON (m) gives one contour."""
    from forcetrace.cli import main
    from forcetrace.store import Library

    dxf = drawing(tmp_path / "ell.dxf", lambda m: m.add_lwpolyline(L_MM, close=True))
    twin = tmp_path / "ell.json"
    twin.write_text(json.dumps({"name": "ell", "outline": [[x / 1e3, y / 1e3] for x, y in L_MM]}))
    db = tmp_path / "lib.db"
    for spec in (dxf, str(twin)):
        assert main(["trace", "--shape", spec, "--profile", "ideal", "--db", str(db), "--json"]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.startswith("{")]
    assert [line["closed"] for line in lines] == [True, True]
    with Library.open(db, readonly=True) as library:
        dxf_points, json_points = (library.contour(line["trace_id"]).p_base_m for line in lines)
    assert len(dxf_points) > 100 and dxf_points.shape == json_points.shape
    assert np.abs(dxf_points - json_points).max() < 1e-6  # 1 um: the same contour


def test_a_shallow_arc_is_sized_by_its_extent_not_its_circle(tmp_path):
    # a 60 mm edge written as an arc of radius 21 151 mm over 0.16 degrees (what a noisy
    # straight edge once became): its circle is 42 m across, the arc spans 60 mm
    sweep = 2 * math.asin(30.0 / 21151.0)
    bulge = math.tan(sweep / 4)
    path = drawing(tmp_path / "shallow.dxf", lambda m: m.add_lwpolyline(
        [(0, 0, bulge), (60, 0, 0), (60, 20, 0), (0, 20, 0)], format="xyb", close=True))
    outline = read_dxf_outline(path)
    assert np.ptp(outline.vertices_m, axis=0) == pytest.approx([0.060, 0.020], abs=3e-5)  # sagitta 0.02 mm
    # a large arc is still refused by what it spans
    big = drawing(tmp_path / "big.dxf", lambda m: m.add_lwpolyline(
        [(0, 0, 1.0), (600, 0, 0), (600, 20, 0), (0, 20, 0)], format="xyb", close=True))
    with pytest.raises(ShapeError, match="spanning"):
        read_dxf_outline(big)
