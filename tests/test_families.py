"""Part families: seeded, valid, of the kind their name says, and placed within reach."""

from __future__ import annotations

import numpy as np
import pytest

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY
from forcetrace.errors import ShapeError
from forcetrace.shapes import check_reach
from forcetrace.shapes.families import (CONCAVE_FAMILIES, DEFAULT_TABLE_ORIGIN_M, FAMILIES, MAX_SHIFT_M,
                                        PROBE_DIAMETER_M, family_part, placed_part)


@pytest.mark.parametrize("family", FAMILIES)
def test_a_family_part_is_seeded_valid_and_of_its_kind(family):
    for k in range(12):
        shape = family_part(family, np.random.default_rng([7, k]))
        again = family_part(family, np.random.default_rng([7, k]))
        assert np.array_equal(shape.vertices_m, again.vertices_m)  # same seed, same part
        low, high = shape.vertices_m.min(axis=0), shape.vertices_m.max(axis=0)
        assert np.all(high - low >= 0.020) and np.all(high - low <= 0.070)
        assert np.allclose((low + high) / 2, 0.0, atol=1e-12)  # centred on the table origin
        convex = shape.outline.convex_hull.area - shape.outline.area < 1e-9
        assert convex == (family not in CONCAVE_FAMILIES) or family == "star"


def test_stars_have_5_to_40_vertices_and_mostly_concave_corners():
    shapes = [family_part("star", np.random.default_rng(k)) for k in range(40)]
    counts = [len(s.vertices_m) for s in shapes]
    assert min(counts) >= 5 and max(counts) <= 40
    concave = sum(s.outline.convex_hull.area - s.outline.area > 1e-9 for s in shapes)
    assert concave >= 35


@pytest.mark.parametrize("family", ["slot", "bracket-u", "thin-web"])
def test_slots_and_gaps_are_at_least_twice_the_probe_diameter(family):
    for k in range(12):
        shape = family_part(family, np.random.default_rng(k))
        hull = shape.outline.convex_hull
        pockets = hull.difference(shape.outline)
        assert not pockets.is_empty
        for pocket in getattr(pockets, "geoms", [pockets]):
            mouth_m = pocket.intersection(hull.exterior).length  # where the pocket opens
            assert mouth_m >= 2 * PROBE_DIAMETER_M - 1e-9


@pytest.mark.parametrize("family", FAMILIES)
def test_a_placed_part_is_on_the_table_and_within_reach(family):
    rng = np.random.default_rng(3)
    shape = family_part(family, rng)
    placed, placement = placed_part(shape, rng)
    assert max(abs(placement.dx_m), abs(placement.dy_m)) <= MAX_SHIFT_M
    check_reach(placed, DEFAULT_TABLE_ORIGIN_M, PROBE_DIAMETER_M / 2, geometry=DEFAULT_GEOMETRY)  # raises if not
    assert placed.outline.area == pytest.approx(shape.outline.area, rel=1e-9)


def test_an_unknown_family_says_which_are_valid():
    with pytest.raises(ShapeError, match="valid: star, gear"):
        family_part("blob", np.random.default_rng(0))
