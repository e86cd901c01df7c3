"""`trace_improved(arm, sensor, clock, ...)`: TRACE with the improved algorithm, its historical
entry point. The algorithm is `forcetrace.improved.strategies` run by the one tracing loop."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.contour import Contour
from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor
from forcetrace.improved.compensation import Compliance, ProbeSample
from forcetrace.improved.config import IMPROVED_CONFIG, ImprovedConfig
from forcetrace.improved.strategies import CompensationFinisher, improved_algorithm
from forcetrace.kinematics import ArmGeometry
from forcetrace.tracing.config import PAPER_CONFIG, TraceConfig
from forcetrace.tracing.io import EventSink, PointSink
from forcetrace.tracing.loop import run_algorithm
from forcetrace.tracing.result import TraceResult

__all__ = ["IMPROVED_CONFIG", "ImprovedConfig", "ImprovedResult", "trace_improved"]


@dataclass
class ImprovedResult(TraceResult):
    """A TraceResult with ``contour`` the points as recorded, plus what compensation adds.

    Attributes:
        compensated: The contour with each point's p_base_m the compensated probe centre.
        compliance: The tip compliance estimated from this run's probe moves.
        probe_samples: The probe moves.
    """

    compensated: Contour | None = None
    compliance: Compliance | None = None
    probe_samples: list[ProbeSample] = field(default_factory=list)


def trace_improved(arm: Arm, sensor: ForceSensor, clock: Clock, *, start_xy_m: ArrayLike,
                   approach_dir_xy: ArrayLike, config: TraceConfig = PAPER_CONFIG,
                   geometry: ArmGeometry,
                   improved: ImprovedConfig = IMPROVED_CONFIG, calibration: ArmGeometry | None = None,
                   compliance: Compliance | None = None, on_point: PointSink | None = None, on_event: EventSink | None = None,
                   should_abort: Callable[[], bool] | None = None) -> ImprovedResult:
    """Run the improved TRACE (arguments as `forcetrace.trace.trace`, plus these).

    Args:
        improved: The improved algorithm's parameters.
        calibration: A calibrated geometry (`forcetrace.improved.calibration`), or None for nominal.
        compliance: The tip compliance a calibration identified: used for the compensation and
            the step bounds, and no stiffness probes are made; None probes as usual.

    Returns:
        The result; ``contour`` holds the calibrated rigid-arm points as recorded,
        ``compensated`` the compensated probe-centre points, ``compliance`` the estimate.
    """
    algorithm = improved_algorithm(geometry=geometry, calibration=calibration, compliance=compliance,
                                   config=config, improved=improved)
    result = run_algorithm(algorithm, arm, sensor, clock,
                           start_xy_m=np.asarray(start_xy_m, dtype=float),
                           approach_dir_xy=np.asarray(approach_dir_xy, dtype=float),
                           on_point=on_point, on_event=on_event, should_abort=should_abort)
    finisher = algorithm.finisher
    state = finisher.state if isinstance(finisher, CompensationFinisher) else None
    values = {f.name: getattr(result, f.name) for f in fields(TraceResult)}
    values.update(contour=result.as_recorded, recorded=None)
    return ImprovedResult(**values, compensated=result.contour if result.recorded is not None else None,
                          compliance=state.compliance if state else None,
                          probe_samples=state.probe_samples if state else [])
