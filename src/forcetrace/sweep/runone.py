"""One run of a sweep on a worker: a row, never an exception.

`run_one` is the sweep's only contact with the tracing code, and goes the way `forcetrace trace`
goes, without the part library: the placed shape, the workstation, its faults, the algorithm
resolved from the spec's text (`forcetrace.algorithms.resolve`, a plug-in as well) and built
for the arm (`build_for_arm`, from the arm's calibration), the search and the trace
(`forcetrace.tracing.runner.locate_and_run`, i.e. `forcetrace.tracing.pipeline.run`) and the measurement; so a row's
figures are those `forcetrace trace --json` prints for the same arguments
(`RunSpec.trace_args`). `calibrate_arm` does what `forcetrace calibrate` does; its result
reaches the runs of that arm whose algorithm uses a calibration through Dask (one calibration
per arm), as the part library's newest calibration of the arm reaches `trace`.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import traceback
from contextlib import ExitStack
from typing import Any

import numpy as np

from forcetrace.errors import ForcetraceError
from forcetrace.strictjson import dumps, finite
from forcetrace.sweep.plan import RunSpec

SPEC_COLUMNS = ("run", "shape", "place", "seed", "profile", "algorithm", "reference", "faults")
"""Columns naming the run (its inputs)."""

RESULT_COLUMNS = (
    "exit", "status", "closed", "error", "calibration_residual_mm", "points", "contour_sha256",
    "rms_error_mm", "max_error_mm", "mean_signed_error_mm", "largest_gap_mm",
    "x_extent_error_mm", "y_extent_error_mm", "area_error_mm2", "area_error_fraction",
    "true_perimeter_mm", "band_fraction", "mean_force_oz", "max_force_oz",
    "reading_band_fraction", "message", "moves", "moves_per_mm", "contact_losses",
    "unrecovered_losses", "recoveries", "band_corrections", "jams", "stopped_safely",
    "faults_detected", "faults_injected", "compensated", "raw_rms_error_mm", "raw_max_error_mm",
    "probes", "outline_rms_error_mm", "outline_max_error_mm", "compliance", "probe_radius_m",
    "table_origin_m", "truth", "start", "other", "sim_time_s", "wall_time_s", "cpu_time_s", "worker",
)
"""Columns of the result. Lists and dicts are JSON text; NaN is None (null); figures that
`forcetrace trace --json` prints and this list does not name go, as JSON, into ``other``."""

COLUMNS = SPEC_COLUMNS + RESULT_COLUMNS
"""Every column of a sweep table, in order."""

VARIABLE_COLUMNS = ("wall_time_s", "cpu_time_s", "worker")
"""Columns that depend on where and when a run ran (everything else is a function of the spec)."""

NOT_IN_ROW = ("trace_id", "calibration_id", "compensated_trace_id", "wall_time_s")
"""`trace --json` keys that name part-library records (a sweep has none) or vary by machine."""


def calibrate_arm(profile: str, seed: int, reference: str, arm_toml: str = "") -> dict:
    """Calibrate arm (profile, seed, arm_toml: `RunSpec.arm`) on the reference shape, as
    `forcetrace calibrate` does.

    Returns:
        ``{"parameters": dict, "residual_mm": float}`` (parameters as the part library stores
        and returns them: through its JSON), or ``{"error": "one line"}`` if it could not.
    """
    try:
        from forcetrace.improved.run import calibrate_on
        from forcetrace.shapes import NO_PLACEMENT
        from forcetrace.sim import Workstation
        from forcetrace.sim.part import load_placed_shape

        from forcetrace.sweep.plan import described_arm

        arm = described_arm(arm_toml)
        shape = load_placed_shape(reference, NO_PLACEMENT, profile=profile, geometry=arm.geometry)
        with Workstation.from_profile(profile, shape=shape, seed=seed, arm=arm) as ws:
            fit, _ = calibrate_on(ws, shape)
        return {"parameters": json.loads(dumps(fit.parameters(), sort_keys=True)), "residual_mm": fit.residual_mm}
    except Exception as error:  # noqa: BLE001 - a run's failure is data, not a dead sweep
        return {"error": f"calibration on {reference} failed: {_one_line(error)}"}


def run_one(spec: RunSpec, calibration: dict | None = None) -> dict[str, Any]:
    """Trace one run and return its row (COLUMNS); an exception becomes a row with ``error``.

    Args:
        spec: The run.
        calibration: `calibrate_arm`'s result for an algorithm that uses the arm's calibration
            (the run's ``reference`` is set), else None.
    """
    row: dict[str, Any] = {c: None for c in COLUMNS}
    row.update(run=spec.key, shape=spec.shape, place=spec.place, seed=spec.seed,
               profile=spec.profile, algorithm=spec.algorithm, reference=spec.reference,
               faults=spec.faults, worker=_worker_name())
    t0, cpu0 = time.perf_counter(), time.thread_time()
    try:
        if calibration is not None and "error" in calibration:
            raise _RunFailed(calibration["error"])
        summary, digest = _trace(spec, calibration)
        row.update(row_figures(summary), contour_sha256=digest,
                   calibration_residual_mm=calibration["residual_mm"] if calibration else None)
    except Exception as error:  # noqa: BLE001 - a run's failure is data, not a dead sweep
        row.update(status="error", closed=False, error=_one_line(error),
                   exit=2 if isinstance(error, (ForcetraceError, OSError)) else 1)
    row["wall_time_s"] = time.perf_counter() - t0
    row["cpu_time_s"] = time.thread_time() - cpu0  # this thread's CPU: wall on an idle core
    return row


def row_figures(summary: dict[str, Any]) -> dict[str, Any]:
    """The result columns of a `trace --json` summary (plus ``exit``), as stored in a row."""
    figures = {k: v for k, v in summary.items() if k not in NOT_IN_ROW}
    known = {k: _cell(figures.pop(k)) for k in list(figures) if k in RESULT_COLUMNS}
    known["other"] = _cell(figures) if figures else None
    known["exit"] = 0 if summary.get("closed") else 1
    return known


def contour_digest(q_rad: np.ndarray, p_base_m: np.ndarray, f_base_n: np.ndarray,
                   t_s: np.ndarray) -> str:
    """SHA-256 of a contour's points (joint angles, points, forces, times as float64 bytes):
    equal digests mean the same points to the last bit."""
    h = hashlib.sha256()
    for values in (q_rad, p_base_m, f_base_n, t_s):
        h.update(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return h.hexdigest()


class _RunFailed(ForcetraceError):
    """The run could not start (for example its arm's calibration failed)."""


def _trace(spec: RunSpec, calibration: dict | None) -> tuple[dict[str, Any], str]:
    """`forcetrace trace`'s run without the part library; (summary, digest)."""
    from forcetrace.algorithms import arm_key_for, build_for_arm, resolve
    from forcetrace.contour import TraceStatus
    from forcetrace.evaluation.metrics import Truth, score_outcome
    from forcetrace.hardware.workstation import Devices
    from forcetrace.shapes import parse_placement
    from forcetrace.sim import Workstation
    from forcetrace.sim.faults import parse_faults, with_faults
    from forcetrace.sim.part import load_placed_shape
    from forcetrace.tracing.config import PAPER_CONFIG
    from forcetrace.tracing.ending import one_peak_figure, parked_figures
    from forcetrace.tracing.peaks import PeakLog
    from forcetrace.tracing.runner import check_tall_enough, locate_and_run

    choice = resolve(spec.algorithm)
    arm = spec.arm_description
    shape = load_placed_shape(spec.shape, parse_placement(spec.place), profile=spec.profile,
                              geometry=arm.geometry)
    config = PAPER_CONFIG
    key = arm_key_for("sim", spec.profile, spec.seed, arm)
    with ExitStack() as stack:
        ws: Any = stack.enter_context(Workstation.from_profile(spec.profile, shape=shape,
                                                                seed=spec.seed, arm=arm))
        faults = parse_faults(spec.faults) if spec.faults else ()
        ws, injected = stack.enter_context(with_faults(ws, faults, seed=spec.seed))
        check_tall_enough(shape.height_m, ws.probe_radius_m, config=config)
        algorithm, _ = build_for_arm(choice, _ArmCalibration(key, calibration), arm_key=key,
                                     geometry=ws.nominal_geometry, config=config)
        peaks = PeakLog(ws.sensor, threshold_n=math.inf, on_peak=lambda t_s, f_n: None)
        traced = Devices(ws.arm, peaks, ws.clock, probe_radius_m=ws.probe_radius_m,
                         nominal_geometry=ws.nominal_geometry, table_origin_m=ws.table_origin_m,
                         scene=ws.scene)  # as trace: its peak force counts every reading
        outcome, start = locate_and_run(ws, algorithm, None, config=config, traced=traced)  # no --start
        one_peak_figure(outcome.metrics, peaks)
        outcome.metrics.update(parked_figures(ws, config, ended_early=(
            outcome.result.contour.status is not TraceStatus.COMPLETE)))
        outcome.metrics["start"] = start
        score_outcome(outcome, Truth.of_shape(shape, ws.table_origin_m), probe_radius_m=ws.probe_radius_m)
    if faults:
        outcome.metrics["faults_injected"] = dict(sorted(injected.items()))
    contour = outcome.result.contour
    summary = {"points": len(contour), **outcome.metrics, "probe_radius_m": ws.probe_radius_m,
               "table_origin_m": [float(v) for v in ws.table_origin_m]}
    return summary, contour_digest(contour.q_rad, contour.p_base_m, contour.f_base_n, contour.t_s)


class _ArmCalibration:
    """The `forcetrace.algorithms.CalibrationStore` of one arm in a sweep: its newest calibration
    is `calibrate_arm`'s (kept outside the part library: no id), or it has none."""

    def __init__(self, arm_key: str, calibration: dict | None) -> None:
        self._arm_key, self._calibration = arm_key, calibration

    def latest_calibration(self, arm_key: str) -> dict[str, Any] | None:
        """`calibrate_arm`'s calibration as the part library returns one, if it is this arm's."""
        if self._calibration is None or arm_key != self._arm_key:
            return None
        return {"id": None, "parameters": self._calibration["parameters"],
                "residual_mm": self._calibration["residual_mm"]}


def _cell(value: Any) -> Any:
    """A table cell: None for NaN, JSON text for lists and dicts, plain Python scalars
    (`forcetrace.strictjson`, as `trace --json` prints them)."""
    value = finite(value)
    return dumps(value, sort_keys=True) if isinstance(value, (dict, list)) else value


def _one_line(error: BaseException) -> str:
    """``Type: message`` on one line, with where it was raised for unexpected errors."""
    text = " ".join(str(error).split()) or type(error).__name__
    if isinstance(error, ForcetraceError):
        return text
    where = traceback.extract_tb(error.__traceback__)[-1:] if error.__traceback__ else []
    at = f" (at {where[0].filename.rsplit('/', 1)[-1]}:{where[0].lineno})" if where else ""
    return f"{type(error).__name__}: {text}{at}"


def _worker_name() -> str:
    """The Dask worker running this (its address), or "local" outside a worker."""
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "local"
