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

_COLLINEAR_REL = 1e-12
"""A turn counts as straight when |cross| <= this times the product of the two edge lengths."""


def turns(vertices: np.ndarray) -> np.ndarray:
    """Normalised cross product at each vertex of a closed polygon (sin of the turn angle).

    Args:
        vertices: Polygon vertices, shape (n, 2), first not repeated.

    Returns:
        shape (n,): > 0 for a left (CCW-convex) turn, < 0 for a right turn, ~0 when straight.
    """
    incoming = vertices - np.roll(vertices, 1, axis=0)
    outgoing = np.roll(vertices, -1, axis=0) - vertices
    cross = incoming[:, 0] * outgoing[:, 1] - incoming[:, 1] * outgoing[:, 0]
    scale = np.linalg.norm(incoming, axis=1) * np.linalg.norm(outgoing, axis=1)
    return cross / np.where(scale > 0.0, scale, 1.0)


def is_convex(vertices: np.ndarray) -> bool:
    """True when the CCW polygon `vertices` (shape (n, 2)) has no right turn."""
    return bool(np.all(turns(np.asarray(vertices, dtype=float)) >= -_COLLINEAR_REL))


def convex_pieces(outline: Polygon) -> list[np.ndarray]:
    """Split a simple CCW polygon into few non-overlapping convex pieces covering it exactly.

    Args:
        outline: Simple polygon without holes, exterior CCW, in [m].

    Returns:
        Vertex arrays, each shape (k, 2), CCW, collinear vertices removed, in [m].
    """
    vertices = np.asarray(outline.exterior.coords)[:-1]
    if is_convex(vertices):
        return [_drop_straight(vertices)]
    triangles = _triangles(outline, vertices)
    candidates = [_hertel_mehlhorn(triangles, vertices, order) for order in _ORDERS]
    pieces = min(candidates, key=len)
    return [_drop_straight(vertices[piece]) for piece in pieces]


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


_ORDERS = (-1.0, 1.0)
"""Diagonal orders tried: longest first (-1) and shortest first (+1); the fewer pieces win."""


def _hertel_mehlhorn(
    pieces: list[list[int]], vertices: np.ndarray, order: float
) -> list[list[int]]:
    """Merge pieces across shared diagonals, in order of length, while the union stays convex."""
    owner: dict[tuple[int, int], int] = {}
    for piece_id, piece in enumerate(pieces):
        for edge in _edges(piece):
            owner[edge] = piece_id
    alive = dict(enumerate(pieces))
    diagonals = [(a, b) for (a, b) in owner if (b, a) in owner and a < b]
    diagonals.sort(key=lambda ab: order * np.linalg.norm(vertices[ab[0]] - vertices[ab[1]]))
    for a, b in diagonals:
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
    keep = np.abs(turns(xy)) > _COLLINEAR_REL
    return np.ascontiguousarray(xy[keep])
