"""The named shape library (JSON files in shapes/library/) and `load_shape`."""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path

from forcetrace.errors import ShapeError
from forcetrace.shapes.jsonfile import shape_from_json_text
from forcetrace.shapes.shape import Shape
from forcetrace.shapes.svg import shape_from_svg_text

_LIBRARY = "library"
_FILE_KINDS = (".json", ".svg", ".dxf")


def named_shapes() -> list[str]:
    """Names of the library's shapes, sorted ("circle", "ellipse", "l-notch", ...)."""
    return list(_names())


@functools.lru_cache(maxsize=1)
def _names() -> tuple[str, ...]:
    folder = resources.files(__package__) / _LIBRARY
    files = (entry.name for entry in folder.iterdir() if entry.name.endswith(".json"))
    return tuple(sorted(name[: -len(".json")] for name in files))


def load_shape(spec: str, *, layer: str | None = None) -> Shape:
    """A shape by library name, or from a .json, .svg or .dxf file.

    Args:
        spec: A name from `named_shapes()`, or a path to a .json file (see
            forcetrace.shapes.jsonfile for the format, metres in the table frame) or to a .svg
            file (see forcetrace.shapes.svg for how SVG units map to metres) or to a .dxf
            drawing (see forcetrace.shapes.dxf: units from $INSUNITS, coordinates as drawn).
        layer: For a .dxf file, the layer whose first closed entity is the outline (default:
            the drawing's only closed entity); ignored for other kinds.

    Returns:
        The validated Shape.

    Raises:
        ShapeError: Unknown name, missing or unreadable file, or an invalid outline.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ShapeError(f"shape spec {spec!r} is not valid; {_valid_specs()}")
    if spec in named_shapes():
        return _named(spec)
    path = Path(spec)
    if path.suffix.lower() not in _FILE_KINDS:
        raise ShapeError(f"unknown shape {spec!r}; {_valid_specs()}")
    if path.suffix.lower() == ".dxf":
        from forcetrace.shapes.dxf import shape_from_dxf_file

        return shape_from_dxf_file(path, layer=layer)
    return _load_file(path)


@functools.lru_cache(maxsize=None)
def _named(name: str) -> Shape:
    """A library shape (shapes are immutable, so one instance per name is shared)."""
    text = (resources.files(__package__) / _LIBRARY / f"{name}.json").read_text("utf-8")
    return shape_from_json_text(text, default_name=name)


MAX_SHAPE_FILE_BYTES = 4 << 20
"""Largest JSON or SVG shape file read [bytes] (an outline of 20000 vertices is under 1 MB)."""


def _load_file(path: Path) -> Shape:
    from forcetrace.shapes.filecheck import check_shape_file

    check_shape_file(path, max_bytes=MAX_SHAPE_FILE_BYTES)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ShapeError(f"shape file {str(path)!r} does not exist; {_valid_specs()}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ShapeError(f"shape file {str(path)!r} cannot be read ({exc})") from None
    if not text.strip():
        raise ShapeError(f"shape file {str(path)!r} is empty; valid: a JSON or SVG outline")
    if path.suffix.lower() == ".svg":
        return shape_from_svg_text(text, name=path.stem)
    return shape_from_json_text(text, default_name=path.stem)


def _valid_specs() -> str:
    return f"valid: one of {', '.join(named_shapes())}, or a path to a .json, .svg or .dxf file"
