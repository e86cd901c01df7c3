"""Families of parts a user would bring, drawn at random: for benchmarks, tests and environments.

    shape = family_part("gear", rng)                       # centred on the table origin
    placed, placement = placed_part(shape, rng)            # at a random reachable placement

Each family (`FAMILIES`) draws its dimensions from ``rng`` (an explicit `np.random.Generator`,
so the same seed gives the same part), in [m] in the force-table frame, centred on the table
origin, 25-70 mm across:

    star        star-shaped polygon, 5-40 vertices at jittered angles; each vertex's radius is
                random, so concave corners come where they fall (sharp ones included)
    gear        8-20 trapezoidal teeth: depth 2-5 mm, flank angle 0-30 deg from radial
    cross       plus shape, arms 10-22 mm wide, each arm its own length
    bracket-l, bracket-t, bracket-u
                L, T and U sections 8-16 mm thick; the U's gap is 12-25 mm (at least twice
                the probe diameter)
    slot        a block with a straight slot cut in from one side, 12-20 mm wide (down to twice
                the 6 mm probe diameter) and 8-20 mm deep
    ellipse     semi-axes 12-30 mm
    rounded-rectangle
                20-60 mm sides, corner radius 1-10 mm
    d-shape     a half disc on a rectangle (flat side and two corners)
    thin-web    an I section: two flanges joined by a web 4-8 mm thin, flange gaps >= 12 mm

A placement (`random_placement`) turns the part by a random angle about the table origin and
shifts it by up to 30 mm, keeping it on the table and the probe path within the arm's reach
(`forcetrace.shapes.placement.check_reach`). The generated outline is the simulated part's truth:
nothing that moves the arm may read it.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike
from shapely.geometry import Polygon, box
from shapely.ops import unary_union

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, ArmGeometry
from forcetrace.errors import ShapeError
from forcetrace.shapes.placement import Placement, check_reach, place
from forcetrace.shapes.primitives import (CHORD_TOLERANCE_M, arc_segments, ellipse_outline,
                                          rounded_rectangle_outline)
from forcetrace.shapes.shape import Shape, shape_from_outline

DEFAULT_TABLE_ORIGIN_M = (0.30, 0.0)
"""The simulated force table's origin in the base frame [m] (`forcetrace.sim`'s default)."""

PROBE_DIAMETER_M = 0.006
"""The default probe ball's diameter [m]: slots and gaps are at least twice this wide."""

MAX_SHIFT_M = 0.03
"""Largest shift of a random placement along x and along y [m]."""

_ATTEMPTS = 200


def _star(rng: np.random.Generator) -> np.ndarray:
    n = int(rng.integers(5, 41))
    r0 = rng.uniform(0.016, 0.028)
    spacing = 2 * math.pi / n
    theta = np.arange(n) * spacing + rng.uniform(-0.3, 0.3, n) * spacing + rng.uniform(0, 2 * math.pi)
    radius = r0 * rng.uniform(0.55, 1.15, n)
    return np.column_stack([radius * np.cos(theta), radius * np.sin(theta)])


def _gear(rng: np.random.Generator) -> np.ndarray:
    teeth = int(rng.integers(8, 21))
    root = rng.uniform(0.015, 0.026)
    depth = rng.uniform(0.002, 0.005)
    flank = math.radians(rng.uniform(0.0, 30.0))
    pitch = 2 * math.pi / teeth
    half_root = 0.25 * pitch  # half the tooth's angular width at the root
    # the flank leans by `flank` from radial: the tip is narrower by depth * tan(flank) each side
    half_tip = max(half_root - depth * math.tan(flank) / (root + depth), 0.05 * pitch)
    points = []
    for k in range(teeth):
        c = k * pitch
        for angle, r in ((c - half_root, root), (c - half_tip, root + depth),
                         (c + half_tip, root + depth), (c + half_root, root)):
            points.append((r * math.cos(angle), r * math.sin(angle)))
    return np.array(points)


