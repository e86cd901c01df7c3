"""The part library: traces, their points and events, parts and calibrations in one SQLite file.

Durable recording (issue 6): the file is in WAL journal mode with ``synchronous=FULL`` and every
``add_point`` / ``add_event`` is its own committed transaction, so a process killed at any moment
leaves a sound file holding every point recorded before the kill (the trace stays "running",
i.e. incomplete). Readers open the same file while a writer records (WAL lets them).
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np

from forcetrace.contour import Contour, ContourPoint, TraceStatus
from forcetrace.errors import StoreError
from forcetrace.store import schema
from forcetrace.store.records import EventRecord, PartRecord, TraceRecord, dumps

_TRACE_QUERY = """
SELECT t.*, p.name AS part_name,
       (SELECT count(*) FROM points WHERE trace_id = t.id) AS point_count
FROM traces t LEFT JOIN parts p ON p.id = t.part_id
"""


def utc_now() -> str:
    """The current time, ISO 8601 in UTC with milliseconds."""
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


class Library:
    """A part library file. Use ``Library.open(path)``, as a context manager."""

    def __init__(self, path: str | Path, *, readonly: bool = False, timeout_s: float = 5.0):
        self.path = Path(path)
        self.readonly = readonly
        self.timeout_s = timeout_s
        self._connection: sqlite3.Connection | None = None

    @classmethod
    def open(cls, path: str | Path, *, readonly: bool = False, timeout_s: float = 5.0) -> Library:
        """Open (and, unless readonly, create if new) a part library.

        Args:
            path: The SQLite file.
            readonly: Open for reading only; the file must exist.
            timeout_s: How long to wait for another process's write lock [s].

        Raises:
            StoreError: Missing (readonly), not a database, corrupt, locked, unwritable, or a
                database of some other program or a newer schema.
        """
        library = cls(path, readonly=readonly, timeout_s=timeout_s)
        library._connect()
        return library

    def __enter__(self) -> Library:
        if self._connection is None:
            self._connect()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._connection is not None:
            self._connection.close()
            self._connection = None

    # --- opening ---------------------------------------------------------------------------

    def _connect(self) -> None:
        if self.path.is_dir():
            raise StoreError(f"{self.path}: is a directory, not a part library file")
        if self.readonly and not self.path.exists():
            raise StoreError(f"{self.path}: no such part library (run `forcetrace trace` first "
                             "or give --db FILE)")
        with self._errors("open"):
            self._connection = self._sqlite_connect()
            try:
                self._prepare()
            except BaseException:
                self.close()
                raise

    def _sqlite_connect(self) -> sqlite3.Connection:
        target = f"file:{quote(str(self.path.resolve()))}?mode={'ro' if self.readonly else 'rwc'}"
        connection = sqlite3.connect(target, uri=True, timeout=self.timeout_s,
                                     isolation_level=None)
        connection.row_factory = sqlite3.Row
        return connection

    def _prepare(self) -> None:
        connection = self._conn
        connection.execute("PRAGMA foreign_keys = ON")
        if not self.readonly:
            mode = connection.execute("PRAGMA journal_mode = WAL").fetchone()[0]
            if mode.lower() != "wal":
                raise StoreError(f"{self.path}: cannot switch to WAL journal mode (got {mode})")
            connection.execute("PRAGMA synchronous = FULL")
        if not schema.has_schema(connection):
            self._create_schema()
        self._check_version()

    def _create_schema(self) -> None:
        if self.readonly:
            raise StoreError(f"{self.path}: not a forcetrace part library (no schema_version table)")
        with self._write("create the schema") as connection:
            if not schema.is_empty(connection):
                if schema.has_schema(connection):
                    return  # another process created it while we waited for the lock
                raise StoreError(f"{self.path}: not a forcetrace part library (it holds other "
                                 "tables; give a new file)")
            for statement in schema.SCHEMA_V1.split(";"):
                if statement.strip():
                    connection.execute(statement)

    def _check_version(self) -> None:
        found = schema.version(self._conn)
        if found != schema.SCHEMA_VERSION:
            raise StoreError(f"{self.path}: part library schema version {found}; this forcetrace "
                             f"reads version {schema.SCHEMA_VERSION}")

    # --- plumbing --------------------------------------------------------------------------

    @property
    def _conn(self) -> sqlite3.Connection:
        if self._connection is None:
            raise StoreError(f"{self.path}: part library is not open (use Library.open)")
        return self._connection

    @contextmanager
    def _errors(self, action: str) -> Iterator[None]:
        """Turn sqlite3 errors into one-line StoreErrors naming the file and the action."""
        try:
            yield
        except sqlite3.Error as error:
            reason = str(error).splitlines()[0] if str(error) else type(error).__name__
            if "locked" in reason or "busy" in reason:
                reason += f" (another process holds it; waited {self.timeout_s:g} s)"
            raise StoreError(f"{self.path}: cannot {action}: {reason}") from error

    @contextmanager
    def _write(self, action: str) -> Iterator[sqlite3.Connection]:
        """One committed write transaction (BEGIN IMMEDIATE ... COMMIT)."""
        if self.readonly:
            raise StoreError(f"{self.path}: opened read-only; cannot {action}")
        connection = self._conn
        with self._errors(action):
            connection.execute("BEGIN IMMEDIATE")
            try:
                yield connection
                connection.execute("COMMIT")
            except BaseException:
                if connection.in_transaction:
                    connection.execute("ROLLBACK")
                raise

    def _read(self, sql: str, parameters: tuple = (), *, action: str = "read") -> list[sqlite3.Row]:
        with self._errors(action):
            return self._conn.execute(sql, parameters).fetchall()

    def integrity_check(self) -> str:
        """SQLite's ``PRAGMA integrity_check``: "ok" or the first problems found."""
        rows = self._read("PRAGMA integrity_check", action="check integrity")
        return "; ".join(row[0] for row in rows)

    # --- traces ----------------------------------------------------------------------------

    def begin_trace(self, *, shape: str, outline_table_m: list[list[float]],
                    table_origin_m: tuple[float, float], probe_radius_m: float, profile: str,
                    algorithm: str, parameters: dict, seed: int | None = None,
                    part: str | None = None) -> int:
        """Start recording a trace (status "running", start time now in UTC).

        Args:
            shape: Name or file of the traced shape.
            outline_table_m: True outline vertices, shape (n, 2), in [m] in the table frame.
            table_origin_m: (x, y) of the table frame in the base frame [m].
            probe_radius_m: Probe tip radius [m].
            profile: Workstation profile name.
            algorithm: Tracing algorithm name.
            parameters: The tracer's configuration (JSON-serialisable; numpy values allowed).
            seed: Random seed, or None.
            part: Name of a part to group the trace under (created if new), or None.

        Returns:
            The new trace id.
        """
        outline = np.asarray(outline_table_m, dtype=float)
        if outline.ndim != 2 or outline.shape[1] != 2 or len(outline) < 3:
            raise StoreError(f"outline_table_m must be at least 3 [x, y] vertices, got shape "
                             f"{outline.shape}")
        origin = tuple(float(v) for v in table_origin_m)
        if len(origin) != 2:
            raise StoreError(f"table_origin_m must be (x, y), got {table_origin_m!r}")
        with self._write("begin a trace") as connection:
            part_id = self._part_id(connection, part)
            cursor = connection.execute(
                "INSERT INTO traces (part_id, shape, outline_table_m, table_origin_x_m, "
                "table_origin_y_m, probe_radius_m, profile, algorithm, parameters, seed, status, "
                "started_utc) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, 'running', ?)",
                (part_id, shape, json.dumps(outline.tolist()), *origin, float(probe_radius_m),
                 profile, algorithm, dumps(parameters), seed, utc_now()))
            return int(cursor.lastrowid)

    def add_point(self, trace_id: int, point: ContourPoint) -> int:
        """Record one contact point, committed before this returns.

        Returns:
            The point's index in the trace (0, 1, 2, ...).
        """
        values = _point_values(point)
        with self._write(f"record a point of trace {trace_id}") as connection:
            self._require_running(connection, trace_id)
            index = connection.execute(
                "SELECT coalesce(max(idx) + 1, 0) FROM points WHERE trace_id = ?",
                (trace_id,)).fetchone()[0]
            connection.execute(
                f"INSERT INTO points (trace_id, idx, {', '.join(schema.POINT_COLUMNS)}) "
                f"VALUES (?, ?{', ?' * len(schema.POINT_COLUMNS)})", (trace_id, index, *values))
            return int(index)

    def add_event(self, trace_id: int, kind: str, *, t_s: float, detail: str = "") -> None:
        """Record an event (contact, loss, recovery, band_correction, fault, ...), committed.

        Args:
            trace_id: The trace.
            kind: What happened (non-empty).
            t_s: Workstation time [s].
            detail: Free text.
        """
        if not kind:
            raise StoreError("an event needs a kind (contact, loss, recovery, ...)")
        with self._write(f"record an event of trace {trace_id}") as connection:
            self._require_trace(connection, trace_id)
            connection.execute(
                "INSERT INTO events (trace_id, kind, t_s, detail, recorded_utc) "
                "VALUES (?, ?, ?, ?, ?)", (trace_id, kind, float(t_s), detail, utc_now()))

    def finish_trace(self, trace_id: int, status: TraceStatus, metrics: dict) -> None:
        """Close a running trace with its final status and metrics (finish time now, UTC)."""
        status = _final_status(status)
        with self._write(f"finish trace {trace_id}") as connection:
            self._require_running(connection, trace_id)
            connection.execute(
                "UPDATE traces SET status = ?, metrics = ?, finished_utc = ? WHERE id = ?",
                (str(status), dumps(metrics), utc_now(), trace_id))

    def delete_trace(self, trace_id: int) -> None:
        """Delete a trace with its points and events."""
        with self._write(f"delete trace {trace_id}") as connection:
            self._require_trace(connection, trace_id)
            connection.execute("DELETE FROM traces WHERE id = ?", (trace_id,))

    def trace(self, trace_id: int) -> TraceRecord:
        """The metadata, status, metrics and point count of one trace."""
        rows = self._read(_TRACE_QUERY + " WHERE t.id = ?", (trace_id,))
        if not rows:
            raise StoreError(self._unknown_trace(trace_id))
        return _trace_record(rows[0])

    def traces(self, *, part: str | None = None) -> list[TraceRecord]:
        """All traces (of one part if given), oldest first."""
        if part is None:
            return [_trace_record(row) for row in self._read(_TRACE_QUERY + " ORDER BY t.id")]
        if part not in {p.name for p in self.parts()}:
            raise StoreError(self._unknown_part(part))
        rows = self._read(_TRACE_QUERY + " WHERE p.name = ? ORDER BY t.id", (part,))
        return [_trace_record(row) for row in rows]

    def contour(self, trace_id: int) -> Contour:
        """The recorded points of a trace, in order, with the trace's status."""
        record = self.trace(trace_id)
        rows = self._read(f"SELECT {', '.join(schema.POINT_COLUMNS)} FROM points "
                          "WHERE trace_id = ? ORDER BY idx", (trace_id,))
        return Contour(points=[_point(row) for row in rows], status=record.status)

    def events(self, trace_id: int) -> list[EventRecord]:
        """The events of a trace in the order they were recorded."""
        self.trace(trace_id)
        rows = self._read("SELECT kind, t_s, detail, recorded_utc FROM events WHERE trace_id = ? "
                          "ORDER BY id", (trace_id,))
        return [EventRecord(row["kind"], row["t_s"], row["detail"], row["recorded_utc"])
                for row in rows]

    # --- parts -----------------------------------------------------------------------------

    def assign_part(self, trace_id: int, part: str | None) -> None:
        """Put a trace under a named part (created if new); None removes it from its part."""
        with self._write(f"assign trace {trace_id} to a part") as connection:
            self._require_trace(connection, trace_id)
            connection.execute("UPDATE traces SET part_id = ? WHERE id = ?",
                               (self._part_id(connection, part), trace_id))

    def parts(self) -> list[PartRecord]:
        """Every named part with its number of traces, by name."""
        rows = self._read("SELECT p.name, p.created_utc, count(t.id) AS n FROM parts p "
                          "LEFT JOIN traces t ON t.part_id = p.id GROUP BY p.id ORDER BY p.name")
        return [PartRecord(row["name"], row["n"], row["created_utc"]) for row in rows]

    def _part_id(self, connection: sqlite3.Connection, part: str | None) -> int | None:
        if part is None:
            return None
        if not part.strip():
            raise StoreError("a part name must not be empty")
        connection.execute("INSERT OR IGNORE INTO parts (name, created_utc) VALUES (?, ?)",
                           (part, utc_now()))
        return connection.execute("SELECT id FROM parts WHERE name = ?", (part,)).fetchone()[0]

    # --- calibrations (issue 7) ------------------------------------------------------------

    def save_calibration(self, *, arm_key: str, parameters: dict, residual_mm: float) -> int:
        """Store an arm calibration.

        Args:
            arm_key: Which arm (e.g. profile and seed) the calibration belongs to.
            parameters: Identified parameters (JSON-serialisable).
            residual_mm: Residual error after calibration [mm].

        Returns:
            The calibration id.
        """
        with self._write("save a calibration") as connection:
            cursor = connection.execute(
                "INSERT INTO calibrations (arm_key, parameters, residual_mm, created_utc) "
                "VALUES (?, ?, ?, ?)", (arm_key, dumps(parameters), float(residual_mm), utc_now()))
            return int(cursor.lastrowid)

    def latest_calibration(self, arm_key: str) -> dict[str, Any] | None:
        """The newest calibration of an arm as {id, arm_key, parameters, residual_mm,
        created_utc}, or None if it has none."""
        rows = self._read("SELECT * FROM calibrations WHERE arm_key = ? ORDER BY id DESC LIMIT 1",
                          (arm_key,))
        if not rows:
            return None
        row = rows[0]
        return {"id": row["id"], "arm_key": row["arm_key"],
                "parameters": json.loads(row["parameters"]), "residual_mm": row["residual_mm"],
                "created_utc": row["created_utc"]}

    # --- checks and messages ---------------------------------------------------------------

    def _require_trace(self, connection: sqlite3.Connection, trace_id: int) -> str:
        row = connection.execute("SELECT status FROM traces WHERE id = ?", (trace_id,)).fetchone()
        if row is None:
            raise StoreError(self._unknown_trace(trace_id))
        return row[0]

    def _require_running(self, connection: sqlite3.Connection, trace_id: int) -> None:
        status = self._require_trace(connection, trace_id)
        if status != TraceStatus.RUNNING:
            raise StoreError(f"{self.path}: trace {trace_id} is {status}; only a running trace "
                             "takes points or can be finished")

    def _unknown_trace(self, trace_id: object) -> str:
        ids = [row[0] for row in self._conn.execute("SELECT id FROM traces ORDER BY id")]
        if not ids:
            return f"no trace {trace_id} in {self.path}; it holds no traces"
        return f"no trace {trace_id} in {self.path}; traces are {id_ranges(ids)}"

    def _unknown_part(self, part: str) -> str:
        names = [p.name for p in self.parts()]
        known = ", ".join(names) if names else "none"
        return f"no part {part!r} in {self.path}; parts are: {known}"


