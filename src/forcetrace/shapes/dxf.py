"""DXF input: one closed outline from a CAD drawing's modelspace, read with `ezdxf`.

Entities read: a closed LWPOLYLINE or 2-D POLYLINE (bulges are arcs), a CIRCLE, a full ELLIPSE
or a closed SPLINE, flattened with a chord error below `FLATTEN_M` (0.005 mm).

Block references (INSERT) count as the entities they draw, placed as the reference places them
(what a block draws on layer 0 is on the reference's layer, as in CAD).

Which entity: with ``layer`` the first closed one on that layer (modelspace order, layer names
compared case-insensitively as CAD does); without, the only closed one in the modelspace (two
or more: name one with ``--layer``). Open outlines, 3-D entities (3-D polylines, meshes, faces,
solids, curves off the xy plane) and everything else are one-line errors.

Units: ``$INSUNITS`` gives the drawing unit (1 in, 2 ft, 4 mm, 5 cm, 6 m, 8 microinch, 9 mil,
10 yd, 13 um, 14 dm); absent, or 0 (unitless), the drawing is read in millimetres. Other codes
(miles, kilometres, light years, ...) are refused.

Placement: coordinates are taken as drawn, in the force-table frame (x along base x, y along
base y): a drawing whose origin is its corner sits with that corner at the table origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from forcetrace.errors import ShapeError
from forcetrace.shapes.shape import MAX_EXTENT_M, MAX_VERTICES, Shape, shape_from_outline

FLATTEN_M = 5e-6
"""Largest distance between a flattened curve and its chords [m] (0.005 mm)."""

UNIT_M = {0: 1e-3, 1: 0.0254, 2: 0.3048, 4: 1e-3, 5: 1e-2, 6: 1.0, 8: 0.0254e-6, 9: 0.0254e-3,
          10: 0.9144, 13: 1e-6, 14: 0.1}
"""Metres per drawing unit for each accepted ``$INSUNITS`` code (0 = unitless: read as mm)."""

UNIT_NAMES = {0: "unitless (read as mm)", 1: "in", 2: "ft", 4: "mm", 5: "cm", 6: "m",
              8: "microinch", 9: "mil", 10: "yd", 13: "um", 14: "dm"}

CURVES = ("LWPOLYLINE", "POLYLINE", "CIRCLE", "ELLIPSE", "SPLINE")
"""Entity types that can be an outline."""

SOLIDS_3D = ("3DFACE", "3DSOLID", "MESH", "BODY", "REGION", "SURFACE", "EXTRUDEDSURFACE",
             "LOFTEDSURFACE", "REVOLVEDSURFACE", "SWEPTSURFACE", "PLANESURFACE", "POLYFACE")
"""Entity types that are 3-D by nature."""

MAX_BLOCK_DEPTH = 4
"""Block references (INSERT) are followed this many levels deep."""

MAX_ENTITIES = 20_000
"""Most entities read from a drawing, a block reference (INSERT, or a MINSERT array) counted as
everything it draws: a few kB of nested blocks can draw millions ("a DXF bomb"), refused before
one is expanded."""

MAX_DXF_FILE_BYTES = 8 << 20
"""Largest DXF file read [bytes] (a part drawing with its title block is well under 1 MB)."""

_CLOSE_FRACTION = 1e-6
"""A curve is closed when its ends meet within this fraction of its size."""

_VALID = ("valid: a closed LWPOLYLINE, 2-D POLYLINE, CIRCLE, ELLIPSE or SPLINE in the xy plane "
          "of the modelspace")


@dataclass(frozen=True)
class DxfOutline:
    """The outline found in a drawing.

    Attributes:
        vertices_m: Flattened outline, shape (n, 2), first point not repeated, in [m] as drawn.
        entity: Its DXF type ("LWPOLYLINE", "CIRCLE", ...).
        layer: Its layer name.
        units: The drawing unit's name ("mm", "in", ...).
    """

    vertices_m: np.ndarray
    entity: str
    layer: str
    units: str


def shape_from_dxf_file(path: str | Path, *, name: str | None = None,
                        layer: str | None = None) -> Shape:
    """Read a DXF file's outline as a Shape (coordinates as drawn, in the table frame).

    Args:
        path: The .dxf file (ASCII or binary DXF).
        name: The shape's name (default: the file's stem).
        layer: Take the first closed entity on this layer; None: the only closed one.

    Returns:
        The validated Shape, outline in [m].

    Raises:
        ShapeError: Not a readable DXF file, no (or no single) closed outline, an open or 3-D
            entity, unknown units, or an outline the Shape checks refuse.
    """
    outline = read_dxf_outline(path, layer=layer)
    return shape_from_outline(name or Path(path).stem, outline.vertices_m)


def read_dxf_outline(path: str | Path, *, layer: str | None = None) -> DxfOutline:
    """The closed outline of a DXF drawing, in [m] as drawn (see the module docstring).

    Raises:
        ShapeError: As for `shape_from_dxf_file`.
    """
    where = str(path)
    doc = _read(where)
    scale_m = _unit_m(doc, where)
    entities = list(doc.modelspace())
    _check_budget(entities, where)
    entity = _choose(_exploded(entities, where), layer=layer, where=where)
    xyz = _flattened(entity, scale_m, where)
    return DxfOutline(vertices_m=xyz[:, :2] * scale_m, entity=entity.dxftype(),
                      layer=str(entity.dxf.layer), units=UNIT_NAMES[_units_code(doc)])


def _read(where: str) -> Any:
    """The ezdxf document, or a one-line ShapeError."""
    import ezdxf

    from forcetrace.shapes.filecheck import check_shape_file

    check_shape_file(where, max_bytes=MAX_DXF_FILE_BYTES, kind="DXF")
    try:
        return ezdxf.readfile(where)
    except ezdxf.DXFError as error:
        raise ShapeError(f"DXF file {where!r} is invalid or corrupt ({_one_line(error)})") from None
    except (OSError, UnicodeError, ValueError, TypeError, KeyError, IndexError) as error:
        raise ShapeError(f"{where!r} is not a readable DXF file ({_one_line(error)}); valid: an "
                         "ASCII or binary DXF drawing") from None


def _units_code(doc: Any) -> int:
    value = doc.header.get("$INSUNITS", 0)
    return value if isinstance(value, int) and not isinstance(value, bool) else -1


def _unit_m(doc: Any, where: str) -> float:
    code = _units_code(doc)
    if code not in UNIT_M:
        raw = doc.header.get("$INSUNITS")
        known = ", ".join(f"{c} {n}" for c, n in UNIT_NAMES.items() if c)
        raise ShapeError(f"DXF file {where!r} has $INSUNITS {raw!r}, not a unit a part is drawn in; "
                         f"valid: absent (mm) or one of {known}")
    return UNIT_M[code]


def _exploded(entities: list[Any], where: str, depth: int = 0) -> list[Any]:
    """Modelspace entities with block references (INSERT) replaced by what they draw, in WCS
    (nested up to MAX_BLOCK_DEPTH levels)."""
    out: list[Any] = []
    for entity in entities:
        if entity.dxftype() != "INSERT":
            out.append(entity)
            continue
        if depth >= MAX_BLOCK_DEPTH:
            raise ShapeError(f"DXF file {where!r} nests blocks deeper than {MAX_BLOCK_DEPTH} levels")
        try:
            parts = list(entity.virtual_entities())
        except Exception as error:  # ezdxf raises many kinds for a bad block reference
            raise ShapeError(f"DXF file {where!r}: block {entity.dxf.get('name', '?')!r} cannot be "
                             f"read ({_one_line(error)})") from None
        for part in parts:  # as in CAD: what a block draws on layer 0 takes the reference's layer
            if str(part.dxf.get("layer", "0")) == "0":
                part.dxf.layer = entity.dxf.layer
        out.extend(_exploded(parts, where, depth + 1))
    return out


def _check_budget(entities: list[Any], where: str) -> None:
    """Refuse a drawing that draws more than MAX_ENTITIES entities, block references counted as
    what they draw (counted from the block definitions, before anything is expanded)."""
    drawn: dict[str, int] = {}

    def count(items: Any, depth: int) -> int:
        total = 0
        for entity in items:
            total += _references(entity) * block(entity, depth) if entity.dxftype() == "INSERT" else 1
            if total > MAX_ENTITIES:
                break
        return total

    def block(reference: Any, depth: int) -> int:
        name = str(reference.dxf.get("name", ""))
        if name not in drawn:
            if depth >= MAX_BLOCK_DEPTH:
                raise ShapeError(f"DXF file {where!r} nests blocks deeper than {MAX_BLOCK_DEPTH} levels")
            layout = reference.block()
            drawn[name] = 0 if layout is None else count(layout, depth + 1)
        return drawn[name]

    total = count(entities, 0)
    if total > MAX_ENTITIES:
        raise ShapeError(f"DXF file {where!r} draws more than {MAX_ENTITIES} entities (block "
                         "references counted as what they draw); valid: a drawing of one part, "
                         f"at most {MAX_ENTITIES} entities")


def _references(insert: Any) -> int:
    """How many copies a block reference draws (a MINSERT array: rows x columns)."""
    try:
        return max(1, int(insert.dxf.get("row_count", 1))) * max(1, int(insert.dxf.get("column_count", 1)))
    except (TypeError, ValueError, OverflowError):
        return 1


def _choose(entities: list[Any], *, layer: str | None, where: str) -> Any:
    """The entity to read: first closed one on `layer`, or the only closed one."""
    if layer is not None:
        entities = [e for e in entities if str(e.dxf.layer).casefold() == layer.casefold()]
        if not entities:
            raise ShapeError(f"DXF file {where!r} has nothing on layer {layer!r}; valid: a layer "
                             f"holding a closed outline")
    curves = [e for e in entities if e.dxftype() in CURVES]
    closed = [e for e in curves if _is_closed(e)]
    if layer is not None and closed:
        return closed[0]
    if len(closed) == 1:
        return closed[0]
    if len(closed) > 1:
        layers = sorted({str(e.dxf.layer) for e in closed})
        raise ShapeError(f"DXF file {where!r} has {len(closed)} closed outlines (layers "
                         f"{', '.join(layers)}); valid: exactly one, or name its layer with --layer")
    raise ShapeError(_nothing_closed(entities, curves, where, layer))


def _nothing_closed(entities: list[Any], curves: list[Any], where: str, layer: str | None) -> str:
    on = f" on layer {layer!r}" if layer is not None else ""
    solids = [e.dxftype() for e in entities if e.dxftype() in SOLIDS_3D]
    if curves:
        first = curves[0]
        return (f"DXF file {where!r}: the {first.dxftype()} on layer {first.dxf.layer!r} is open; "
                f"{_VALID}")
    if solids:
        return f"DXF file {where!r} has only 3-D entities{on} ({solids[0]}); {_VALID}"
    kinds = sorted({e.dxftype() for e in entities})
    found = f" (found {', '.join(kinds[:5])})" if kinds else " (it is empty)"
    return f"DXF file {where!r} has no closed outline{on}{found}; {_VALID}"


def _is_closed(entity: Any) -> bool:
    """True when the entity's own data say it is closed (flags, full ellipse, ends meeting)."""
    kind = entity.dxftype()
    if kind == "CIRCLE":
        return True
    if kind == "LWPOLYLINE":
        return bool(entity.closed) or _ends_meet(np.asarray(entity.get_points("xy"), float))
    if kind == "POLYLINE":
        if entity.is_poly_face_mesh or entity.is_polygon_mesh:
            return True  # closed, but 3-D: refused when read
        return bool(entity.is_closed) or _ends_meet(np.array([v.dxf.location for v in entity.vertices], float))
    if kind == "ELLIPSE":
        span = (entity.dxf.end_param - entity.dxf.start_param) % (2 * math.pi)
        return math.isclose(span, 0.0, abs_tol=1e-9) or math.isclose(span, 2 * math.pi, abs_tol=1e-9)
    if kind == "SPLINE":
        points = entity.control_points if len(entity.control_points) else entity.fit_points
        return bool(entity.closed) or _ends_meet(np.asarray(points, float))
    return False