def _cross(rng: np.random.Generator) -> Polygon:
    w = rng.uniform(0.010, 0.022) / 2
    east, north, west, south = rng.uniform(0.014, 0.030, 4)
    return unary_union([box(-west, -w, east, w), box(-w, -south, w, north)])


def _thickness(rng: np.random.Generator) -> float:
    return float(rng.uniform(0.008, 0.016))


def _bracket_l(rng: np.random.Generator) -> Polygon:
    t, a, b = _thickness(rng), rng.uniform(0.030, 0.060), rng.uniform(0.030, 0.060)
    return unary_union([box(0, 0, a, t), box(0, 0, t, b)])


def _bracket_t(rng: np.random.Generator) -> Polygon:
    t, a, b = _thickness(rng), rng.uniform(0.030, 0.060), rng.uniform(0.025, 0.050)
    return unary_union([box(-a / 2, b - t, a / 2, b), box(-t / 2, 0, t / 2, b)])


def _bracket_u(rng: np.random.Generator) -> Polygon:
    t, gap, depth = _thickness(rng), rng.uniform(2 * PROBE_DIAMETER_M, 0.025), rng.uniform(0.015, 0.040)
    width = gap + 2 * t
    return unary_union([box(0, 0, width, t), box(0, 0, t, t + depth), box(width - t, 0, width, t + depth)])


def _slot(rng: np.random.Generator) -> Polygon:
    width, height = rng.uniform(0.030, 0.060), rng.uniform(0.025, 0.045)
    slot_w = rng.uniform(2 * PROBE_DIAMETER_M, 0.020)
    slot_d = rng.uniform(0.008, min(0.020, height - 0.008))
    x0 = rng.uniform(-width / 2 + 0.006 + slot_w / 2, width / 2 - 0.006 - slot_w / 2)
    return box(-width / 2, -height / 2, width / 2, height / 2).difference(
        box(x0 - slot_w / 2, height / 2 - slot_d, x0 + slot_w / 2, height / 2 + 0.001))


def _ellipse(rng: np.random.Generator) -> np.ndarray:
    return ellipse_outline(rng.uniform(0.012, 0.030), rng.uniform(0.012, 0.030))


def _rounded_rectangle(rng: np.random.Generator) -> np.ndarray:
    w, h = rng.uniform(0.020, 0.060), rng.uniform(0.020, 0.060)
    return rounded_rectangle_outline(w, h, rng.uniform(0.001, min(0.010, w / 2, h / 2)))


def _d_shape(rng: np.random.Generator) -> np.ndarray:
    r, length = rng.uniform(0.012, 0.025), rng.uniform(0.008, 0.025)
    n = int(arc_segments(r, math.pi, CHORD_TOLERANCE_M))
    phi = np.linspace(-math.pi / 2, math.pi / 2, n + 1)
    arc = np.column_stack([length + r * np.cos(phi), r * np.sin(phi)])
    return np.vstack([arc, [[0.0, r], [0.0, -r]]])


def _thin_web(rng: np.random.Generator) -> Polygon:
    flange_w, flange_t = rng.uniform(0.025, 0.050), rng.uniform(0.005, 0.010)
    web_t, web_l = rng.uniform(0.004, 0.008), rng.uniform(2 * PROBE_DIAMETER_M, 0.035)
    top = flange_t + web_l
    return unary_union([box(-flange_w / 2, 0, flange_w / 2, flange_t),
                        box(-web_t / 2, 0, web_t / 2, top + flange_t),
                        box(-flange_w / 2, top, flange_w / 2, top + flange_t)])


_DRAW: dict[str, Callable[[np.random.Generator], np.ndarray | Polygon]] = {
    "star": _star, "gear": _gear, "cross": _cross, "bracket-l": _bracket_l,
    "bracket-t": _bracket_t, "bracket-u": _bracket_u, "slot": _slot, "ellipse": _ellipse,
    "rounded-rectangle": _rounded_rectangle, "d-shape": _d_shape, "thin-web": _thin_web,
}

