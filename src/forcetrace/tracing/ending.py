"""How a trace ended, in the figures every record of it gives (the trace command's JSON line and
library row, a sweep's table row): its peak force and whether the arm was left parked."""

from __future__ import annotations

from typing import Any


def one_peak_figure(metrics: dict[str, Any], peaks: Any) -> None:
    """Set ``max_force_oz`` to the largest reading of the whole trace: the tracer's own figure or
    the largest reading the `forcetrace.tracing.peaks.PeakLog` `peaks` passed through (the readings
    between points: approach, corners, parking), whichever is larger [oz]."""
    from forcetrace.units import newtons_to_ozf

    stored = metrics.get("max_force_oz")
    if isinstance(stored, (int, float)):
        metrics["max_force_oz"] = max(float(stored), float(newtons_to_ozf(peaks.max_n)))


def parked_figures(ws: Any, config: Any, *, ended_early: bool) -> dict[str, bool]:
    """``parked``: the arm now answers, stands at SAFE's height and nothing presses on the probe
    (measured, for every trace). ``stopped_safely``: the trace ended early (not complete) and
    the arm is parked; so false on a complete trace, which did not stop early at all (the one
    meaning everywhere: the JSON line, the library, sweep rows; docs/robustness.md).

    Args:
        ws: The open workstation (its arm, sensor and nominal geometry).
        config: The trace's `forcetrace.tracing.config.TraceConfig` (SAFE's height).
        ended_early: The trace did not complete.
    """
    from forcetrace.channel import MotionChannel

    parked = MotionChannel.of(ws).is_parked(lift_z_m=config.safe_p_base_m[2])
    return {"parked": parked, "stopped_safely": ended_early and parked}