def _ends_meet(points: np.ndarray) -> bool:
    if len(points) < 3:
        return False
    size = float(np.max(np.ptp(points, axis=0)))
    return bool(np.linalg.norm(points[0] - points[-1]) <= max(size * _CLOSE_FRACTION, 1e-12))


def _flattened(entity: Any, scale_m: float, where: str) -> np.ndarray:
    """The entity as a closed chain of WCS points (n, 3) in drawing units, last not repeated.

    Lines keep their end points; arcs, circles and ellipses are flattened on the exact curve
    (ezdxf's construction tools, not a Bezier approximation), splines on the B-spline.
    """
    label = f"the {entity.dxftype()} on layer {entity.dxf.layer!r} of {where!r}"
    _refuse_3d_kind(entity, label)
    sagitta = FLATTEN_M / scale_m
    try:
        pieces = _pieces(entity, label)
        for piece in pieces:
            _check_size(piece, scale_m, label)
        points = _chain([_piece_points(piece, sagitta) for piece in pieces])
    except ShapeError:
        raise
    except (TypeError, ValueError, ZeroDivisionError, IndexError, ArithmeticError) as error:
        raise ShapeError(f"{label} cannot be read ({_one_line(error)}); {_VALID}") from None
    if len(points) < 4 or not np.all(np.isfinite(points)):
        raise ShapeError(f"{label} has too few or non-finite points; {_VALID}")
    _refuse_off_plane(points, label)
    if not _ends_meet(points):
        raise ShapeError(f"{label} is open (its ends are "
                         f"{np.linalg.norm(points[0] - points[-1]) * scale_m * 1e3:.3g} mm apart); "
                         f"{_VALID}")
    return points[:-1]


