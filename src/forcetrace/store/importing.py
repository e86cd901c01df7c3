"""`parts import`: a CSV written by `parts export --csv` back into the library as a new trace.

Accepted headers: the export's columns ``x_m,y_m,z_m,q1..q5,fx_n,fy_n,t_s`` and the unit-suffixed
names ``q1_rad..q5_rad`` (with an optional ``fz_n``), in any order, and the ``status`` column an
export adds for a trace that did not close (one status on every row; the import keeps it: an
aborted trace stays aborted, a ``running`` one, whose recording died, is stored as aborted). Every row is validated (column
count, finite numbers, joint angles within the joint limits, time not going backwards) and the
first bad one is named with its line number. Nothing is stored unless every row is good. An
imported trace has no true outline (metrics stay null); the envelope is checked before any
retrace of it, as for every stored trace.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry
from forcetrace.contour import Contour, ContourPoint, TraceStatus
from forcetrace.errors import StoreError

MAX_IMPORT_ROWS = 100_000
"""Most points an imported CSV may hold (a trace is capped at a few thousand)."""

MAX_IMPORT_BYTES = 64 * 1024 * 1024
"""Largest CSV file accepted [bytes]."""

_ALIASES = {**{f"q{i}_rad": f"q{i}" for i in range(1, 6)}}
_REQUIRED = ("x_m", "y_m", "z_m", "q1", "q2", "q3", "q4", "q5", "fx_n", "fy_n", "t_s")
_OPTIONAL = ("fz_n", "status")
_STATUSES = {"complete": TraceStatus.COMPLETE, "aborted": TraceStatus.ABORTED,
             "failed": TraceStatus.FAILED, "running": TraceStatus.ABORTED}
"""A ``status`` cell and the status the import stores (a running trace cannot be resumed)."""


def import_csv(path: str | Path, *, geometry: ArmGeometry) -> Contour:
    """Read and validate an exported contour CSV.

    Args:
        path: The CSV file.
        geometry: Whose joint limits the angles must respect.

    Returns:
        The contour (status complete, or as its ``status`` column says), points in file order.

    Raises:
        StoreError: unreadable file, unknown header, or the first bad row (by line number).
    """
    path = Path(path)
    try:
        if path.stat().st_size > MAX_IMPORT_BYTES:
            raise StoreError(f"{path}: larger than {MAX_IMPORT_BYTES >> 20} MB; not an export")
        with open(path, newline="", encoding="utf-8") as handle:
            return _read(csv.reader(handle), path, geometry)
    except OSError as error:
        raise StoreError(f"{path}: cannot read: {error.strerror or error}") from None
    except UnicodeDecodeError:
        raise StoreError(f"{path}: not a text CSV file (not UTF-8)") from None
    except csv.Error as error:
        raise StoreError(f"{path}: not a CSV file: {error}") from None


def _read(reader, path: Path, geometry: ArmGeometry) -> Contour:
    header = next(reader, None)
    if header is None:
        raise StoreError(f"{path}: empty file; expected the header {','.join(_REQUIRED)}")
    columns = _columns(header, path)
    contour, t_prev = Contour(status=TraceStatus.COMPLETE), -math.inf
    statuses: set[str] = set()
    for line, row in enumerate(reader, start=2):
        if not row:
            continue
        if len(contour) >= MAX_IMPORT_ROWS:
            raise StoreError(f"{path}: more than {MAX_IMPORT_ROWS} rows")
        point = _point(row, columns, line, path, geometry)
        if "status" in columns:
            statuses.add(_status(row[columns["status"]], line, path, statuses))
        if point.t_s < t_prev:
            raise StoreError(f"{path}: line {line}: t_s = {point.t_s!r} s goes back in time "
                             f"(previous row {t_prev!r} s); rows must be in recording order")
        t_prev = point.t_s
        contour.append(point)
    if not len(contour):
        raise StoreError(f"{path}: no points below the header")
    if statuses:
        contour.status = _STATUSES[statuses.pop()]
    return contour


def _status(cell: str, line: int, path: Path, seen: set[str]) -> str:
    """A row's status cell: one of _STATUSES, the same on every row."""
    value = cell.strip().lower()
    if value not in _STATUSES:
        raise StoreError(f"{path}: line {line}: status {cell[:40]!r} is not valid; valid: "
                         f"{', '.join(_STATUSES)}")
    if seen and value not in seen:
        raise StoreError(f"{path}: line {line}: status {value!r} differs from the rows above "
                         f"({next(iter(seen))!r}); one trace has one status")
    return value


