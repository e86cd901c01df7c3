"""What the part library hands back: frozen records of traces, parts and events."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

from forcetrace.contour import TraceStatus
from forcetrace.strictjson import dumps as strict_dumps
from forcetrace.strictjson import finite

if TYPE_CHECKING:  # shapely loads when an outline is asked for (fast --help)
    from shapely.geometry import Polygon


@dataclass(frozen=True)
class TraceRecord:
    """One stored trace's metadata (not its points).

    Attributes:
        trace_id: The library's id of the trace.
        part: Name of the part the trace belongs to, or None.
        shape: Name (or file) of the traced shape.
        outline_table_m: True object outline, vertices [[x, y], ...] in [m] in the table frame,
            or None (traced without a known outline).
        table_origin_m: (x, y) of the force-table frame in the base frame [m].
        probe_radius_m: Radius of the probe tip [m].
        profile: Workstation profile ("ideal", "paper", ...), or None: unknown (a trace over
            serial devices).
        algorithm: Tracing algorithm ("paper", ...).
        parameters: The tracer's configuration, as given to ``begin_trace``.
        seed: Random seed of the run, or None.
        status: How the trace ended; RUNNING if it is still running or its process died.
        started_utc: Start time, ISO 8601 in UTC.
        finished_utc: Finish time, ISO 8601 in UTC, or None while running.
        metrics: Metrics given to ``finish_trace`` (empty until then).
        points: Number of recorded points.
        faults_injected: Faults injected into the simulated workstation, {kind: count}, or
            None if none were asked for.
        calibration_id: Id of the arm calibration the tracer used, or None.
        damage: What is wrong with the stored row if part of it cannot be read (bad JSON,
            a non-finite number, ...), else None. A damaged record is listed, never raised.
    """

    trace_id: int
    part: str | None
    shape: str
    outline_table_m: list[list[float]] | None
    table_origin_m: tuple[float, float]
    probe_radius_m: float
    profile: str | None
    algorithm: str
    parameters: dict[str, Any]
    seed: int | None
    status: TraceStatus
    started_utc: str
    finished_utc: str | None
    metrics: dict[str, Any] = field(default_factory=dict)
    points: int = 0
    faults_injected: dict[str, int] | None = None
    calibration_id: int | None = None
    damage: str | None = None

    def outline_base(self) -> Polygon | None:
        """The true object outline placed in the base frame, coordinates in [m]; None if the
        trace was made without one (no truth stored, or an imported contour)."""
        from shapely.affinity import translate
        from shapely.geometry import Polygon

        if not self.outline_table_m or len(self.outline_table_m) < 3:
            return None
        polygon = Polygon(self.outline_table_m)
        return translate(polygon, xoff=self.table_origin_m[0], yoff=self.table_origin_m[1])

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict; non-finite floats become None (JSON has no NaN)."""
        data = asdict(self)
        data["status"] = str(self.status)
        data["table_origin_m"] = list(self.table_origin_m)
        return finite(data)


@dataclass(frozen=True)
class PartRecord:
    """A named part and how many traces it groups.

    Attributes:
        name: The part's name.
        traces: Number of traces assigned to it.
        created_utc: When the part was first named, ISO 8601 in UTC.
    """

    name: str
    traces: int
    created_utc: str


@dataclass(frozen=True)
class EventRecord:
    """One event of a trace (contact, loss, recovery, band_correction, fault, ...).

    Attributes:
        kind: What happened.
        t_s: Workstation time of the event [s].
        detail: Free text.
        recorded_utc: Wall-clock time it was stored, ISO 8601 in UTC.
    """

    kind: str
    t_s: float
    detail: str
    recorded_utc: str


def finite_json(value: Any) -> Any:
    """Replace NaN and infinities in a JSON-like structure by None (`forcetrace.strictjson`)."""
    return finite(value)


def dumps(value: Any) -> str:
    """Strict JSON text of a parameters/metrics dict (keys sorted; NaN stored as null)."""
    return strict_dumps(value, sort_keys=True)


def require_sound(record: TraceRecord) -> TraceRecord:
    """The record itself, or StoreError if its row is damaged (before anything uses it)."""
    if record.damage:
        from forcetrace.errors import StoreError

        raise StoreError(f"trace {record.trace_id} is damaged ({record.damage}); it can be listed "
                         "and deleted, not used")
    return record