def _pieces(entity: Any, label: str) -> list[Any]:
    """Polylines as their LINE and ARC segments (bulges are arcs); other curves as themselves."""
    if entity.dxftype() not in ("LWPOLYLINE", "POLYLINE"):
        return [entity]
    count = len(entity) if entity.dxftype() == "LWPOLYLINE" else len(entity.vertices)
    if count > MAX_VERTICES:
        raise ShapeError(f"{label} has {count} vertices; valid: at most {MAX_VERTICES}")
    return list(entity.virtual_entities())


def _check_size(piece: Any, scale_m: float, label: str) -> None:
    """Refuse, before flattening, a curve far too large to be an outline (a huge bulge or radius)."""
    kind = piece.dxftype()
    if kind == "ARC":
        size = _arc_extent(piece)
    elif kind == "CIRCLE":
        size = 2 * abs(float(piece.dxf.radius))
    elif kind == "ELLIPSE":
        size = 2 * float(np.linalg.norm(piece.dxf.major_axis))
    elif kind == "SPLINE":
        control = np.asarray(piece.control_points if len(piece.control_points) else piece.fit_points, float)
        if len(control) > MAX_VERTICES:
            raise ShapeError(f"{label} has {len(control)} control points; valid: at most {MAX_VERTICES}")
        size = float(np.max(np.ptp(control[:, :2], axis=0))) if len(control) else 0.0
    else:
        return
    if not math.isfinite(size) or size * scale_m > MAX_EXTENT_M:
        raise ShapeError(f"{label} is too large (a curve spanning {size * scale_m * 1e3:.4g} mm); valid: at most "
                         f"{MAX_EXTENT_M * 1e3:.0f} mm on each side (check $INSUNITS)")