def id_ranges(ids: list[int]) -> str:
    """Compact text of sorted ids: [1, 2, 3, 5, 7, 8] -> "1-3, 5, 7-8"."""
    runs: list[list[int]] = []
    for value in ids:
        if runs and value == runs[-1][1] + 1:
            runs[-1][1] = value
        else:
            runs.append([value, value])
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in runs)


def _point_values(point: ContourPoint) -> tuple[float, ...]:
    """The 12 stored numbers of a point: q1..q5 [rad], x, y, z [m], fx, fy, fz [N], t [s]."""
    parts = [np.asarray(point.q_rad, dtype=float).ravel(),
             np.asarray(point.p_base_m, dtype=float).ravel(),
             np.asarray(point.f_base_n, dtype=float).ravel(), np.array([float(point.t_s)])]
    if [len(p) for p in parts] != [5, 3, 3, 1]:
        raise StoreError(f"a contour point needs q_rad (5,), p_base_m (3,), f_base_n (3,), got "
                         f"shapes {[p.shape for p in parts[:3]]}")
    values = np.concatenate(parts)
    if not np.all(np.isfinite(values)):
        raise StoreError(f"a contour point must be finite numbers, got {values.tolist()}")
    return tuple(float(v) for v in values)


def _point(row: sqlite3.Row) -> ContourPoint:
    values = np.array(tuple(row), dtype=float)
    return ContourPoint(q_rad=values[0:5], p_base_m=values[5:8], f_base_n=values[8:11],
                        t_s=float(values[11]))


def _final_status(status: TraceStatus | str) -> TraceStatus:
    try:
        status = TraceStatus(status)
    except ValueError:
        status = None
    if status is None or status == TraceStatus.RUNNING:
        finals = ", ".join(s.value for s in TraceStatus if s != TraceStatus.RUNNING)
        raise StoreError(f"a trace finishes as one of {finals}")
    return status


def _trace_record(row: sqlite3.Row) -> TraceRecord:
    return TraceRecord(
        trace_id=row["id"], part=row["part_name"], shape=row["shape"],
        outline_table_m=json.loads(row["outline_table_m"]),
        table_origin_m=(row["table_origin_x_m"], row["table_origin_y_m"]),
        probe_radius_m=row["probe_radius_m"], profile=row["profile"],
        algorithm=row["algorithm"], parameters=json.loads(row["parameters"]), seed=row["seed"],
        status=TraceStatus(row["status"]), started_utc=row["started_utc"],
        finished_utc=row["finished_utc"], metrics=json.loads(row["metrics"]),
        points=row["point_count"])
