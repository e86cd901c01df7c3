"""The SQLite part library: traces, points, events, parts, calibrations; CSV, SVG and DXF export.

Usage::

    with Library.open("forcetrace.db") as library:
        trace_id = library.begin_trace(shape="square", ...)
        library.add_point(trace_id, point)          # committed at once (durable)
        library.finish_trace(trace_id, TraceStatus.COMPLETE, metrics)
"""

from forcetrace.store.export import CSV_HEADER, export_csv, export_dxf, export_svg
from forcetrace.store.library import Library
from forcetrace.store.records import EventRecord, PartRecord, TraceRecord

__all__ = ["CSV_HEADER", "EventRecord", "Library", "PartRecord", "TraceRecord", "export_csv",
           "export_dxf", "export_svg"]
