"""The part library: traces, their points and events, parts and calibrations in one SQLite file.

Durable recording (issue 6): the file is in WAL journal mode with ``synchronous=FULL`` and every
``add_point`` / ``add_event`` is its own committed transaction, so a process killed at any moment
leaves a sound file holding every point recorded before the kill (the trace stays "running",
i.e. incomplete). Readers open the same file while a writer records (WAL lets them).

Never lose or merge a trace (issue 14): ids are never reused (AUTOINCREMENT); a trace that a
live process is still recording cannot be deleted; a damaged row is listed as damaged
(`TraceRecord.damage`), never an exception for the whole library; a library in a read-only
folder can still be read.
"""

from __future__ import annotations

import json
import logging
import math
import os
import socket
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


_LOG = logging.getLogger("forcetrace.store")
"""Says (on stderr, unless configured otherwise) what an upgrade of an older file changed."""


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
        self.upgrade_notes: list[str] = []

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
        connection = self._sqlite_open(f"mode={'ro' if self.readonly else 'rwc'}")
        if self.readonly and not os.access(self.path.parent.resolve(), os.W_OK):
            # A WAL file needs its -shm beside it; in a folder nobody can write, nobody can be
            # writing either, so the file is opened as immutable (no -shm needed).
            try:
                connection.execute("SELECT count(*) FROM sqlite_master").fetchone()
            except sqlite3.OperationalError:
                connection.close()
                connection = self._sqlite_open("mode=ro&immutable=1")
        return connection

    def _sqlite_open(self, query: str) -> sqlite3.Connection:
        target = f"file:{quote(str(self.path.resolve()))}?{query}"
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
            for statement in schema.SCHEMA.split(";"):
                if statement.strip():
                    connection.execute(statement)

    def _check_version(self) -> None:
        found = schema.version(self._conn)
        if found < schema.SCHEMA_VERSION and found in schema.MIGRATIONS:
            if self.readonly:
                if not self._upgrade_beside():
                    return  # cannot be written: read as it is (the newer columns read as missing)
            else:
                self._migrate()
            found = schema.version(self._conn)
        if found != schema.SCHEMA_VERSION:
            raise StoreError(f"{self.path}: part library schema version {found}; this forcetrace "
                             f"reads version {schema.SCHEMA_VERSION}")

    def _upgrade_beside(self) -> bool:
        """Upgrade an older file that a read-only open found, through a writable connection of
        its own (a reader of an old file gets what a writer would); False if the file or its
        folder cannot be written (then it is read as it is)."""
        if not (os.access(self.path, os.W_OK) and os.access(self.path.parent.resolve(), os.W_OK)):
            return False
        with Library.open(self.path, timeout_s=self.timeout_s) as writer:
            self.upgrade_notes = writer.upgrade_notes
        return True

    def _migrate(self) -> None:
        """Bring an older file up to SCHEMA_VERSION, one committed step per version."""
        connection = self._conn
        connection.execute("PRAGMA foreign_keys = OFF")  # a table rebuild must not cascade
        try:
            with self._write("upgrade the part library's schema"):
                first = found = schema.version(connection)
                repairs: list[str] = []
                while found in schema.MIGRATIONS:
                    if found == 1:
                        repairs += _repair_v1_json(connection)
                    for statement in schema.MIGRATIONS[found]:
                        connection.execute(statement)
                    found = schema.version(connection)
                problems = connection.execute("PRAGMA foreign_key_check").fetchall()
                if problems:
                    raise StoreError(f"{self.path}: schema upgrade left {len(problems)} dangling "
                                     "references; the file is unchanged")
        finally:
            connection.execute("PRAGMA foreign_keys = ON")
        self.upgrade_notes = [f"upgraded part library {self.path} from schema version {first} to "
                              f"{found}" + (f": {'; '.join(repairs)}" if repairs else "")]
        _LOG.warning("forcetrace: %s", self.upgrade_notes[0])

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

    def begin_trace(self, *, shape: str, outline_table_m: list[list[float]] | None,
                    table_origin_m: tuple[float, float], probe_radius_m: float, profile: str | None,
                    algorithm: str, parameters: dict, seed: int | None = None,
                    part: str | None = None, faults_injected: dict[str, int] | None = None,
                    calibration_id: int | None = None) -> int:
        """Start recording a trace (status "running", start time now in UTC).

        Args:
            shape: Name or file of the traced shape.
            outline_table_m: True outline vertices, shape (n, 2), in [m] in the table frame;
                empty or None when no outline is known (an imported contour, a part nobody
                described): none is stored.
            table_origin_m: (x, y) of the table frame in the base frame [m].
            probe_radius_m: Probe tip radius [m].
            profile: Workstation profile name, or None when it is unknown (serial devices: a
                real workstation has no simulated profile).
            algorithm: Tracing algorithm name.
            parameters: The tracer's configuration (JSON-serialisable; numpy values allowed).
            seed: Random seed, or None.
            part: Name of a part to group the trace under (created if new), or None.
            faults_injected: Faults injected into the simulated workstation {kind: count} (may
                be updated by `finish_trace`), or None.
            calibration_id: The arm calibration the tracer uses, or None.

        Returns:
            The new trace id (never one given out before in this file).
        """
        outline_table_m = [] if outline_table_m is None else outline_table_m
        outline = np.asarray(outline_table_m, dtype=float).reshape(-1, 2) if len(
            outline_table_m) == 0 else np.asarray(outline_table_m, dtype=float)
        if outline.ndim != 2 or outline.shape[1] != 2 or 0 < len(outline) < 3:
            raise StoreError(f"outline_table_m must be at least 3 [x, y] vertices (or none: no "
                             f"known outline), got shape {outline.shape}")
        origin = tuple(float(v) for v in table_origin_m)
        if len(origin) != 2 or not all(math.isfinite(v) for v in origin):
            raise StoreError(f"table_origin_m must be finite (x, y) [m], got {table_origin_m!r}")
        if not np.all(np.isfinite(outline)):
            raise StoreError("outline_table_m must be finite numbers [m]")
        with self._write("begin a trace") as connection:
            part_id = self._part_id(connection, part)
            cursor = connection.execute(
                "INSERT INTO traces (part_id, shape, outline_table_m, table_origin_x_m, "
                "table_origin_y_m, probe_radius_m, profile, algorithm, parameters, seed, status, "
                "started_utc, faults_injected, calibration_id, recorder_pid, recorder_host) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, 'running', ?, ?, ?, ?, ?)",
                (part_id, shape, dumps(outline.tolist()), *origin, float(probe_radius_m),
                 profile, algorithm, dumps(parameters), seed, utc_now(),
                 None if faults_injected is None else dumps(faults_injected), calibration_id,
                 os.getpid(), socket.gethostname()))
            return int(_row_id(cursor.lastrowid))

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
        require_event_kind(kind)
        with self._write(f"record an event of trace {trace_id}") as connection:
            self._require_trace(connection, trace_id)
            connection.execute(
                "INSERT INTO events (trace_id, kind, t_s, detail, recorded_utc) "
                "VALUES (?, ?, ?, ?, ?)", (trace_id, kind, float(t_s), detail, utc_now()))

    def finish_trace(self, trace_id: int, status: TraceStatus, metrics: dict, *,
                     faults_injected: dict[str, int] | None = None,
                     positions_m: np.ndarray | None = None) -> None:
        """Close a running trace with its final status and metrics (finish time now, UTC).

        Args:
            trace_id: The trace.
            status: complete, aborted or failed.
            metrics: JSON-ready figures (NaN and infinities are stored as null).
            faults_injected: What the fault injection actually did {kind: count}; replaces
                what `begin_trace` stored when given.
            positions_m: The algorithm's finished Cartesian points, (n, 3) [m] in the base
                frame, one per recorded point in order (e.g. the improved algorithm's
                compensated probe centres): they replace the recorded x, y, z in the same
                transaction; joint angles, forces and times stay as recorded.

        Raises:
            StoreError: positions_m does not have one row per recorded point.
        """
        status = _final_status(status)
        with self._write(f"finish trace {trace_id}") as connection:
            self._require_running(connection, trace_id)
            if positions_m is not None:
                self._replace_positions(connection, trace_id, np.asarray(positions_m, dtype=float))
            connection.execute(
                "UPDATE traces SET status = ?, metrics = ?, finished_utc = ? WHERE id = ?",
                (str(status), dumps(metrics), utc_now(), trace_id))
            if faults_injected is not None:
                connection.execute("UPDATE traces SET faults_injected = ? WHERE id = ?",
                                   (dumps(faults_injected), trace_id))

    def _replace_positions(self, connection: sqlite3.Connection, trace_id: int,
                           positions_m: np.ndarray) -> None:
        count = connection.execute("SELECT count(*) FROM points WHERE trace_id = ?",
                                   (trace_id,)).fetchone()[0]
        if positions_m.shape != (count, 3):
            raise StoreError(f"trace {trace_id} has {count} points; give {count} finished positions "
                             f"(n, 3), not {positions_m.shape}")
        connection.executemany("UPDATE points SET x_m = ?, y_m = ?, z_m = ? WHERE trace_id = ? AND idx = ?",
                               [(float(x), float(y), float(z), trace_id, i)
                                for i, (x, y, z) in enumerate(positions_m)])

    def delete_trace(self, trace_id: int) -> None:
        """Delete a trace with its points and events.

        Raises:
            StoreError: no such trace, or a live process is still recording it (a trace left
                "running" by a process that died can be deleted).
        """
        with self._write(f"delete trace {trace_id}") as connection:
            self._require_trace(connection, trace_id)
            recorder = self._live_recorder(connection, trace_id)
            if recorder is not None:
                raise StoreError(f"trace {trace_id} is still being recorded by process {recorder} "
                                 "on this machine; let it finish or stop it (Ctrl-C) first")
            connection.execute("DELETE FROM traces WHERE id = ?", (trace_id,))

    def _live_recorder(self, connection: sqlite3.Connection, trace_id: int) -> int | None:
        """The pid of the live process on this host recording a running trace, else None."""
        row = connection.execute("SELECT * FROM traces WHERE id = ?", (trace_id,)).fetchone()
        if row is None or row["status"] != TraceStatus.RUNNING:
            return None
        keys = row.keys()
        pid = row["recorder_pid"] if "recorder_pid" in keys else None
        host = row["recorder_host"] if "recorder_host" in keys else None
        if not isinstance(pid, int) or host != socket.gethostname():
            return None
        return pid if _process_alive(pid) else None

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
        rows = self._read(f"SELECT idx, {', '.join(schema.POINT_COLUMNS)} FROM points "
                          "WHERE trace_id = ? ORDER BY idx", (trace_id,))
        return Contour(points=[_point(row, trace_id) for row in rows], status=record.status)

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
            return int(_row_id(cursor.lastrowid))

    def latest_calibration(self, arm_key: str) -> dict[str, Any] | None:
        """The newest calibration of an arm as {id, arm_key, parameters, residual_mm,
        created_utc}, or None if it has none."""
        rows = self._read("SELECT * FROM calibrations WHERE arm_key = ? ORDER BY id DESC LIMIT 1",
                          (arm_key,))
        if not rows:
            return None
        row = rows[0]
        try:
            parameters = json.loads(row["parameters"])
        except (TypeError, ValueError) as error:
            raise StoreError(f"{self.path}: calibration {row['id']} is damaged (parameters are not "
                             f"JSON: {error})") from None
        return {"id": row["id"], "arm_key": row["arm_key"], "parameters": parameters,
                "residual_mm": row["residual_mm"], "created_utc": row["created_utc"]}

    def calibration_residual_mm(self, calibration_id: int) -> float | None:
        """The residual [mm] of calibration `calibration_id` (rms distance of its reference
        points to the known path after the fit), or None if there is no such calibration."""
        rows = self._read("SELECT residual_mm FROM calibrations WHERE id = ?", (int(calibration_id),))
        value = rows[0]["residual_mm"] if rows else None
        return float(value) if isinstance(value, (int, float)) else None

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


