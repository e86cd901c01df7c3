"""Export a recorded contour: CSV (one row per point), SVG (top view in millimetres) and DXF
(CAD drawing in millimetres)."""

from __future__ import annotations

import csv
import io
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

import numpy as np

from forcetrace.contour import Contour, TraceStatus
from forcetrace.errors import StoreError
from forcetrace.store.segments import Segment

if TYPE_CHECKING:  # annotations only: the package loads without shapely (fast --help)
    from shapely.geometry import Polygon

CSV_HEADER = ("x_m", "y_m", "z_m", "q1_rad", "q2_rad", "q3_rad", "q4_rad", "q5_rad",
              "fx_n", "fy_n", "fz_n", "t_s")
"""Columns of the CSV export: base-frame tip [m], joint angles [rad], force on the part in the
base frame [N] (fz_n added and the joint columns given their unit in issue 18), time [s]."""

LEGACY_CSV_HEADER = ("x_m", "y_m", "z_m", "q1", "q2", "q3", "q4", "q5", "fx_n", "fy_n", "t_s")
"""Columns of CSV files exported before issue 18 (no units on the joints, no fz): importers
read both."""

STATUS_COLUMN = "status"
"""Column added (last, the same value on every row) to the CSV of a trace that did not close:
its status ("aborted", "failed", "running"), so that an import keeps it. A complete trace's
CSV has exactly the CSV_HEADER columns."""

SVG_MARGIN_MM = 5.0


def csv_rows(contour: Contour) -> list[list[str]]:
    """The CSV rows of a contour (without header), each float in full round-trip precision
    (and the status, for a trace that did not close: see STATUS_COLUMN)."""
    p, q, f, t = contour.p_base_m, contour.q_rad, contour.f_base_n, contour.t_s
    table = np.column_stack([p, q, f, t]) if len(contour) else np.empty((0, len(CSV_HEADER)))
    status = [] if contour.status is TraceStatus.COMPLETE else [str(contour.status)]
    return [[repr(float(value)) for value in row] + status for row in table]


def csv_header(contour: Contour) -> tuple[str, ...]:
    """CSV_HEADER, and STATUS_COLUMN for a trace that did not close."""
    return CSV_HEADER if contour.status is TraceStatus.COMPLETE else (*CSV_HEADER, STATUS_COLUMN)


def export_csv(contour: Contour, path_or_file: str | Path | TextIO) -> None:
    """Write a contour as CSV with header ``x_m,y_m,z_m,q1_rad,...,q5_rad,fx_n,fy_n,fz_n,t_s``
    (and a last column ``status`` when the trace did not close).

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
    writer.writerow(csv_header(contour))
    writer.writerows(csv_rows(contour))


def svg_document(contour: Contour, *, outline_base: Polygon | None = None,
                 estimated_base: Polygon | None = None) -> str:
    """The SVG text of a contour's top view, in millimetres.

    The file's coordinates are the CSV's, in [mm] in the base frame (same x, same y, same
    direction): they sit in a group ``transform="scale(1,-1)"`` so that the picture shows the
    top view with y up, as the plots do. Width and height are in mm (1 user unit = 1 mm). The
    recorded probe-centre contour is a closed red polygon; the estimated object outline (the
    contour offset inwards by the probe radius) a blue one; the true outline, if known, a black
    one. A 10 mm scale bar sits below the drawing.

    Args:
        contour: The recorded contour (base frame).
        outline_base: True object outline, [m] in the base frame, or None.
        estimated_base: Estimated object outline, [m] in the base frame, or None.
    """
    recorded_mm = contour.p_base_m[:, :2] * 1000.0
    outlines = {name: np.asarray(polygon.exterior.coords)[:-1] * 1000.0
                for name, polygon in (("true-outline", outline_base), ("estimated-outline", estimated_base))
                if polygon is not None and not polygon.is_empty}
    every = [xy for xy in (recorded_mm, *outlines.values()) if len(xy)]
    if not every:
        raise StoreError("nothing to draw: the contour has no points and no outline was given")
    low, high = np.vstack(every).min(axis=0), np.vstack(every).max(axis=0)
    svg = _svg_root(low, high)
    drawing = ET.SubElement(svg, "g", {"id": "top-view", "transform": "scale(1,-1)"})
    styles = {"true-outline": "black", "estimated-outline": "#1f77b4"}
    for name, xy in outlines.items():
        _polygon(drawing, xy, stroke=styles[name], id=name)
    if len(recorded_mm):
        _polygon(drawing, recorded_mm, stroke="#d62728", id="recorded-contour")
    _scale_bar(svg, low, high)
    ET.indent(svg)
    return ET.tostring(svg, encoding="unicode", xml_declaration=True) + "\n"


def export_svg(contour: Contour, path: str | Path, *, outline_base: Polygon | None = None,
               estimated_base: Polygon | None = None) -> None:
    """Write the top view of a contour (with the true and estimated outlines) as SVG in mm.

    Args:
        contour: The recorded contour (base frame).
        path: The SVG file.
        outline_base: True object outline, shapely Polygon in [m] in the base frame, or None.
        estimated_base: Estimated object outline, [m] in the base frame, or None.
    """
    text = svg_document(contour, outline_base=outline_base, estimated_base=estimated_base)
    with _open_for_writing(path) as handle:
        handle.write(text)


SCALE_BAR_MM = 10.0
"""Length of the SVG's scale bar [mm]."""


