"""The part library's SQLite schema and its version.

Points are stored as REAL columns (IEEE-754 doubles, so every float round-trips exactly);
parameters, metrics and outlines are strict JSON text (``json_valid``: no NaN). Deleting a trace
deletes its points and events. Trace ids are AUTOINCREMENT: an id is never given out twice, so
points recorded under an id always belong to one trace, even after a delete (version 2).
"""

from __future__ import annotations

import sqlite3

SCHEMA_VERSION = 3
"""Bump when the tables change, and add the migration step to ``MIGRATIONS``."""

STATUSES = ("running", "complete", "aborted", "failed")

_STATUS_CHECK = f"status IN ({', '.join(repr(s) for s in STATUSES)})"

TRACE_COLUMNS_V1 = ("id", "part_id", "shape", "outline_table_m", "table_origin_x_m",
                    "table_origin_y_m", "probe_radius_m", "profile", "algorithm", "parameters",
                    "seed", "status", "started_utc", "finished_utc", "metrics")


def _traces_table(name: str) -> str:
    """The traces table of version 3 under `name` (AUTOINCREMENT ids, strict JSON columns,
    what was injected and which calibration was used, who is recording it; since version 3 the
    profile may be NULL: unknown, as for a trace over serial devices)."""
    return f"""CREATE TABLE {name} (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    part_id INTEGER REFERENCES parts(id) ON DELETE SET NULL,
    shape TEXT NOT NULL,
    outline_table_m TEXT NOT NULL CHECK (json_valid(outline_table_m)),
    table_origin_x_m REAL NOT NULL,
    table_origin_y_m REAL NOT NULL,
    probe_radius_m REAL NOT NULL,
    profile TEXT,
    algorithm TEXT NOT NULL,
    parameters TEXT NOT NULL CHECK (json_valid(parameters)),
    seed INTEGER,
    status TEXT NOT NULL CHECK ({_STATUS_CHECK}),
    started_utc TEXT NOT NULL,
    finished_utc TEXT,
    metrics TEXT NOT NULL DEFAULT '{{}}' CHECK (json_valid(metrics)),
    faults_injected TEXT CHECK (faults_injected IS NULL OR json_valid(faults_injected)),
    calibration_id INTEGER,
    recorder_pid INTEGER,
    recorder_host TEXT
)"""


TRACES_V3 = _traces_table("traces") + ";"

TRACE_COLUMNS_V2 = (*TRACE_COLUMNS_V1, "faults_injected", "calibration_id", "recorder_pid",
                    "recorder_host")

MIGRATIONS = {
    1: [_traces_table("traces_v2"),
        f"INSERT INTO traces_v2 ({', '.join(TRACE_COLUMNS_V1)}) "
        f"SELECT {', '.join(TRACE_COLUMNS_V1)} FROM traces",
        "DROP TABLE traces",
        "ALTER TABLE traces_v2 RENAME TO traces",
        "CREATE INDEX traces_part ON traces(part_id)",
        "UPDATE schema_version SET version = 2"],
    2: [_traces_table("traces_v3"),  # the same table, its profile nullable
        f"INSERT INTO traces_v3 ({', '.join(TRACE_COLUMNS_V2)}) "
        f"SELECT {', '.join(TRACE_COLUMNS_V2)} FROM traces",
        "DROP TABLE traces",
        "ALTER TABLE traces_v3 RENAME TO traces",
        "CREATE INDEX traces_part ON traces(part_id)",
        "UPDATE schema_version SET version = 3"],
}
"""Statements taking a file of version N to N + 1 (run in one transaction, foreign keys off)."""

SCHEMA = f"""
CREATE TABLE schema_version (
    version INTEGER NOT NULL
);
CREATE TABLE parts (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE CHECK (length(name) > 0),
    created_utc TEXT NOT NULL
);
{TRACES_V3}
CREATE INDEX traces_part ON traces(part_id);
CREATE TABLE points (
    trace_id INTEGER NOT NULL REFERENCES traces(id) ON DELETE CASCADE,
    idx INTEGER NOT NULL,
    q1_rad REAL NOT NULL, q2_rad REAL NOT NULL, q3_rad REAL NOT NULL,
    q4_rad REAL NOT NULL, q5_rad REAL NOT NULL,
    x_m REAL NOT NULL, y_m REAL NOT NULL, z_m REAL NOT NULL,
    fx_n REAL NOT NULL, fy_n REAL NOT NULL, fz_n REAL NOT NULL,
    t_s REAL NOT NULL,
    PRIMARY KEY (trace_id, idx)
) WITHOUT ROWID;
CREATE TABLE events (
    id INTEGER PRIMARY KEY,
    trace_id INTEGER NOT NULL REFERENCES traces(id) ON DELETE CASCADE,
    kind TEXT NOT NULL CHECK (length(kind) > 0),
    t_s REAL NOT NULL,
    detail TEXT NOT NULL DEFAULT '',
    recorded_utc TEXT NOT NULL
);
CREATE INDEX events_trace ON events(trace_id);
CREATE TABLE calibrations (
    id INTEGER PRIMARY KEY,
    arm_key TEXT NOT NULL CHECK (length(arm_key) > 0),
    parameters TEXT NOT NULL,
    residual_mm REAL NOT NULL,
    created_utc TEXT NOT NULL
);
CREATE INDEX calibrations_arm ON calibrations(arm_key, id);
INSERT INTO schema_version (version) VALUES (3);
"""

