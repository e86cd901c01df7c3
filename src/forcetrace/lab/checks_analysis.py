"""Exercise 4 checks: the figures reported in analysis.toml against those measured from the
student's own saved runs (DIR/runs, made by `forcetrace lab run`), recomputed here from the
run's points and the lab part's drawing."""

from __future__ import annotations

import json
import math
import tomllib
from typing import Any

from forcetrace.lab.analysis import REPORTED, RUNS, measured
from forcetrace.lab.runs import run_file
from forcetrace.lab.sandbox import CheckResult, CheckSpec, Context

RELATIVE_TOLERANCE = 0.05
"""A reported figure may differ from the measured one by 5 % ..."""

ABSOLUTE_TOLERANCE = {"oz": 0.05, "mm": 0.02, "ratio": 0.01}
"""... or by this much in its unit, whichever is larger."""


def _run(ctx: Context, table: str) -> dict[str, Any]:
    part, probe = RUNS[table]
    path = run_file(ctx.workspace, part, probe)
    if not path.is_file():
        raise FileNotFoundError(f"no run {path.relative_to(ctx.workspace)}: make it with "
                                f"`forcetrace lab run . --part {part}" + (f" --probe {probe}`" if probe != "compliant" else "`"))
    return dict(json.loads(path.read_text(encoding="utf-8")))


def _reported(ctx: Context) -> dict[str, Any]:
    if "reported" not in ctx.cache:
        with open(ctx.workspace / "analysis.toml", "rb") as handle:
            ctx.cache["reported"] = tomllib.load(handle)
    return dict(ctx.cache["reported"])


def check_runs(ctx: Context) -> CheckResult:
    """Both runs are saved, and the compliant one closed."""
    try:
        compliant = _run(ctx, "compliant")
        _run(ctx, "stiff")
    except FileNotFoundError as error:
        return False, str(error)
    return bool(compliant["closed"]), f"runs/square-compliant.json did not close: {compliant['message']}"


def _tolerance(key: str) -> float:
    unit = "oz" if key.endswith("_oz") else "mm" if key.endswith("_mm") else "ratio"
    return ABSOLUTE_TOLERANCE[unit]


def figures_match(table: str, keys: tuple[str, ...]) -> Any:
    """Check: the reported figures `keys` of [table] match the run's within the tolerance."""
    def check(ctx: Context) -> CheckResult:
        try:
            want = measured(_run(ctx, table))
        except FileNotFoundError as error:
            return False, str(error)
        section = _reported(ctx).get(table) or {}
        for key in keys:
            value = section.get(key)
            truth = want[key]
            if not isinstance(value, (int, float)) or isinstance(value, bool) or math.isnan(value):
                return False, f"analysis.toml [{table}] {key} is not filled in (your run measures {_show(truth)})"
            if truth is None:
                return False, f"[{table}] {key}: your run has too few points to measure it; trace again"
            if abs(value - truth) > max(RELATIVE_TOLERANCE * abs(truth), _tolerance(key)):
                return False, (f"[{table}] {key} = {value:g}, but your run measures {truth:.4g} "
                               "(re-run `forcetrace lab run` and copy its figure)")
        return True, ""
    return check


def _show(value: float | None) -> str:
    return "nothing (too few points)" if value is None else f"{value:.4g}"


CHECKS = (
    CheckSpec("runs saved", 1, check_runs, 10),
    CheckSpec("x and y shrink", 1, figures_match("compliant", ("x_shrink_mm", "y_shrink_mm")), 10),
    CheckSpec("edge distortion and jaggedness", 1,
              figures_match("compliant", ("edge_distortion_mm", "jaggedness_mm")), 10),
    CheckSpec("chatter with a hard probe", 1,
              figures_match("stiff", REPORTED["stiff"]), 10),
    CheckSpec("force spread and retrace time", 1, figures_match("compliant", ("chatter_oz", "retrace_time_ratio")), 10),
)
"""The analysis exercise: 5 points."""
