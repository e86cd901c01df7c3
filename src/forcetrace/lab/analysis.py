"""The analysis exercise's figures (paper, "Analysis Of Results"): shrink, edge distortion,
jaggedness, chatter, retrace time, measured from a run's points against the part's drawing.

The same measurement as `forcetrace analyze` (`forcetrace.analysis.findings`): the shrink is the
true extent minus the recorded extent of the probe-centre path; the edge distortion and the
jaggedness come from the signed deviation of each point from the true path after a rigid best
fit, split by a moving average over 10 mm of path (the broad part, its peak-to-peak the edge
distortion) and what is left (its rms the jaggedness).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from shapely.geometry import Polygon

from forcetrace.analysis.findings import MIN_POINTS, deviation_of_points

FIGURES = ("x_shrink_mm", "y_shrink_mm", "edge_distortion_mm", "jaggedness_mm", "chatter_oz",
           "retrace_time_ratio")
"""The figures a student reports, in analysis.toml's order."""


def figures(p_xy_m: np.ndarray, forces_oz: np.ndarray, outline_base: Polygon, *, probe_radius_m: float,
            retrace_time_s: float | None, trace_time_s: float) -> dict[str, float | None]:
    """The analysis figures of one run (None where there are too few points or no retrace).

    Args:
        p_xy_m: Recorded probe-centre points, (n, 2) [m] in the base frame.
        forces_oz: |F_xy| at each point, (n,) [oz].
        outline_base: The part's true outline [m] in the base frame.
        probe_radius_m: Probe tip radius [m].
        retrace_time_s: The retrace's time [s], or None.
        trace_time_s: The trace's time [s].
    """
    from forcetrace.evaluation.metrics import probe_centre_path

    out: dict[str, float | None] = dict.fromkeys(FIGURES)
    if retrace_time_s is not None and trace_time_s > 0:
        out["retrace_time_ratio"] = float(retrace_time_s / trace_time_s)
    if len(forces_oz) >= 2:
        out["chatter_oz"] = float(np.std(forces_oz))
    p_xy = np.asarray(p_xy_m, dtype=float).reshape(-1, 2)
    if len(p_xy) < MIN_POINTS:
        return out
    x0, y0, x1, y1 = probe_centre_path(outline_base, probe_radius_m).bounds
    out["x_shrink_mm"] = float(((x1 - x0) - np.ptp(p_xy[:, 0])) * 1e3)
    out["y_shrink_mm"] = float(((y1 - y0) - np.ptp(p_xy[:, 1])) * 1e3)
    deviation = deviation_of_points(p_xy, np.asarray(forces_oz, dtype=float), outline_base,
                                    probe_radius_m=probe_radius_m)
    out["edge_distortion_mm"] = float(np.ptp(deviation.broad_mm))
    out["jaggedness_mm"] = float(np.sqrt(np.mean(deviation.jagged_mm ** 2)))
    return out


REPORTED = {"compliant": ("x_shrink_mm", "y_shrink_mm", "edge_distortion_mm", "jaggedness_mm", "chatter_oz",
                          "retrace_time_ratio"),
            "stiff": ("peak_force_oz", "readings_in_band")}
"""analysis.toml's figures by run: the compliant probe's, and the hard probe's."""

RUNS = {"compliant": ("square", "compliant"), "stiff": ("square", "stiff")}
"""Which `lab run` each table of analysis.toml reports: (part, probe)."""


def measured(run: dict[str, Any]) -> dict[str, float | None]:
    """The reported figures of one saved run, measured from its points against the lab part's
    drawing (not from figures the run file claims)."""
    from forcetrace.evaluation.metrics import Truth
    from forcetrace.lab.lab_parts import report_part
    from forcetrace.sim import DEFAULT_TABLE_ORIGIN_M
    from forcetrace.sim.profile import Profile

    part = report_part(str(run["part"])).with_probe(str(run["probe"]))
    radius = Profile.named(part.profile).with_probe(part.probe).probe_radius_m
    outline = Truth.of_shape(part.shape, DEFAULT_TABLE_ORIGIN_M).outline_base
    p_xy = np.asarray(run["p_xy_m"], dtype=float).reshape(-1, 2)
    forces = np.asarray(run["f_oz"], dtype=float)
    out: dict[str, float | None] = dict(figures(p_xy, forces, outline, probe_radius_m=radius,
                                                retrace_time_s=run.get("retrace_time_s"),
                                                trace_time_s=float(run["sim_time_s"])))
    out["peak_force_oz"] = float(run["max_force_oz"])
    out["readings_in_band"] = float(run["reading_band_fraction"])
    return out


def fill_reference_analysis(workspace: Path) -> dict[str, dict[str, float | None]]:
    """For an instructor's workspace: make the two runs with the reference tracer (`lab run`)
    and write the figures measured from them into analysis.toml."""
    from forcetrace.lab.runs import run_file, trace_and_save

    values: dict[str, dict[str, float | None]] = {}
    for table, (part, probe) in RUNS.items():
        trace_and_save(workspace, part=part, probe=probe, params=[])
        run = json.loads(run_file(workspace, part, probe).read_text(encoding="utf-8"))
        figures_now = measured(run)
        values[table] = {key: figures_now[key] for key in REPORTED[table]}
    path = workspace / "analysis.toml"
    text = path.read_text(encoding="utf-8")
    for table, figures_now in values.items():
        section = text.index(f"[{table}]")
        for key, value in figures_now.items():
            start = text.index(f"{key} = ", section)
            end = text.index("\n", start)
            text = text[:start] + f"{key} = {_toml_number(value)}" + text[end:]
    path.write_text(text, encoding="utf-8")
    return values


def _toml_number(value: float | None) -> str:
    return "nan" if value is None or not np.isfinite(value) else f"{value:.4g}"
