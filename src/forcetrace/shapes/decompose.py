"""Convex decomposition of a simple polygon (MuJoCo collides convex geoms only).

Method: shapely's constrained Delaunay triangulation of the outline (no Steiner points), then
Hertel-Mehlhorn: remove each internal diagonal whose removal keeps both merged pieces convex.
Hertel-Mehlhorn gives at most four times the minimum number of convex pieces; a convex outline
is returned as one piece without triangulating.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Polygon

_REFLEX_TOLERANCE_M = 1e-12
"""A vertex at most this far [m] inside the chord of its neighbours still counts as convex."""

_STRAIGHT_M = 1e-13
"""A vertex this close [m] to the chord of its neighbours is dropped from a piece (straight)."""

_RANDOM_ORDERS = 6
_ORDER_SEED = 0
"""Hertel-Mehlhorn's result depends on the order in which diagonals are tried: try longest
first, shortest first and a few fixed pseudo-random orders, and keep the fewest pieces."""


def bulges_m(vertices: np.ndarray) -> np.ndarray:
    """Signed height of each vertex above the chord joining its two neighbours.

    Args:
        vertices: Polygon vertices, shape (n, 2), first not repeated, in [m].

    Returns:
        shape (n,) in [m]: > 0 where a CCW polygon turns left (convex vertex), < 0 where it
        turns right (reflex vertex), 0 where it goes straight on.
    """
    previous = np.roll(vertices, 1, axis=0)
    following = np.roll(vertices, -1, axis=0)
    incoming, outgoing = vertices - previous, following - vertices
    cross = incoming[:, 0] * outgoing[:, 1] - incoming[:, 1] * outgoing[:, 0]
    chord = np.linalg.norm(following - previous, axis=1)
    return cross / np.where(chord > 0.0, chord, 1.0)


def is_convex(vertices: np.ndarray) -> bool:
    """True when the CCW polygon `vertices` (shape (n, 2), [m]) has no reflex vertex.

    A vertex counts as reflex when it lies more than _REFLEX_TOLERANCE_M (1e-12 m) inside the
    chord of its neighbours.
    """
    return bool(np.all(bulges_m(np.asarray(vertices, dtype=float)) >= -_REFLEX_TOLERANCE_M))


def reflex_count(vertices: np.ndarray) -> int:
    """How many vertices of the CCW polygon `vertices` (shape (n, 2), [m]) are reflex."""
    return int(np.sum(bulges_m(np.asarray(vertices, dtype=float)) < -_REFLEX_TOLERANCE_M))


def convex_pieces(outline: Polygon) -> list[np.ndarray]:
    """Split a simple CCW polygon into few non-overlapping convex pieces covering it exactly.

    Args:
        outline: Simple polygon without holes, exterior CCW, in [m].

    Returns:
        Vertex arrays, each shape (k, 2), CCW, straight-on vertices removed, in [m].
    """
    vertices = np.asarray(outline.exterior.coords)[:-1]
    if is_convex(vertices):
        return [_drop_straight(vertices)]
    triangles = _triangles(outline, vertices)
    diagonals = _diagonals(triangles)
    candidates = [
        _hertel_mehlhorn(triangles, diagonals[order], vertices)
        for order in _orders(diagonals, vertices)
    ]
    pieces = min(candidates, key=len)
    return [_drop_straight(vertices[piece]) for piece in pieces]


def _orders(diagonals: np.ndarray, vertices: np.ndarray) -> list[np.ndarray]:
    """Index orders of the diagonals to try: longest first, shortest first, fixed shuffles."""
    length = np.linalg.norm(vertices[diagonals[:, 0]] - vertices[diagonals[:, 1]], axis=1)
    rng = np.random.default_rng(_ORDER_SEED)
    orders = [np.argsort(-length, kind="stable"), np.argsort(length, kind="stable")]
    return orders + [rng.permutation(len(diagonals)) for _ in range(_RANDOM_ORDERS)]


def _triangles(outline: Polygon, vertices: np.ndarray) -> list[list[int]]:
    """Constrained Delaunay triangles as CCW index triples into `vertices`."""
    triangles = shapely.constrained_delaunay_triangles(outline)
    result = []
    for triangle in shapely.get_parts(triangles):
        corners = np.asarray(triangle.exterior.coords)[:3]
        index = [_vertex_index(vertices, corner) for corner in corners]
        if _signed_area(vertices[index]) < 0.0:
            index.reverse()
        result.append(index)
    return result


def _vertex_index(vertices: np.ndarray, point: np.ndarray) -> int:
    """Index of the outline vertex at `point` (the triangulation adds no new points)."""
    distance = np.abs(vertices - point).max(axis=1)
    index = int(np.argmin(distance))
    if distance[index] > 1e-12:
        raise RuntimeError(f"triangulation produced a point {point} that is not a vertex")
    return index


def _signed_area(xy: np.ndarray) -> float:
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _diagonals(triangles: list[list[int]]) -> np.ndarray:
    """Internal edges (a < b) shared by two triangles, shape (d, 2)."""
    edges = {edge for triangle in triangles for edge in _edges(triangle)}
    shared = sorted((a, b) for (a, b) in edges if a < b and (b, a) in edges)
    return np.array(shared, dtype=int).reshape(-1, 2)


def _hertel_mehlhorn(
    triangles: list[list[int]], diagonals: np.ndarray, vertices: np.ndarray
) -> list[list[int]]:
    """Remove the diagonals in the given order where the merged piece stays convex."""
    owner: dict[tuple[int, int], int] = {}
    for piece_id, piece in enumerate(triangles):
        for edge in _edges(piece):
            owner[edge] = piece_id
    alive = dict(enumerate(triangles))
    for a, b in diagonals.tolist():
        left, right = owner[(a, b)], owner[(b, a)]
        merged = _merge(alive[left], alive[right], a, b)
        if not is_convex(vertices[merged]):
            continue
        del alive[right]
        alive[left] = merged
        for edge in _edges(merged):
            owner[edge] = left
    return list(alive.values())


def _edges(piece: list[int]) -> list[tuple[int, int]]:
    return list(zip(piece, piece[1:] + piece[:1]))


def _merge(first: list[int], second: list[int], a: int, b: int) -> list[int]:
    """Union of two CCW pieces sharing diagonal a->b (in `first`) and b->a (in `second`)."""
    i = first.index(b)
    first_from_b = first[i:] + first[:i]  # b ... a
    j = second.index(a)
    second_from_a = second[j:] + second[:j]  # a ... b
    return first_from_b + second_from_a[1:-1]


def _drop_straight(xy: np.ndarray) -> np.ndarray:
    """Vertices without the ones where the boundary goes straight on."""
    keep = np.abs(bulges_m(xy)) > _STRAIGHT_M
    return np.ascontiguousarray(xy[keep])
