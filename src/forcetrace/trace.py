"""TRACE with the paper's algorithm: `trace(arm, sensor, clock, ...)`, the `paper` baseline.

The algorithm itself is `forcetrace.tracing.paper` (strategies) run by the one tracing loop
`forcetrace.tracing.loop`; this module keeps the historical entry point and names.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor
from forcetrace.kinematics import ArmGeometry
from forcetrace.safety.monitor import ForceMonitor
from forcetrace.tracing.config import PAPER_CONFIG, TraceConfig
from forcetrace.tracing.io import EventSink, PointSink
from forcetrace.tracing.loop import run_algorithm
from forcetrace.tracing.paper import bisect_towards, paper_algorithm, paper_step_sensor_frame, right_angle_step
from forcetrace.tracing.result import TraceResult, TraceStopped

__all__ = ["PAPER_CONFIG", "EventSink", "PointSink", "TraceConfig", "TraceResult", "TraceStopped",
           "bisect_towards", "paper_step_sensor_frame", "right_angle_step", "trace"]


def trace(arm: Arm, sensor: ForceSensor, clock: Clock, *, start_xy_m: ArrayLike,
          approach_dir_xy: ArrayLike, config: TraceConfig = PAPER_CONFIG,
          geometry: ArmGeometry, on_point: PointSink | None = None,
          on_event: EventSink | None = None, should_abort: Callable[[], bool] | None = None,
          monitor: ForceMonitor | None = None) -> TraceResult:
    """Run TRACE with the paper's algorithm: learn the outline of the object on the table by touch.

    `forcetrace.tracing.loop.run_algorithm` with `paper_algorithm(geometry=, config=)`; the
    other arguments are run_algorithm's (devices, start and direction of the approach in the
    base frame [m], sinks, abort poll, force monitor), and so is the result.
    """
    return run_algorithm(paper_algorithm(geometry=geometry, config=config), arm, sensor, clock,
                         start_xy_m=np.asarray(start_xy_m, dtype=float),
                         approach_dir_xy=np.asarray(approach_dir_xy, dtype=float),
                         on_point=on_point, on_event=on_event, should_abort=should_abort,
                         monitor=monitor)