# The schema of version 1 (the release before AUTOINCREMENT ids and strict JSON columns), as
# that release created it: kept so that upgrades are tested on a file built from it.
SCHEMA_V1 = f"""
CREATE TABLE schema_version (
    version INTEGER NOT NULL
);
CREATE TABLE parts (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE CHECK (length(name) > 0),
    created_utc TEXT NOT NULL
);
CREATE TABLE traces (
    id INTEGER PRIMARY KEY,
    part_id INTEGER REFERENCES parts(id) ON DELETE SET NULL,
    shape TEXT NOT NULL,
    outline_table_m TEXT NOT NULL,
    table_origin_x_m REAL NOT NULL,
    table_origin_y_m REAL NOT NULL,
    probe_radius_m REAL NOT NULL,
    profile TEXT NOT NULL,
    algorithm TEXT NOT NULL,
    parameters TEXT NOT NULL,
    seed INTEGER,
    status TEXT NOT NULL CHECK (status IN ({', '.join(repr(s) for s in STATUSES)})),
    started_utc TEXT NOT NULL,
    finished_utc TEXT,
    metrics TEXT NOT NULL DEFAULT '{{}}'
);
CREATE INDEX traces_part ON traces(part_id);
CREATE TABLE points (
    trace_id INTEGER NOT NULL REFERENCES traces(id) ON DELETE CASCADE,
    idx INTEGER NOT NULL,
    q1_rad REAL NOT NULL, q2_rad REAL NOT NULL, q3_rad REAL NOT NULL,
    q4_rad REAL NOT NULL, q5_rad REAL NOT NULL,
    x_m REAL NOT NULL, y_m REAL NOT NULL, z_m REAL NOT NULL,
    fx_n REAL NOT NULL, fy_n REAL NOT NULL, fz_n REAL NOT NULL,
    t_s REAL NOT NULL,
    PRIMARY KEY (trace_id, idx)
) WITHOUT ROWID;
CREATE TABLE events (
    id INTEGER PRIMARY KEY,
    trace_id INTEGER NOT NULL REFERENCES traces(id) ON DELETE CASCADE,
    kind TEXT NOT NULL CHECK (length(kind) > 0),
    t_s REAL NOT NULL,
    detail TEXT NOT NULL DEFAULT '',
    recorded_utc TEXT NOT NULL
);
CREATE INDEX events_trace ON events(trace_id);
CREATE TABLE calibrations (
    id INTEGER PRIMARY KEY,
    arm_key TEXT NOT NULL CHECK (length(arm_key) > 0),
    parameters TEXT NOT NULL,
    residual_mm REAL NOT NULL,
    created_utc TEXT NOT NULL
);
CREATE INDEX calibrations_arm ON calibrations(arm_key, id);
INSERT INTO schema_version (version) VALUES (1);
"""
"""The SQL of a version-1 part library (its JSON columns unchecked: that release stored NaN)."""

JSON_COLUMNS_V1 = ("outline_table_m", "parameters", "metrics")
"""The traces columns that version 2 checks with json_valid (version 1 did not)."""


POINT_COLUMNS = ("q1_rad", "q2_rad", "q3_rad", "q4_rad", "q5_rad", "x_m", "y_m", "z_m",
                 "fx_n", "fy_n", "fz_n", "t_s")


def has_schema(connection: sqlite3.Connection) -> bool:
    """True if the database already holds the schema_version table."""
    row = connection.execute(
        "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = 'schema_version'"
    ).fetchone()
    return bool(row[0])


def is_empty(connection: sqlite3.Connection) -> bool:
    """True if the database has no tables at all (a new file)."""
    return connection.execute("SELECT count(*) FROM sqlite_master").fetchone()[0] == 0


def version(connection: sqlite3.Connection) -> int:
    """The schema version recorded in the file."""
    row = connection.execute("SELECT max(version) FROM schema_version").fetchone()
    return int(row[0] or 0)