def _arc_extent(arc: Any) -> float:
    """The larger side of an ARC's bounding box, in drawing units: what it spans, not its
    circle's diameter (a shallow arc of a large radius, a bulge of a nearly straight edge, spans
    little); infinite for a non-finite radius."""
    radius = abs(float(arc.dxf.radius))
    if not math.isfinite(radius):
        return math.inf
    box = arc.construction_tool().bounding_box
    return float(max(box.size.x, box.size.y))


def _piece_points(piece: Any, sagitta: float) -> np.ndarray:
    """WCS points (k, 3) along one LINE, ARC, CIRCLE, ELLIPSE or SPLINE, in drawing units."""
    if piece.dxftype() == "LINE":
        return np.array([tuple(piece.dxf.start), tuple(piece.dxf.end)], dtype=float)
    if piece.dxftype() == "SPLINE" and _is_periodic(piece):
        return _periodic_points(piece, sagitta)
    return np.array([tuple(v) for v in piece.flattening(sagitta)], dtype=float)


def _is_periodic(spline: Any) -> bool:
    """An unclamped (periodic, "closed") spline: its first degree + 1 knots are not all equal."""
    knots, degree = np.asarray(spline.knots, dtype=float), int(spline.dxf.degree)
    count = len(spline.control_points)
    return count > degree and len(knots) == count + degree + 1 and np.ptp(knots[:degree + 1]) > 0.0


