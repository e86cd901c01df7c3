"""A traceable object: a prism extruded from a closed 2-D outline, and its validation.

Frames and units: outlines are in [m] in the force-table frame (origin at the table centre,
x along base x, y along base y). The table stands at a position in front of the arm (the
simulator's default table origin is (0.30, 0.0) m in the base frame); `Shape.placed` moves the
outline there.

Limits (checked by `shape_from_outline`): the bounding box is at least `MIN_EXTENT_M` on each
side and at most `MAX_EXTENT_M` on each side, and every vertex lies within `WORKSPACE_HALF_M` of
the table origin in x and in y, so that the object fits the force table and the arm's tracing
workspace (x 0.22-0.38 m, |y| <= 0.08 m around the default table origin).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import ArrayLike
from shapely.geometry import Polygon

from forcetrace.errors import ShapeError

MAX_EXTENT_M = 0.12
"""Largest bounding-box side of an outline [m]: fits the force table and the tracing workspace."""

MAX_VERTICES = 20000
"""Most outline vertices accepted: a 60 mm circle needs about 120 for 0.01 mm chord error;
more only slows the convex decomposition and the simulator down."""

MAX_PART_VERTICES = 2000
"""Most outline vertices of a part a command computes with (the simulated part, whose convex
pieces become MuJoCo meshes every contact test walks; an inspection's nominal): a 120 mm
circle needs about 250 at the readers' 0.005-0.01 mm chord error; 19,500 made `model`, `trace`
and `inspect` run for minutes."""

MIN_EXTENT_M = 0.005
"""Smallest bounding-box side of an outline [m]: below it a 3 mm probe cannot trace a contour."""

WORKSPACE_HALF_M = 0.08
"""Every vertex satisfies |x|, |y| <= this [m] in the table frame (the arm's tracing workspace)."""

DEFAULT_HEIGHT_M = 0.04
"""Prism height above the table top [m]."""

MIN_CLEARANCE_M = 1e-7
"""Smallest distance [m] from a vertex to a non-adjacent edge (shapely's minimum clearance):
an outline with features finer than 0.1 um is degenerate for a 3 mm probe and for collision."""

SIMPLIFY_M = 1e-9
"""Vertices within this distance [m] (1 nm) of the outline without them are dropped (duplicate
and straight-on points), so no convex piece becomes a sliver."""

MAX_HEIGHT_M = 0.15
"""Tallest prism accepted [m]; the arm's tip works a few centimetres above the table."""


@dataclass(frozen=True)
class Shape:
    """A prism on the force table: a name, its exact outline (the ground truth) and a height.

    Attributes:
        name: A short name ("square", a file's stem, ...).
        outline: Exterior counter-clockwise, no holes, in [m] in the force-table frame.
        height_m: Prism height above the table top [m].
    """

    name: str
    outline: Polygon
    height_m: float = DEFAULT_HEIGHT_M
    _pieces: list | None = field(default=None, init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        _check_name(self.name)
        object.__setattr__(self, "name", safe_name(self.name))
        _check_height(self.height_m)
        _check_polygon(self.outline)

    def convex_pieces(self) -> list[np.ndarray]:
        """Convex polygons that together cover the outline exactly and do not overlap.

        A convex outline (circles and ellipses included) is one piece; a concave one is
        triangulated and merged into few convex pieces (Hertel-Mehlhorn).

        Returns:
            Vertex arrays, each shape (k, 2), counter-clockwise, in [m] in the table frame.
        """
        if self._pieces is None:
            from forcetrace.shapes.decompose import convex_pieces

            object.__setattr__(self, "_pieces", convex_pieces(self.outline))
        return [piece.copy() for piece in self._pieces or []]

    def placed(self, table_origin_m: ArrayLike) -> Polygon:
        """The outline in the base frame, with the table frame's origin at `table_origin_m`.

        Args:
            table_origin_m: Table origin in [m] in the base frame, shape (2,) or (3,)
                (a z component is ignored: the outline lies in the xy plane).

        Returns:
            The outline translated into the base frame [m].
        """
        origin = np.asarray(table_origin_m, dtype=float).reshape(-1)
        if origin.size not in (2, 3) or not np.all(np.isfinite(origin)):
            raise ShapeError(f"table origin must be 2 or 3 finite numbers in m, got {origin}")
        return shapely.affinity.translate(self.outline, xoff=origin[0], yoff=origin[1])

    @property
    def vertices_m(self) -> np.ndarray:
        """Outline vertices, shape (n, 2), CCW, first not repeated, in [m] in the table frame."""
        return np.asarray(self.outline.exterior.coords)[:-1].copy()

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:
        """Bounding box (xmin, ymin, xmax, ymax) in [m] in the table frame."""
        x_min, y_min, x_max, y_max = (float(v) for v in self.outline.bounds)
        return x_min, y_min, x_max, y_max

    @property
    def extent_m(self) -> tuple[float, float]:
        """Bounding-box size (along x, along y) in [m]."""
        xmin, ymin, xmax, ymax = self.bounds_m
        return xmax - xmin, ymax - ymin

    @property
    def area_m2(self) -> float:
        """Outline area [m^2]."""
        return float(self.outline.area)

    @property
    def is_convex(self) -> bool:
        """True when the outline is convex (one convex piece)."""
        from forcetrace.shapes.decompose import is_convex

        return is_convex(self.vertices_m)

    def to_json_dict(self) -> dict:
        """The shape as the JSON file format `{"name", "outline", "height_m"}` (metres)."""
        return {
            "name": self.name,
            "outline": self.vertices_m.tolist(),
            "height_m": self.height_m,
        }


def shape_from_outline(
    name: str, points: ArrayLike | Polygon, *, height_m: float = DEFAULT_HEIGHT_M
) -> Shape:
    """Validate a closed outline and make a Shape of it.

    Duplicate consecutive points (and a repeated closing point) are dropped, and so are
    vertices within SIMPLIFY_M (1 nm) of the outline without them; a clockwise outline is
    reoriented counter-clockwise.

    Args:
        name: The shape's name (non-empty).
        points: Outline vertices, shape (n, 2), in [m] in the table frame; or a shapely Polygon.
        height_m: Prism height above the table top [m].

    Returns:
        The validated Shape.

    Raises:
        ShapeError: The outline is not a usable simple polygon; the message says what is valid.
    """
    if isinstance(points, Polygon):
        if len(points.interiors):
            raise ShapeError(_holes_message(len(points.interiors)))
        points = np.asarray(points.exterior.coords) if not points.is_empty else np.empty((0, 2))
    xy = _as_points(points)
    _check_size((*xy.min(axis=0), *xy.max(axis=0)))
    polygon = Polygon(xy)
    _check_simple(polygon)
    polygon = polygon.simplify(SIMPLIFY_M, preserve_topology=True)
    polygon = shapely.geometry.polygon.orient(polygon, sign=1.0)
    return Shape(name=name, outline=polygon, height_m=height_m)


def _holes_message(count: int) -> str:
    return f"outline has {count} hole(s); valid: one closed outline without holes"


def _as_points(points: ArrayLike) -> np.ndarray:
    """Points as a finite (n, 2) float array, consecutive duplicates dropped, n >= 3."""
    try:
        xy = np.asarray(points, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ShapeError(f"outline is not a list of [x, y] numbers in m ({exc})") from None
    if xy.size == 0:
        raise ShapeError("outline has 0 points; valid: at least 3 [x, y] points in m")
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ShapeError(f"outline must have shape (n, 2) of [x, y] in m, got shape {xy.shape}")
    if len(xy) > MAX_VERTICES:
        raise ShapeError(f"outline has {len(xy)} points; valid: at most {MAX_VERTICES}")
    if not np.all(np.isfinite(xy)):
        raise ShapeError("outline has non-finite numbers (nan/inf); valid: finite x, y in m")
    keep = np.any(xy != np.roll(xy, 1, axis=0), axis=1) if len(xy) > 1 else np.ones(len(xy), bool)
    xy = xy[keep]
    if len(xy) < 3:
        raise ShapeError(f"outline has {len(xy)} distinct point(s); valid: at least 3")
    return xy


def _check_simple(polygon: Polygon) -> None:
    """Raise unless the polygon is simple (not self-intersecting) with non-zero area."""
    if polygon.convex_hull.area <= 0.0 or not math.isfinite(polygon.area):
        raise ShapeError("outline has zero area; valid: a closed outline enclosing an area")
    if not polygon.is_valid or polygon.area <= 0.0:
        reason = shapely.is_valid_reason(polygon)
        raise ShapeError(
            f"outline is self-intersecting ({reason}); valid: a simple closed outline"
        )


def _check_polygon(outline: Polygon) -> None:
    """Raise unless `outline` is a valid CCW polygon without holes inside the size limits."""
    if not isinstance(outline, Polygon) or outline.is_empty:
        raise ShapeError(f"outline must be a non-empty shapely Polygon, got {type(outline)}")
    if len(outline.interiors):
        raise ShapeError(_holes_message(len(outline.interiors)))
    _check_size(outline.bounds)
    _check_simple(outline)
    if not outline.exterior.is_ccw:
        raise ShapeError("outline exterior is clockwise; valid: counter-clockwise")
    clearance = shapely.minimum_clearance(outline)
    if clearance < MIN_CLEARANCE_M:
        raise ShapeError(
            f"outline has a vertex {clearance:.3g} m from a non-adjacent edge; valid: features "
            f"at least {MIN_CLEARANCE_M:g} m apart"
        )


def _check_size(bounds: tuple[float, float, float, float]) -> None:
    """Raise unless the bounding box (xmin, ymin, xmax, ymax) [m] is within the limits."""
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    width, depth = xmax - xmin, ymax - ymin
    if max(width, depth) > MAX_EXTENT_M:
        raise ShapeError(
            f"outline is too large ({width * 1e3:.4g} x {depth * 1e3:.4g} mm); valid: at most "
            f"{MAX_EXTENT_M * 1e3:.0f} mm on each side"
        )
    if min(width, depth) < MIN_EXTENT_M:
        raise ShapeError(
            f"outline is too small ({width * 1e3:.3g} x {depth * 1e3:.3g} mm); valid: at least "
            f"{MIN_EXTENT_M * 1e3:.0f} mm on each side"
        )
    reach = max(abs(xmin), abs(xmax), abs(ymin), abs(ymax))
    if reach > WORKSPACE_HALF_M:
        raise ShapeError(
            f"outline reaches {reach * 1e3:.4g} mm from the table origin; valid: every vertex "
            f"within |x|, |y| <= {WORKSPACE_HALF_M * 1e3:.0f} mm (the tracing workspace)"
        )


def _check_name(name: str) -> None:
    if not isinstance(name, str) or not name.strip():
        raise ShapeError(f"shape name must be a non-empty string, got {name!r}")


MAX_NAME_CHARS = 120
"""Longest shape name kept [characters] (a longer one is cut, with "...")."""


def safe_name(name: str) -> str:
    """`name` as every consumer can hold it (MjSpec, SQLite, a terminal, JSON): a lone surrogate
    (from a JSON escape or an undecodable file name) and control characters shown escaped
    ("a\\udc80b"), at most MAX_NAME_CHARS characters."""
    escaped = "".join(c if c.isprintable() and not 0xD800 <= ord(c) <= 0xDFFF
                      else c.encode("unicode_escape").decode("ascii") for c in name)
    return escaped if len(escaped) <= MAX_NAME_CHARS else escaped[:MAX_NAME_CHARS - 3] + "..."


def _check_height(height_m: float) -> None:
    valid = isinstance(height_m, (int, float)) and not isinstance(height_m, bool)
    if not valid or not (0.0 < height_m <= MAX_HEIGHT_M):
        raise ShapeError(
            f"shape height {height_m!r} m is not valid; valid: 0 < height_m <= {MAX_HEIGHT_M} m"
        )


def check_part_detail(vertices: np.ndarray, what: str, *, use: str) -> np.ndarray:
    """`vertices` (shape (n, 2)) if there are at most MAX_PART_VERTICES of them.

    Args:
        vertices: The outline's vertices, shape (n, 2), [m].
        what: The outline, for the message ("shape 'gear'").
        use: Where it is used, for the message ("on the simulated table").

    Raises:
        ShapeError: More than MAX_PART_VERTICES vertices.
    """
    if len(vertices) > MAX_PART_VERTICES:
        raise ShapeError(f"{what} has {len(vertices)} vertices; valid {use}: at most "
                         f"{MAX_PART_VERTICES} (simplify the outline to a chord error of about "
                         "0.01 mm)")
    return vertices
