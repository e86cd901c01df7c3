"""Export a recorded contour: CSV (one row per point) and SVG (top view in millimetres)."""

from __future__ import annotations

import csv
import io
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TextIO

import numpy as np
from shapely.geometry import Polygon

from forcetrace.contour import Contour
from forcetrace.errors import StoreError

CSV_HEADER = ("x_m", "y_m", "z_m", "q1", "q2", "q3", "q4", "q5", "fx_n", "fy_n", "t_s")
"""Columns of the CSV export (issue 4): base-frame tip [m], joint angles [rad], force [N], time [s]."""

SVG_MARGIN_MM = 5.0


def csv_rows(contour: Contour) -> list[list[str]]:
    """The CSV rows of a contour (without header), each float in full round-trip precision."""
    p, q, f, t = contour.p_base_m, contour.q_rad, contour.f_base_n, contour.t_s
    table = np.column_stack([p, q, f[:, :2], t]) if len(contour) else np.empty((0, 11))
    return [[repr(float(value)) for value in row] for row in table]


def export_csv(contour: Contour, path_or_file: str | Path | TextIO) -> None:
    """Write a contour as CSV with header ``x_m,y_m,z_m,q1,...,q5,fx_n,fy_n,t_s``.

    Args:
        contour: The recorded contour (base frame).
        path_or_file: A file name, or an open text file (written to, not closed).
    """
    if isinstance(path_or_file, (str, Path)):
        with _open_for_writing(path_or_file, newline="") as handle:
            _write_csv(contour, handle)
    else:
        _write_csv(contour, path_or_file)


def _write_csv(contour: Contour, handle: TextIO) -> None:
    writer = csv.writer(handle, lineterminator="\n")
    writer.writerow(CSV_HEADER)
    writer.writerows(csv_rows(contour))


def svg_document(contour: Contour, *, outline_base: Polygon | None = None) -> str:
    """The SVG text of a contour's top view.

    Coordinates are in [mm] in the base frame with y flipped (SVG y = -y), so the drawing looks
    like the top view with x to the right and y up. The recorded points form a red polyline; the
    true outline, if given (a shapely Polygon in [m] in the base frame), a black polygon.
    """
    recorded_mm = contour.p_base_m[:, :2] * 1000.0
    outline_mm = np.asarray(outline_base.exterior.coords) * 1000.0 if outline_base else None
    every = [xy for xy in (recorded_mm, outline_mm) if xy is not None and len(xy)]
    if not every:
        raise StoreError("nothing to draw: the contour has no points and no outline was given")
    svg = _svg_root(np.vstack(every))
    if outline_mm is not None:
        _polyline(svg, "polygon", outline_mm, stroke="black", id="true-outline")
    if len(recorded_mm):
        _polyline(svg, "polyline", recorded_mm, stroke="#d62728", id="recorded-contour")
    ET.indent(svg)
    return ET.tostring(svg, encoding="unicode", xml_declaration=True) + "\n"


def export_svg(contour: Contour, path: str | Path, *, outline_base: Polygon | None = None) -> None:
    """Write the top view of a contour (and optionally the true outline) as an SVG file in mm.

    Args:
        contour: The recorded contour (base frame).
        path: The SVG file.
        outline_base: True object outline, shapely Polygon in [m] in the base frame, or None.
    """
    text = svg_document(contour, outline_base=outline_base)
    with _open_for_writing(path) as handle:
        handle.write(text)


def _svg_root(xy_mm: np.ndarray) -> ET.Element:
    low = xy_mm.min(axis=0) - SVG_MARGIN_MM
    size = xy_mm.max(axis=0) - xy_mm.min(axis=0) + 2 * SVG_MARGIN_MM
    top = -(low[1] + size[1])  # flipped y: the top edge of the view is the largest y
    return ET.Element("svg", {
        "xmlns": "http://www.w3.org/2000/svg", "width": f"{size[0]:.3f}mm",
        "height": f"{size[1]:.3f}mm", "viewBox": f"{low[0]:.3f} {top:.3f} {size[0]:.3f} {size[1]:.3f}"})


def _polyline(parent: ET.Element, tag: str, xy_mm: np.ndarray, *, stroke: str, id: str) -> None:
    points = " ".join(f"{x:.4f},{-y:.4f}" for x, y in xy_mm)
    ET.SubElement(parent, tag, {"id": id, "points": points, "fill": "none", "stroke": stroke,
                                "stroke-width": "0.3", "stroke-linejoin": "round"})


def _open_for_writing(path: str | Path, *, newline: str | None = None) -> io.TextIOWrapper:
    try:
        return open(path, "w", encoding="utf-8", newline=newline)
    except OSError as error:
        raise StoreError(f"{path}: cannot write: {error.strerror or error}") from error
