"""Lines and arcs of a traced outline (`forcetrace.store.segments`): a straight edge is one line, an
arc only where a line cannot do, corners sharp, every vertex near the result."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point

from forcetrace.store.segments import SegmentError, fit_lines_arcs, segment_points

BRACKET_8_MM = np.array([[0, 0], [60, 0], [60, 12], [40, 12], [40, 30], [20, 30], [20, 12], [0, 12]], float)
"""An 8-edge bracket (a 60 mm base, a 20 mm boss), in mm."""


def densified(corners: np.ndarray, *, spacing: float = 0.5, noise: float = 0.0, seed: int = 0) -> np.ndarray:
    """Vertices every `spacing` along the closed polygon, with gaussian noise (sigma `noise`)."""
    points = []
    for a, b in zip(corners, np.roll(corners, -1, axis=0)):
        count = max(1, int(math.ceil(np.linalg.norm(b - a) / spacing)))
        points += [a + (b - a) * t for t in np.arange(count) / count]
    xy = np.array(points)
    return xy + np.random.default_rng(seed).normal(0.0, noise, xy.shape)


def chain(segments) -> LineString:
    return LineString(np.vstack([segment_points(s, step_rad=math.radians(0.5)) for s in segments]))


@pytest.mark.parametrize("seed", range(5))
def test_a_noisy_polygon_is_one_line_per_edge_with_sharp_corners(seed):
    # 0.012 mm rms noise, as an improved trace's compensated outline
    segments = fit_lines_arcs(densified(BRACKET_8_MM, noise=0.012, seed=seed), 0.05)
    assert [s.is_arc for s in segments] == [False] * 8
    corners = np.array([s.start for s in segments])
    nearest = [float(np.min(np.linalg.norm(BRACKET_8_MM - c, axis=1))) for c in corners]
    assert max(nearest) < 0.03  # every corner within 0.03 mm of the drawing's


def test_a_long_straight_edge_bowed_within_the_tolerance_is_a_line_not_a_huge_arc():
    # a 60 mm edge bowed by 0.02 mm (an arc of radius 22.5 m): a line is within 0.05 mm
    x = np.linspace(0.0, 60.0, 121)
    bow = 0.02 * (1 - ((x - 30.0) / 30.0) ** 2)
    outline = np.vstack([np.column_stack([x, -bow]), [[60, 20], [0, 20]]])
    segments = fit_lines_arcs(outline, 0.05)
    assert not any(s.is_arc for s in segments) and len(segments) == 4


def test_a_real_arc_is_an_arc_of_its_radius_and_the_rest_lines():
    theta = np.linspace(-math.pi / 2, math.pi / 2, 60)
    arc = np.column_stack([40 + 10 * np.cos(theta), 10 + 10 * np.sin(theta)])
    outline = np.vstack([[[0, 0]], arc, [[0, 20]]])
    noisy = outline + np.random.default_rng(1).normal(0, 0.005, outline.shape)
    segments = fit_lines_arcs(noisy, 0.05)
    arcs = [s for s in segments if s.is_arc]
    assert len(arcs) == 1 and arcs[0].radius == pytest.approx(10.0, abs=0.1)
    assert sum(not s.is_arc for s in segments) == 3
    path = chain(segments)
    assert max(path.distance(Point(p)) for p in noisy) <= 0.05 + 1e-9


def test_no_arc_is_larger_than_twice_the_outline():
    x = np.linspace(0.0, 60.0, 61)
    bow = 0.3 * (1 - ((x - 30.0) / 30.0) ** 2)  # sagitta 0.3 mm over 60 mm: R 1.5 m
    outline = np.vstack([np.column_stack([x, -bow]), [[60, 20], [0, 20]]])
    segments = fit_lines_arcs(outline, 0.05)
    assert all(s.radius <= 2 * 60.3 for s in segments if s.is_arc)
    assert max(chain(segments).distance(Point(p)) for p in outline) <= 0.05 * 2 + 1e-9


def test_a_circle_is_arcs_of_its_radius():
    theta = np.linspace(0, 2 * math.pi, 180, endpoint=False)
    segments = fit_lines_arcs(np.column_stack([25 * np.cos(theta), 25 * np.sin(theta)]), 0.01)
    assert all(s.is_arc for s in segments) and 2 <= len(segments) <= 3
    assert all(s.radius == pytest.approx(25.0, abs=0.01) for s in segments)


@pytest.mark.parametrize("bad", [[[0, 0], [1, 0]], [[0, 0], [1, 0], [math.nan, 1]]])
def test_bad_outlines_are_refused(bad):
    with pytest.raises(SegmentError):
        fit_lines_arcs(np.array(bad, float), 0.05)
    with pytest.raises(SegmentError):
        fit_lines_arcs(BRACKET_8_MM, 0.0)
