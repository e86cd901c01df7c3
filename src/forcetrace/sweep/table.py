"""The sweep's table: one row per run in a CSV or Parquet file, and its summary.

CSV rows are appended and flushed as runs finish (a killed or interrupted sweep keeps every
finished row; a row cut while it was written, the file's last line without its line end, is
not a row: reading skips it and `drop_partial_row` removes it before a resume appends);
Parquet has no append, so its rows are held and the file is written, whole and
atomically (a temporary file renamed), when the sweep ends or is interrupted. Floats are
written so they read back to the same bits (``repr``), None as an empty CSV cell.
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from forcetrace.errors import UsageError
from forcetrace.sweep.runone import COLUMNS

INT_COLUMNS = frozenset({"seed", "exit", "points", "moves", "contact_losses", "unrecovered_losses",
                         "recoveries", "band_corrections", "jams", "probes"})
BOOL_COLUMNS = frozenset({"closed", "stopped_safely", "compensated"})
TEXT_COLUMNS = frozenset({"run", "shape", "place", "profile", "algorithm", "reference", "faults",
                          "status", "error", "contour_sha256", "message", "faults_detected",
                          "faults_injected", "compliance", "table_origin_m", "truth", "start",
                          "other", "worker"})
FLOAT_COLUMNS = frozenset(COLUMNS) - INT_COLUMNS - BOOL_COLUMNS - TEXT_COLUMNS
SUFFIXES = (".csv", ".parquet")

ERROR_FIGURES = ("rms_error_mm", "max_error_mm")
"""Columns summarised per shape and algorithm in the --json summary."""


def table_format(path: str) -> str:
    """"csv" or "parquet" from the file name.

    Raises:
        UsageError: another suffix.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        raise UsageError(f"--out {path!r}: give a file ending in .csv or .parquet")
    return suffix[1:]


def read_rows(path: str) -> list[dict[str, Any]]:
    """Every row of a sweep table, typed (ints, floats, bools, text; None for empty).

    Raises:
        UsageError: the file is missing or is not a sweep table.
    """
    if not Path(path).is_file():
        raise UsageError(f"{path!r}: no such sweep table")
    try:
        rows = _read_parquet(path) if table_format(path) == "parquet" else _read_csv(path)
    except (OSError, ValueError, csv.Error) as error:
        raise UsageError(f"{path!r}: not a readable sweep table ({error})") from None
    if rows and "run" not in rows[0]:
        raise UsageError(f"{path!r}: not a sweep table (no 'run' column)")
    return rows


class TableWriter:
    """Rows of one sweep into `path` (appended to what is there with ``keep``).

    Args:
        path: .csv or .parquet file.
        keep: Rows already in the file (resume); they stay, new rows follow.
    """

    def __init__(self, path: str, *, keep: Sequence[dict[str, Any]] = ()) -> None:
        self.path, self.format = path, table_format(path)
        self.rows: list[dict[str, Any]] = list(keep)
        self._file = None
        if self.format == "csv":
            new = not keep or not Path(path).exists()
            self._file = open(path, "w" if new else "a", newline="", encoding="utf-8")
            self._csv = csv.DictWriter(self._file, fieldnames=COLUMNS, extrasaction="ignore")
            if new:
                self._csv.writeheader()
                for row in self.rows:
                    self._csv.writerow(_csv_row(row))
                self._file.flush()

    def add(self, row: dict[str, Any]) -> None:
        """Record one finished run (CSV: on disk when this returns)."""
        self.rows.append(row)
        if self._file is not None:
            self._csv.writerow(_csv_row(row))
            self._file.flush()

    def close(self) -> None:
        """Finish the file (Parquet: written now, atomically)."""
        if self._file is not None:
            self._file.close()
            self._file = None
        elif self.format == "parquet":
            _write_parquet(self.path, self.rows)

    def __enter__(self) -> TableWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def summary(rows: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """Per shape and algorithm: runs, failed, and median, 95th percentile and max of the
    rms and max errors [mm] of the runs that have them (None when none has)."""
    groups: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for row in rows:
        groups.setdefault(row["shape"], {}).setdefault(row["algorithm"], []).append(row)
    return {shape: {alg: _group_summary(rs) for alg, rs in algs.items()} for shape, algs in groups.items()}


def failure_reasons(rows: Iterable[dict[str, Any]]) -> dict[str, int]:
    """Why runs failed or did not close: {reason: runs}, most common first (the reason is the
    row's error, else its message, else its status)."""
    from collections import Counter

    reasons = Counter(str(r["error"] or r["message"] or r["status"]) for r in rows if r["exit"] != 0)
    return dict(reasons.most_common())


def _group_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {"runs": len(rows), "failed": sum(1 for r in rows if r["exit"] != 0)}
    for column in ERROR_FIGURES:
        values = np.array([r[column] for r in rows if r[column] is not None], dtype=float)
        out[column] = ({"median": float(np.median(values)), "p95": float(np.percentile(values, 95)),
                        "max": float(np.max(values))} if len(values) else None)
    return out


def _csv_row(row: dict[str, Any]) -> dict[str, str]:
    return {c: _csv_cell(row.get(c)) for c in COLUMNS}


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def drop_partial_row(path: str) -> int:
    """Cut a CSV table back to its last complete line (a run killed while its row was being
    written leaves a last line without its line end, possibly cut right after the run's key).

    Returns:
        Bytes dropped (0: the table was whole, or is Parquet, which is written whole).
    """
    if table_format(path) != "csv":
        return 0
    data = Path(path).read_bytes()
    complete = _complete_lines(data)
    if len(complete) < len(data):
        os.truncate(path, len(complete))
    return len(data) - len(complete)


def _complete_lines(data: bytes) -> bytes:
    return data if not data or data.endswith(b"\n") else data[:data.rfind(b"\n") + 1]


_MISSING = "\x00missing"  # a cell a row left out (no real cell holds a NUL)


def _read_csv(path: str) -> list[dict[str, Any]]:
    text = _complete_lines(Path(path).read_bytes()).decode("utf-8")
    raws = list(csv.DictReader(io.StringIO(text, newline=""), restval=_MISSING))
    for number, raw in enumerate(raws, start=2):
        if _MISSING in raw.values() or None in raw:
            raise ValueError(f"line {number} has {len(raw) - list(raw.values()).count(_MISSING)} "
                             f"cells where a row has {len(raw)}")
    return [{c: _typed(c, v) for c, v in raw.items()} for raw in raws]


def _typed(column: str, text: str | None) -> Any:
    if text is None or text == "":
        return None
    if column in INT_COLUMNS:
        return int(text)
    if column in FLOAT_COLUMNS:
        return float(text)
    if column in BOOL_COLUMNS:
        return text == "True"
    return text


def _schema():
    import pyarrow as pa

    def kind(column: str):
        if column in INT_COLUMNS:
            return pa.int64()
        if column in FLOAT_COLUMNS:
            return pa.float64()
        return pa.bool_() if column in BOOL_COLUMNS else pa.string()
    return pa.schema([(c, kind(c)) for c in COLUMNS])


def _write_parquet(path: str, rows: list[dict[str, Any]]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pylist([{c: r.get(c) for c in COLUMNS} for r in rows], schema=_schema())
    tmp = f"{path}.partial"
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def _read_parquet(path: str) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()


def dumps_summary(value: dict[str, Any]) -> str:
    """Strict JSON (no NaN) of the sweep summary."""
    return json.dumps(value, allow_nan=False)
