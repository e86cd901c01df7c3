"""Shapes: the named library, file input (JSON, SVG), validation, convex pieces, random shapes."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon

from forcetrace.errors import ShapeError
from forcetrace.shapes import (
    MAX_EXTENT_M,
    MIN_EXTENT_M,
    RANDOM_KINDS,
    Shape,
    load_shape,
    named_shapes,
    random_shape,
    shape_from_outline,
)
from forcetrace.shapes.decompose import is_convex
from forcetrace.shapes.generate import MIN_NOTCH_M, notch_defect_m
from forcetrace.shapes.jsonfile import shape_from_json_text
from forcetrace.shapes.svg import shape_from_svg_text

AREA_TOL_M2 = 1e-12
"""Union of the convex pieces vs the outline, and pairwise overlaps: symmetric-difference area."""

PROBE_RADIUS_M = 0.003

EXPECTED = ["circle", "ellipse", "l-notch", "rounded-rectangle", "square", "star", "triangle"]


def assert_pieces_tile(shape: Shape) -> list[np.ndarray]:
    """The convex pieces are convex, CCW, cover the outline exactly and do not overlap."""
    pieces = shape.convex_pieces()
    polygons = [Polygon(piece) for piece in pieces]
    for piece, polygon in zip(pieces, polygons):
        assert piece.ndim == 2 and piece.shape[1] == 2 and len(piece) >= 3
        assert polygon.exterior.is_ccw and polygon.is_valid
        assert is_convex(piece)
        assert polygon.convex_hull.area - polygon.area < AREA_TOL_M2
    union = shapely.union_all(polygons)
    assert union.symmetric_difference(shape.outline).area < AREA_TOL_M2
    for first, second in itertools.combinations(polygons, 2):
        assert first.intersection(second).area < AREA_TOL_M2
    return pieces


def test_library_names():
    assert named_shapes() == EXPECTED


@pytest.mark.parametrize("name", EXPECTED)
def test_named_shape_is_valid_ccw_and_in_size(name):
    shape = load_shape(name)
    assert shape.name == name
    assert shape.outline.is_valid and shape.outline.exterior.is_ccw
    assert not shape.outline.interiors
    width, depth = shape.extent_m
    assert 0.040 - 1e-9 <= max(width, depth) <= 0.060 + 1e-9
    assert MIN_EXTENT_M <= min(width, depth) and max(width, depth) <= MAX_EXTENT_M
    centre = np.array(shape.outline.centroid.coords[0])
    assert np.linalg.norm(centre) < 0.01  # centred near the table origin
    assert shape.height_m == pytest.approx(0.04)


@pytest.mark.parametrize("name", EXPECTED)
def test_named_shape_pieces_tile_the_outline(name):
    pieces = assert_pieces_tile(load_shape(name))
    concave = name in ("l-notch", "star")
    assert (len(pieces) > 1) == concave


@pytest.mark.parametrize(
    ("name", "area_m2"),
    [
        ("square", 0.05**2),
        ("circle", math.pi * 0.025**2),
        ("ellipse", math.pi * 0.030 * 0.020),
        ("rounded-rectangle", 0.06 * 0.04 - (4 - math.pi) * 0.008**2),
        ("triangle", math.sqrt(3) / 4 * 0.05**2),
        ("l-notch", 0.05**2 - 0.025**2),
    ],
)
def test_named_shape_area(name, area_m2):
    # a polygon inscribed with chord error < 0.01 mm loses < perimeter * 0.01 mm of area
    shape = load_shape(name)
    assert shape.area_m2 == pytest.approx(area_m2, abs=shape.outline.length * 1e-5)


@pytest.mark.parametrize(
    ("name", "radius_m"), [("circle", (0.025, 0.025)), ("ellipse", (0.03, 0.02))]
)
def test_curves_have_chord_error_below_a_hundredth_mm(name, radius_m):
    shape = load_shape(name)
    t = np.linspace(0.0, 2 * math.pi, 20000)
    true = shapely.points(np.column_stack([radius_m[0] * np.cos(t), radius_m[1] * np.sin(t)]))
    assert shapely.distance(true, shape.outline.exterior).max() < 1e-5
    assert len(shape.convex_pieces()) == 1


def test_star_notches_admit_the_probe():
    """The 3 mm probe ball touches both walls of every notch near its apex."""
    shape = load_shape("star")
    xy = shape.vertices_m
    inner = np.argsort(np.linalg.norm(xy, axis=1))[:5]
    for i in inner:
        to_prev, to_next = xy[i - 1] - xy[i], xy[(i + 1) % len(xy)] - xy[i]
        cos = to_prev @ to_next / (np.linalg.norm(to_prev) * np.linalg.norm(to_next))
        opening_rad = math.acos(cos)  # the notch's opening angle, outside the object
        assert math.degrees(opening_rad) > 110
        contact_m = PROBE_RADIUS_M / math.tan(opening_rad / 2)
        assert contact_m < 0.2 * min(np.linalg.norm(to_prev), np.linalg.norm(to_next))
        apex_gap_m = PROBE_RADIUS_M / math.sin(opening_rad / 2) - PROBE_RADIUS_M
        assert apex_gap_m < 0.5e-3
        # the ground-truth probe-centre path comes that close to the apex
        path = shape.outline.buffer(PROBE_RADIUS_M, quad_segs=64).exterior
        assert path.distance(shapely.Point(xy[i])) == pytest.approx(
            PROBE_RADIUS_M + apex_gap_m, abs=1e-6
        )


def test_placed_moves_the_outline_into_the_base_frame():
    shape = load_shape("square")
    placed = shape.placed((0.30, 0.0, 0.05))
    assert placed.bounds == pytest.approx((0.275, -0.025, 0.325, 0.025))


def test_clockwise_outline_is_reoriented():
    square = [[0, 0], [0, 0.03], [0.03, 0.03], [0.03, 0]]
    shape = shape_from_outline("cw", square)
    assert shape.outline.exterior.is_ccw
    assert shape.area_m2 == pytest.approx(0.03**2)


def test_duplicate_consecutive_points_are_dropped():
    square = [[0, 0], [0, 0], [0.03, 0], [0.03, 0.03], [0.03, 0.03], [0, 0.03], [0, 0]]
    assert len(shape_from_outline("dup", square).vertices_m) == 4


def test_concave_outline_gives_several_pieces_convex_gives_one():
    u_shape = [[0, 0], [0.05, 0], [0.05, 0.04], [0.035, 0.04], [0.035, 0.015],
               [0.015, 0.015], [0.015, 0.04], [0, 0.04]]
    assert len(assert_pieces_tile(shape_from_outline("u", u_shape))) > 1
    hexagon = [[0.02 * math.cos(a), 0.02 * math.sin(a)] for a in np.arange(6) * math.pi / 3]
    assert len(assert_pieces_tile(shape_from_outline("hex", hexagon))) == 1


@pytest.mark.parametrize(
    ("points", "message"),
    [
        ([], "at least 3"),
        ([[0, 0], [0.03, 0]], "at least 3"),
        ([[0, 0], [0.03, 0], [0.03, 0], [0, 0]], "at least 3"),
        ([[0, 0], [0.03, math.nan], [0, 0.03]], "non-finite"),
        ([[0, 0], [0.03, math.inf], [0, 0.03]], "non-finite"),
        ([[0, 0], [0.03, 0.03], [0.03, 0], [0, 0.03]], "self-intersecting"),
        ([[0, 0], [0.01, 0.01], [0.02, 0.02]], "zero area"),
        ([[0, 0], [0.2, 0], [0.2, 0.2], [0, 0.2]], "too large"),
        ([[0, 0], [0.004, 0], [0.004, 0.004], [0, 0.004]], "too small"),
        ([[0.05, 0.05], [0.09, 0.05], [0.09, 0.09], [0.05, 0.09]], "workspace"),
        ([[0, 0], [1, 2, 3], [0, 1]], "not a list"),
        ("abc", "not a list"),
    ],
)
def test_bad_outline_raises_shape_error(points, message):
    with pytest.raises(ShapeError, match=message):
        shape_from_outline("bad", points)


def test_polygon_with_hole_raises():
    ring = Polygon([(0, 0), (0.05, 0), (0.05, 0.05), (0, 0.05)],
                   holes=[[(0.01, 0.01), (0.02, 0.01), (0.02, 0.02)]])
    with pytest.raises(ShapeError, match="hole"):
        shape_from_outline("ring", ring)


def test_bad_height_raises():
    with pytest.raises(ShapeError, match="height"):
        shape_from_outline("h", [[0, 0], [0.03, 0], [0, 0.03]], height_m=-1.0)


def test_unknown_name_lists_the_valid_names():
    with pytest.raises(ShapeError, match="unknown shape 'hexagon'.*circle.*star"):
        load_shape("hexagon")


def test_missing_file_raises(tmp_path):
    with pytest.raises(ShapeError, match="does not exist"):
        load_shape(str(tmp_path / "nothing.json"))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty"),
        ("{not json", "not JSON"),
        ("{}", "empty"),
        ("[1, 2]", "must be an object"),
        ('{"name": "x"}', "exactly one of"),
        ('{"outline": [[0, 0], [0.03, 0]]}', "at least 3"),
        ('{"outline": [[0, 0], [0.03, "a"], [0, 0.03]]}', "finite number"),
        ('{"outline": [[0, 0], [0.03, true], [0, 0.03]]}', "finite number"),
        ('{"outline": [[0, 0], [0.03, 1e999], [0, 0.03]]}', "not finite"),
        ('{"circle": {"radius": -1}}', "positive"),
        ('{"circle": {"r": 0.02}}', "radius"),
        ('{"ellipse": {"a": 0.2, "b": 0.02}}', "too large"),
    ],
)
def test_bad_json_file_raises(tmp_path, text, message):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(ShapeError, match=message):
        load_shape(str(path))


def test_json_file_outline_and_circle(tmp_path):
    path = tmp_path / "tri.json"
    path.write_text(json.dumps({"outline": [[0, 0], [0.04, 0], [0, 0.03]], "height_m": 0.02}))
    shape = load_shape(str(path))
    assert shape.name == "tri" and shape.height_m == 0.02
    assert shape.area_m2 == pytest.approx(0.5 * 0.04 * 0.03)
    path.write_text(json.dumps({"name": "disc", "circle": {"radius": 0.02}}))
    assert load_shape(str(path)).area_m2 == pytest.approx(math.pi * 0.02**2, rel=1e-3)


def test_json_round_trip(tmp_path):
    shape = load_shape("star")
    path = tmp_path / "star-copy.json"
    path.write_text(json.dumps(shape.to_json_dict()))
    again = load_shape(str(path))
    assert again.outline.equals(shape.outline) and again.name == "star"


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda children: st.lists(children, max_size=6)
    | st.dictionaries(
        st.sampled_from(["name", "outline", "circle", "ellipse", "radius", "a", "b", "height_m",
                         "rounded_rectangle", "width", "height", "centre"]) | st.text(max_size=4),
        children,
        max_size=5,
    ),
    max_leaves=30,
)


@settings(max_examples=300, deadline=None)
@given(json_values)
def test_random_json_raises_only_shape_error(value):
    try:
        shape = shape_from_json_text(json.dumps(value), default_name="x")
    except ShapeError:
        return
    assert shape.outline.is_valid


@settings(max_examples=100, deadline=None)
@given(st.text(max_size=60))
def test_random_text_raises_only_shape_error(text):
    with pytest.raises(ShapeError):
        shape_from_json_text(text, default_name="x")


def write_svg(tmp_path, body: str, attributes: str = "") -> str:
    path = tmp_path / "drawing.svg"
    path.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" {attributes}>{body}</svg>')
    return str(path)


def test_svg_square_in_mm(tmp_path):
    path = write_svg(tmp_path, '<path d="M 10 10 L 50 10 L 50 50 L 10 50 Z"/>',
                     'width="100mm" height="100mm" viewBox="0 0 100 100"')
    shape = load_shape(path)
    assert shape.area_m2 == pytest.approx(0.04**2, rel=1e-9)
    assert shape.bounds_m == pytest.approx((-0.02, -0.02, 0.02, 0.02))
    assert shape.name == "drawing"


def test_svg_units_follow_the_viewbox(tmp_path):
    # 1 user unit = 2 cm / 40 = 0.5 mm
    path = write_svg(tmp_path, '<path d="M0 0 H40 V40 H0 Z"/>',
                     'width="2cm" height="2cm" viewBox="0 0 40 40"')
    assert load_shape(path).area_m2 == pytest.approx(0.02**2, rel=1e-9)


def test_svg_without_size_is_in_mm(tmp_path):
    path = write_svg(tmp_path, '<g><path d="M0,0 h30 v20 h-30 z"/></g>')
    assert load_shape(path).extent_m == pytest.approx((0.03, 0.02))


def test_svg_relative_commands_and_arc(tmp_path):
    # a 40 x 20 mm rectangle with a half-disc of radius 10 mm on its right side, relative
    d = "m 0,0 h 40 a 10 10 0 0 1 0 20 h -40 v -20 z"
    shape = load_shape(write_svg(tmp_path, f'<path d="{d}"/>'))
    area = 0.04 * 0.02 + 0.5 * math.pi * 0.01**2
    assert shape.area_m2 == pytest.approx(area, abs=shape.outline.length * 1e-5)
    assert shape.extent_m == pytest.approx((0.05, 0.02), abs=1e-9)
    assert_pieces_tile(shape)


def test_svg_full_circle_from_two_arcs_and_curves(tmp_path):
    d = "M 0 25 A 25 25 0 1 0 50 25 A 25 25 0 1 0 0 25 Z"
    shape = load_shape(write_svg(tmp_path, f'<path d="{d}"/>'))
    assert shape.area_m2 == pytest.approx(math.pi * 0.025**2, abs=shape.outline.length * 1e-5)
    # cubic Bezier quarter circles (kappa = 0.5523) with C, S and compact numbers
    k = 25 * 0.5522847498
    d = (f"M25,0C{25 + k},0 50,{25 - k} 50,25S{25 + k},50 25,50"
         f"S0,{25 + k} 0,25S{25 - k},0 25,0z")
    shape = load_shape(write_svg(tmp_path, f'<path d="{d}"/>'))
    assert shape.area_m2 == pytest.approx(math.pi * 0.025**2, rel=1e-3)
    d = "M0 0Q25 -25 50 0T50 30L0 30z"
    assert load_shape(write_svg(tmp_path, f'<path d="{d}"/>')).area_m2 > 0.05 * 0.03


@pytest.mark.parametrize(
    ("body", "attributes", "message"),
    [
        ('<path d="M0 0 L30 0 L30 30"/>', "", "not closed"),
        ('<path d="M0 0 H30 V30 Z M40 0 H50 V10 Z"/>', "", "subpaths"),
        ('<path d="M0 0 H30 V30 Z"/><path d="M0 0 H30 V30 Z"/>', "", "exactly one"),
        ("", "", "0 <path>"),
        ('<path d="M0 0 H30 V30 Z" transform="scale(2)"/>', "", "transform"),
        ('<path d="M0 0 X30 V30 Z"/>', "", "command"),
        ('<path d="L0 0 H30 V30 Z"/>', "", "start with M"),
        ('<path d="M0 0 H30 V30 Z"/>', 'width="30" height="30"', "unit"),
        ('<rect width="30" height="30"/>', "", "rect"),
    ],
)
def test_bad_svg_raises(tmp_path, body, attributes, message):
    with pytest.raises(ShapeError, match=message):
        load_shape(write_svg(tmp_path, body, attributes))


def test_not_xml_svg_raises(tmp_path):
    path = tmp_path / "bad.svg"
    path.write_text("<svg><path d=")
    with pytest.raises(ShapeError, match="not valid SVG"):
        load_shape(str(path))


@pytest.mark.parametrize("kind", RANDOM_KINDS)
def test_random_shapes_are_valid(kind):
    rng = np.random.default_rng(12345)
    for _ in range(25):
        shape = random_shape(rng, kind=kind)
        sides = np.array(shape.extent_m)
        assert np.all((sides >= 0.035 - 1e-12) & (sides <= 0.060 + 1e-12))
        assert notch_defect_m(shape.outline, MIN_NOTCH_M) < 1e-4
        assert_pieces_tile(shape)


@pytest.mark.parametrize("kind", RANDOM_KINDS)
def test_random_shape_is_deterministic_per_seed(kind):
    first = random_shape(np.random.default_rng(7), kind=kind)
    again = random_shape(np.random.default_rng(7), kind=kind)
    other = random_shape(np.random.default_rng(8), kind=kind)
    assert first.outline.equals_exact(again.outline, 0.0)
    assert not first.outline.equals(other.outline)


def test_random_blobs_include_concave_ones():
    rng = np.random.default_rng(3)
    assert any(not random_shape(rng).is_convex for _ in range(10))


def test_random_shape_rejects_unknown_kind():
    with pytest.raises(ShapeError, match="blob"):
        random_shape(np.random.default_rng(0), kind="spiky")


def test_few_convex_pieces_for_rectilinear_outlines():
    """An L needs 2 pieces, a U 3 and a plus sign 3 (the minimum in each case)."""
    u_shape = [[0, 0], [0.05, 0], [0.05, 0.04], [0.035, 0.04], [0.035, 0.015],
               [0.015, 0.015], [0.015, 0.04], [0, 0.04]]
    plus = np.array([[-1, -3], [1, -3], [1, -1], [3, -1], [3, 1], [1, 1], [1, 3], [-1, 3],
                     [-1, 1], [-3, 1], [-3, -1], [-1, -1]]) * 0.008
    assert len(load_shape("l-notch").convex_pieces()) == 2
    assert len(shape_from_outline("u", u_shape).convex_pieces()) == 3
    assert len(assert_pieces_tile(shape_from_outline("plus", plus))) == 3


def test_huge_coordinates_say_too_large():
    with pytest.raises(ShapeError, match="too large"):
        shape_from_outline("big", [[0, 0], [1e200, 0], [0, 1e200]])


svg_tokens = st.sampled_from(list("MmLlHhVvCcSsQqTtAaZz") + [" ", ",", "-", ".", "e", "0", "1"])
svg_numbers = st.floats(min_value=-100, max_value=100).map(lambda v: f"{v:g}")


@settings(max_examples=300, deadline=None)
@given(st.lists(svg_tokens | svg_numbers, max_size=40))
def test_random_svg_path_raises_only_shape_error(tokens):
    assert_shape_or_shape_error(f"M 0 0 {' '.join(tokens)}")


def assert_shape_or_shape_error(d: str) -> None:
    """Path data `d` either gives a valid shape whose pieces tile it, or raises ShapeError."""
    svg = f'<svg xmlns="http://www.w3.org/2000/svg"><path d="{d}"/></svg>'
    try:
        shape = shape_from_svg_text(svg, name="x")
    except ShapeError:
        return
    assert shape.outline.is_valid and shape.outline.exterior.is_ccw
    assert_pieces_tile(shape)


_ARGS = {"L": 2, "H": 1, "V": 1, "C": 6, "S": 4, "Q": 4, "T": 2, "A": 7}
coordinate = st.sampled_from([0.0, 1e-9, 1e-300, 40.0]) | st.floats(min_value=-60, max_value=60)


@st.composite
def well_formed_paths(draw):
    parts = [f"M {draw(coordinate):g} {draw(coordinate):g}"]
    for _ in range(draw(st.integers(1, 6))):
        letter = draw(st.sampled_from(sorted(_ARGS)))
        values = [draw(coordinate) for _ in range(_ARGS[letter])]
        if letter == "A":
            values[3:5] = [draw(st.integers(0, 1)), draw(st.integers(0, 1))]
        command = letter.lower() if draw(st.booleans()) else letter
        parts.append(command + " " + " ".join(f"{v:g}" for v in values))
    return " ".join(parts) + " Z"


@settings(max_examples=300, deadline=None)
@given(well_formed_paths())
def test_well_formed_svg_path_gives_a_shape_or_shape_error(d):
    assert_shape_or_shape_error(d)


def test_circle_and_ellipse_centre_and_angle_are_honoured():
    """"centre" (or "center") moves the outline; "angle_deg" turns an ellipse about its centre:
    the bounds of a 30x20 mm ellipse turned 90 degrees are 20x30 mm, within 0.1 mm."""
    from forcetrace.shapes.jsonfile import shape_from_json_dict

    for key in ("centre", "center"):
        shape = shape_from_json_dict({"circle": {"radius": 0.02, key: [0.01, -0.005]}}, default_name="c")
        low_x, low_y, high_x, high_y = shape.outline.bounds
        assert np.allclose([(low_x + high_x) / 2, (low_y + high_y) / 2], [0.01, -0.005], atol=1e-6)
    turned = shape_from_json_dict({"ellipse": {"a": 0.03, "b": 0.02, "centre": [0.005, 0.0],
                                               "angle_deg": 90}}, default_name="e")
    low_x, low_y, high_x, high_y = turned.outline.bounds
    assert np.allclose([high_x - low_x, high_y - low_y], [0.04, 0.06], atol=1e-4)
    assert np.isclose((low_x + high_x) / 2, 0.005, atol=1e-6)


@pytest.mark.parametrize("document, word", [
    ({"circle": {"radius": 0.02, "centr": [0, 0]}}, "centr"),
    ({"ellipse": {"a": 0.03, "b": 0.02, "angle": 30}}, "angle"),
    ({"circle": {"radius": 0.02}, "heigth_m": 0.03}, "heigth_m"),
    ({"circle": {"radius": 0.02, "centre": [0, 0], "center": [0, 0]}}, "both"),
])
def test_unknown_or_doubled_keys_are_refused_naming_the_valid_ones(document, word):
    from forcetrace.shapes.jsonfile import shape_from_json_dict

    with pytest.raises(ShapeError, match=word) as caught:
        shape_from_json_dict(document, default_name="x")
    assert "\n" not in str(caught.value)