def _columns(header: list[str], path: Path) -> dict[str, int]:
    names = [_ALIASES.get(name.strip(), name.strip()) for name in header]
    missing = [name for name in _REQUIRED if name not in names]
    unknown = [name for name in names if name not in _REQUIRED + _OPTIONAL]
    if missing or unknown or len(set(names)) != len(names):
        raise StoreError(f"{path}: line 1: header must name {','.join(_REQUIRED)} (q1..q5 may be "
                         f"q1_rad..q5_rad; fz_n optional), each once; got {','.join(header)[:200]}")
    return {name: names.index(name) for name in names}


def _point(row: list[str], columns: dict[str, int], line: int, path: Path,
           geometry: ArmGeometry) -> ContourPoint:
    if len(row) != len(columns):
        raise StoreError(f"{path}: line {line}: {len(row)} values, the header has {len(columns)}")
    values: dict[str, float] = {}
    for name, index in columns.items():
        if name == "status":
            continue
        try:
            values[name] = float(row[index])
        except ValueError:
            values[name] = math.nan
        if not math.isfinite(values[name]):
            raise StoreError(f"{path}: line {line}: {name} = {row[index][:40]!r} is not a finite "
                             "number")
    q = np.array([values[f"q{i}"] for i in range(1, 6)])
    low, high = np.asarray(geometry.lower_rad), np.asarray(geometry.upper_rad)
    outside = np.flatnonzero((q < low - 1e-9) | (q > high + 1e-9))
    if outside.size:
        i = int(outside[0])
        raise StoreError(f"{path}: line {line}: q{i + 1} = {float(q[i])!r} rad is outside the joint limits "
                         f"{low[i]:.4f}..{high[i]:.4f} rad")
    return ContourPoint(q_rad=q, p_base_m=np.array([values["x_m"], values["y_m"], values["z_m"]]),
                        f_base_n=np.array([values["fx_n"], values["fy_n"], values.get("fz_n", 0.0)]),
                        t_s=values["t_s"])


def store_imported(library, contour: Contour, *, source: str) -> int:
    """Store an imported contour as a new trace with the contour's status (complete unless its
    CSV said otherwise; no outline: its metrics are null).

    Args:
        library: An open, writable `forcetrace.store.Library`.
        contour: From `import_csv`.
        source: Where it came from (the file name), kept in the trace's parameters.

    Returns:
        The new trace id.
    """
    from forcetrace.sim import DEFAULT_TABLE_ORIGIN_M
    from forcetrace.sim.profile import Profile

    profile = Profile.named("ideal")
    trace_id = library.begin_trace(
        shape=f"imported {source}", outline_table_m=[], table_origin_m=DEFAULT_TABLE_ORIGIN_M,
        probe_radius_m=profile.probe_radius_m, profile=profile.name, algorithm="imported",
        parameters={"imported_from": source, "probe": None}, seed=None)
    try:
        for point in contour.points:
            library.add_point(trace_id, point)
    except BaseException:
        library.finish_trace(trace_id, TraceStatus.FAILED, {"message": "import interrupted"})
        raise
    status = TraceStatus.COMPLETE if contour.status is TraceStatus.RUNNING else contour.status
    library.finish_trace(trace_id, status, {"message": f"imported from {source}"})
    return trace_id