FAMILIES: tuple[str, ...] = tuple(_DRAW)
"""The family names `family_part` accepts (see the module doc)."""

CONCAVE_FAMILIES: tuple[str, ...] = ("star", "gear", "cross", "bracket-l", "bracket-t",
                                     "bracket-u", "slot", "thin-web")
"""Families whose parts have concave corners (the rest are convex)."""


def family_part(family: str, rng: np.random.Generator, *, name: str | None = None) -> Shape:
    """A random part of `family`, centred on the table origin (bounding box centre).

    Args:
        family: One of FAMILIES.
        rng: The random generator (consumed; the same state gives the same part).
        name: The shape's name; default the family's.

    Returns:
        A validated Shape, outline in [m] in the table frame, before any placement.

    Raises:
        ShapeError: `family` is not one of FAMILIES.
    """
    if family not in _DRAW:
        raise ShapeError(f"part family {family!r} is not valid; valid: {', '.join(FAMILIES)}")
    for _ in range(_ATTEMPTS):
        drawn = _DRAW[family](rng)
        xy = _outline_xy(drawn)
        if xy is None:
            continue
        low, high = xy.min(axis=0), xy.max(axis=0)
        try:
            return shape_from_outline(name or family, xy - (low + high) / 2)
        except ShapeError:
            continue
    raise ShapeError(f"no valid {family} part in {_ATTEMPTS} draws")


def _outline_xy(drawn: np.ndarray | Polygon) -> np.ndarray | None:
    """The exterior of a drawn polygon as (n, 2) vertices, or None if it is not one simple polygon."""
    polygon = drawn if isinstance(drawn, Polygon) else Polygon(drawn)
    if not isinstance(polygon, Polygon) or not polygon.is_valid or polygon.interiors:
        return None
    return np.asarray(polygon.exterior.coords)[:-1]


def random_placement(shape: Shape, rng: np.random.Generator, *,
                     table_origin_m: ArrayLike = DEFAULT_TABLE_ORIGIN_M,
                     probe_radius_m: float = PROBE_DIAMETER_M / 2,
                     geometry: ArmGeometry = DEFAULT_GEOMETRY) -> Placement:
    """A random placement of `shape` (turned 0-360 deg, shifted up to MAX_SHIFT_M in x and y)
    that keeps it on the table and its probe path within the arm's reach.

    Args:
        shape: The part, in the table frame.
        rng: The random generator (consumed).
        table_origin_m: Force-table origin in the base frame, (2,) [m].
        probe_radius_m: Probe ball radius [m] (the reach check's offset).
        geometry: The arm's nominal geometry (the reach check).

    Raises:
        ShapeError: no reachable placement in 200 draws.
    """
    for _ in range(_ATTEMPTS):
        dx, dy = (round(float(v), 4) for v in rng.uniform(-MAX_SHIFT_M, MAX_SHIFT_M, 2))
        placement = Placement(dx, dy, round(float(rng.uniform(0.0, 360.0)), 1))
        try:
            check_reach(place(shape, placement), table_origin_m, probe_radius_m, geometry=geometry)
        except ShapeError:
            continue
        return placement
    raise ShapeError(f"no reachable placement of {shape.name} in {_ATTEMPTS} draws")


def placed_part(shape: Shape, rng: np.random.Generator, *,
                table_origin_m: ArrayLike = DEFAULT_TABLE_ORIGIN_M,
                probe_radius_m: float = PROBE_DIAMETER_M / 2,
                geometry: ArmGeometry = DEFAULT_GEOMETRY) -> tuple[Shape, Placement]:
    """`shape` at a `random_placement` (arguments as there): (placed shape, placement)."""
    placement = random_placement(shape, rng, table_origin_m=table_origin_m,
                                 probe_radius_m=probe_radius_m, geometry=geometry)
    return place(shape, placement), placement