def _svg_root(low_mm: np.ndarray, high_mm: np.ndarray) -> ET.Element:
    """The <svg> element: 1 user unit = 1 mm; the viewBox is in flipped (SVG, y down) units,
    with room below the drawing for the scale bar."""
    size = high_mm - low_mm + 2 * SVG_MARGIN_MM
    size[1] += SVG_MARGIN_MM + 4.0
    left, top = low_mm[0] - SVG_MARGIN_MM, -(high_mm[1] + SVG_MARGIN_MM)
    return ET.Element("svg", {
        "xmlns": "http://www.w3.org/2000/svg", "width": f"{size[0]:.3f}mm",
        "height": f"{size[1]:.3f}mm", "viewBox": f"{left:.3f} {top:.3f} {size[0]:.3f} {size[1]:.3f}"})


def _polygon(parent: ET.Element, xy_mm: np.ndarray, *, stroke: str, id: str) -> None:
    points = " ".join(f"{x:.4f},{y:.4f}" for x, y in xy_mm)
    ET.SubElement(parent, "polygon", {"id": id, "points": points, "fill": "none", "stroke": stroke,
                                      "stroke-width": "0.3", "stroke-linejoin": "round"})


def _scale_bar(svg: ET.Element, low_mm: np.ndarray, high_mm: np.ndarray) -> None:
    """A SCALE_BAR_MM bar with its label under the drawing (SVG units, text upright)."""
    x0, y = low_mm[0], -low_mm[1] + SVG_MARGIN_MM + 1.0
    bar = ET.SubElement(svg, "g", {"id": "scale-bar"})
    ET.SubElement(bar, "line", {"x1": f"{x0:.3f}", "y1": f"{y:.3f}", "x2": f"{x0 + SCALE_BAR_MM:.3f}",
                                "y2": f"{y:.3f}", "stroke": "black", "stroke-width": "0.5"})
    label = ET.SubElement(bar, "text", {"x": f"{x0 + SCALE_BAR_MM + 1.5:.3f}", "y": f"{y + 1.2:.3f}",
                                        "font-size": "3", "font-family": "sans-serif"})
    label.text = f"{SCALE_BAR_MM:g} mm (x right, y up; base frame)"


DXF_LAYERS = {"CONTOUR": 1, "OUTLINE": 5}
"""Layers of the DXF export and their colours (ACI: 1 red, 5 blue)."""


def export_dxf(contour: Contour, path: str | Path, *, estimated_base: Polygon | None = None,
               outline_segments: list[Segment] | None = None) -> None:
    """Write a contour as a DXF drawing in millimetres, readable by ezdxf and CAD programs.

    ``$INSUNITS`` = 4 (mm). Layer CONTOUR: the recorded probe-centre points as one closed
    LWPOLYLINE, in [mm] in the base frame (the CSV's points times 1000). Layer OUTLINE: the
    estimated object outline as a closed LWPOLYLINE, its vertices (estimated_base) or, when
    outline_segments is given, its lines and arcs (bulges).

    Args:
        contour: The recorded contour (at least 2 points).
        path: The .dxf file.
        estimated_base: Estimated object outline, [m] in the base frame, or None.
        outline_segments: `forcetrace.store.segments.Segment`s in [mm] (base frame) replacing the
            outline's vertices, or None.
    """
    import ezdxf

    if len(contour) < 2:
        raise StoreError(f"a DXF contour needs at least 2 points, the trace has {len(contour)}")
    doc = ezdxf.new("R2010", units=4)
    doc.header["$INSUNITS"] = 4
    doc.header["$MEASUREMENT"] = 1
    for name, colour in DXF_LAYERS.items():
        doc.layers.add(name, color=colour)
    msp = doc.modelspace()
    msp.add_lwpolyline((contour.p_base_m[:, :2] * 1000.0).tolist(), format="xy", close=True,
                       dxfattribs={"layer": "CONTOUR"})
    if outline_segments:
        vertices = [(float(segment.start[0]), float(segment.start[1]), 0.0, 0.0, float(segment.bulge))
                    for segment in outline_segments]
        msp.add_lwpolyline(vertices, format="xyseb", close=True, dxfattribs={"layer": "OUTLINE"})
    elif estimated_base is not None and not estimated_base.is_empty:
        outline_mm = np.asarray(estimated_base.exterior.coords)[:-1] * 1000.0
        msp.add_lwpolyline(outline_mm.tolist(), format="xy", close=True, dxfattribs={"layer": "OUTLINE"})
    try:
        doc.saveas(path)
    except OSError as error:
        raise StoreError(f"{path}: cannot write: {error.strerror or error}") from error


def _open_for_writing(path: str | Path, *, newline: str | None = None) -> io.TextIOWrapper:
    try:
        return open(path, "w", encoding="utf-8", newline=newline)
    except OSError as error:
        raise StoreError(f"{path}: cannot write: {error.strerror or error}") from error