def require_event_kind(kind: str) -> None:
    """Raise StoreError unless `kind` names an event (a non-empty string)."""
    if not kind:
        raise StoreError("an event needs a kind (contact, loss, recovery, ...)")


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


def _process_alive(pid: int) -> bool:
    """True if a process with this pid exists on this machine."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return pid > 0
    return True


def _point(row: sqlite3.Row, trace_id: int) -> ContourPoint:
    """A stored point (idx, then POINT_COLUMNS); StoreError naming it if a value is not a
    finite number."""
    raw = tuple(row)[1:]
    bad = [name for name, v in zip(schema.POINT_COLUMNS, raw)
           if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)]
    if bad:
        raise StoreError(f"point {row[0]} of trace {trace_id} is damaged: {', '.join(bad)} "
                         "not a finite number")
    values = np.array(raw, dtype=float)
    return ContourPoint(q_rad=values[0:5], p_base_m=values[5:8], f_base_n=values[8:11],
                        t_s=float(values[11]))


def _row_id(row_id: int | None) -> int:
    """The id SQLite gave an inserted row (always set after an INSERT)."""
    if row_id is None:
        raise StoreError("the part library did not return the new row's id")
    return row_id


def _final_status(status: TraceStatus | str) -> TraceStatus:
    try:
        final: TraceStatus | None = TraceStatus(status)
    except ValueError:
        final = None
    if final is None or final == TraceStatus.RUNNING:
        finals = ", ".join(s.value for s in TraceStatus if s != TraceStatus.RUNNING)
        raise StoreError(f"a trace finishes as one of {finals}")
    return final


def _trace_record(row: sqlite3.Row) -> TraceRecord:
    """A record of a stored row; what cannot be read is named in ``damage`` (never raised)."""
    damage: list[str] = []
    keys = row.keys()

    def decoded(column: str, kind: type, default: Any) -> Any:
        text = row[column] if column in keys else None
        if text is None and column in ("faults_injected",):
            return default
        try:
            value = json.loads(text, parse_constant=_no_constant)  # type: ignore[arg-type]  # None: TypeError below
        except (TypeError, ValueError):
            damage.append(f"{column} is not strict JSON")
            return default
        if not isinstance(value, kind):
            damage.append(f"{column} is not a JSON {kind.__name__}")
            return default
        return value

    def number(column: str) -> float:
        value = row[column]
        if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
            return float(value)
        damage.append(f"{column} is {value!r}, not a finite number")
        return float("nan")

    outline = decoded("outline_table_m", list, [])
    if outline and not _is_outline(outline):
        damage.append("outline_table_m is not a list of [x, y] numbers")
        outline = []
    try:
        status = TraceStatus(row["status"])
    except ValueError:
        damage.append(f"status {row['status']!r} is unknown")
        status = TraceStatus.FAILED
    return TraceRecord(
        trace_id=row["id"], part=row["part_name"], shape=str(row["shape"]),
        outline_table_m=outline,
        table_origin_m=(number("table_origin_x_m"), number("table_origin_y_m")),
        probe_radius_m=number("probe_radius_m"),
        profile=None if row["profile"] is None else str(row["profile"]),
        algorithm=str(row["algorithm"]), parameters=decoded("parameters", dict, {}),
        seed=row["seed"] if isinstance(row["seed"], int) else None,
        status=status, started_utc=str(row["started_utc"]),
        finished_utc=row["finished_utc"], metrics=decoded("metrics", dict, {}),
        points=row["point_count"], faults_injected=decoded("faults_injected", dict, None),
        calibration_id=row["calibration_id"] if "calibration_id" in keys else None,
        damage="; ".join(damage) or None)


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON")


def _is_outline(value: list) -> bool:
    return all(isinstance(p, list) and len(p) == 2 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in p)
        for p in value)


def _repair_v1_json(connection: sqlite3.Connection) -> list[str]:
    """Make every JSON column of a version-1 traces table strict JSON, before version 2's checks
    copy it: NaN and infinities (which version 1 stored) become null; text that is no JSON at all
    is kept as a JSON string (nothing lost; the trace then lists as damaged and can be deleted).

    Returns:
        What was changed, in words (empty: nothing).
    """
    repaired: dict[str, list[int]] = {}
    kept: dict[str, list[int]] = {}
    for column in schema.JSON_COLUMNS_V1:
        rows = connection.execute(f"SELECT id, {column} FROM traces WHERE NOT json_valid({column})"
                                  f" OR {column} IS NULL").fetchall()
        for trace_id, text in rows:
            try:
                fixed = dumps(json.loads(text))  # Python's reader takes NaN/Infinity; dumps: null
                repaired.setdefault(column, []).append(trace_id)
            except (TypeError, ValueError, RecursionError):
                fixed = json.dumps("" if text is None else str(text))
                kept.setdefault(column, []).append(trace_id)
            connection.execute(f"UPDATE traces SET {column} = ? WHERE id = ?", (fixed, trace_id))
    notes = [f"{column} of trace(s) {_ids(ids)}: NaN/Infinity stored as null"
             for column, ids in repaired.items()]
    notes += [f"{column} of trace(s) {_ids(ids)} is not JSON: kept as text, the trace is listed as "
              "damaged (`forcetrace parts delete ID` removes it)" for column, ids in kept.items()]
    return notes


def _ids(ids: list[int]) -> str:
    shown = ", ".join(str(i) for i in ids[:10])
    return shown + (f" and {len(ids) - 10} more" if len(ids) > 10 else "")