def _periodic_points(spline: Any, sagitta: float) -> np.ndarray:
    """Points of a periodic spline over its valid domain [t_p, t_n] (ezdxf's own flattening
    evaluates unclamped splines over the whole knot vector), refined until chords are within
    `sagitta` of the curve at their middles."""
    from ezdxf.math import BSpline

    control = np.asarray(spline.control_points, dtype=float)
    knots, degree = np.asarray(spline.knots, dtype=float), int(spline.dxf.degree)
    weights = list(spline.weights) or None
    curve = BSpline(control, order=degree + 1, knots=knots, weights=weights)
    low, high = knots[degree], knots[len(control)]
    count = 16 * len(control)
    while True:
        t = np.linspace(low, high, count + 1)
        points = np.array([tuple(v) for v in curve.points(t)], dtype=float)
        middles = np.array([tuple(v) for v in curve.points((t[:-1] + t[1:]) / 2)], dtype=float)
        chords = (points[:-1] + points[1:]) / 2
        if np.max(np.linalg.norm(middles - chords, axis=1)) <= sagitta or 2 * count > MAX_VERTICES:
            return points
        count *= 2


def _chain(parts: list[np.ndarray]) -> np.ndarray:
    """Join pieces end to end (an ARC of a negative bulge runs backwards: reverse it)."""
    if len(parts) == 1:
        return parts[0]
    first, second = parts[0], parts[1]
    if _gap(first[0], second) < _gap(first[-1], second):
        first = first[::-1]
    chain = [first]
    for part in parts[1:]:
        end = chain[-1][-1]
        if np.linalg.norm(part[-1] - end) < np.linalg.norm(part[0] - end):
            part = part[::-1]
        chain.append(part[1:])
    return np.vstack(chain)


def _gap(point: np.ndarray, part: np.ndarray) -> float:
    return float(min(np.linalg.norm(part[0] - point), np.linalg.norm(part[-1] - point)))


def _refuse_3d_kind(entity: Any, label: str) -> None:
    if entity.dxftype() == "POLYLINE" and not entity.is_2d_polyline:
        raise ShapeError(f"{label} is a 3-D polyline or mesh; {_VALID}")
    extrusion = np.asarray(entity.dxf.get("extrusion", (0.0, 0.0, 1.0)), dtype=float)
    if entity.dxftype() != "SPLINE" and np.linalg.norm(extrusion[:2]) > 1e-9 * np.linalg.norm(extrusion):
        raise ShapeError(f"{label} lies in a tilted plane (extrusion {extrusion.tolist()}), a 3-D "
                         f"entity; {_VALID}")


def _refuse_off_plane(points: np.ndarray, label: str) -> None:
    size = float(np.max(np.ptp(points[:, :2], axis=0)))
    if np.ptp(points[:, 2]) > max(size * _CLOSE_FRACTION, 1e-12):
        raise ShapeError(f"{label} is a 3-D curve (z from {points[:, 2].min():.4g} to "
                         f"{points[:, 2].max():.4g}); {_VALID}")


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split()) or type(error).__name__
    return text if len(text) <= 120 else text[:117] + "..."
