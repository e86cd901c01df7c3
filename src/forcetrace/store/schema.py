"""The part library's SQLite schema and its version.

Points are stored as REAL columns (IEEE-754 doubles, so every float round-trips exactly);
parameters, metrics and outlines are JSON text. Deleting a trace deletes its points and events.
"""

from __future__ import annotations

import sqlite3

SCHEMA_VERSION = 1
"""Bump when the tables change, and add the migration step to ``MIGRATIONS``."""

STATUSES = ("running", "complete", "aborted", "failed")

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
    status TEXT NOT NULL CHECK (status IN ({", ".join(repr(s) for s in STATUSES)})),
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
