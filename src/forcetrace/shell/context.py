"""What a shell session holds: the open workstation, the object (if simulated), the library file.

Nothing here reads a true outline: ``truth`` is only handed to ``measure`` (built by the
command layer from `forcetrace.evaluation.metrics`) and stored with each trace.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from forcetrace.arm.kinematics import ArmGeometry
from forcetrace.hardware.workstation import Workstation
from forcetrace.shapes import Shape
from forcetrace.shell.abort import AbortKey
from forcetrace.tracing.config import PAPER_CONFIG, TraceConfig

UNKNOWN_OBJECT = "unknown"
"""The name of a part nobody named (over serial without --truth): `forcetrace.jobs.session.UNKNOWN_SHAPE`."""


@dataclass
class ShellContext:
    """One interactive session.

    Attributes:
        ws: The open workstation.
        shape: The object on the simulated force table (`forcetrace.shapes.Shape`), or None over
            serial lines (the part is wherever it stands).
        profile: Workstation profile name, stored with each trace.
        seed: Seed of the workstation, stored with each trace.
        db: Path of the part library file (opened per TRACE / RETRACE).
        probe: Probe type stored with each trace (None: the profile's).
        config: Tracer parameters; ``safe_p_base_m`` is the SAFE position.
        abort: The Ctrl-X watcher.
        viewer: A `forcetrace.render.LiveViewer` showing the workstation (shell --view), or None.
        truth: A known outline (`forcetrace.evaluation.metrics.Truth`) to measure traces against, or
            None: TRACE then reports no accuracy.
        measure: Adds the accuracy figures to a trace's outcome (`evaluation.score_outcome`
            bound to ``truth``), or None.
        algorithm: TRACE's algorithm (shell --algorithm): a name or a plug-in spec
            (`forcetrace.algorithms`), built afresh for each TRACE with the arm's calibration.
        arm_key: The arm's key in the part library (its calibrations).
        stopped_at_m: Where the last shell motion was stopped by contact (force watch or
            jam), (3,) [m], until a motion completes; TRACE refuses to start from there.
        arm_record: The arm's description as a trace stores it (`ArmDescription.record`), or None.
    """

    ws: Workstation
    shape: Shape | None
    profile: str
    seed: int
    db: str
    probe: str | None = None
    config: TraceConfig = PAPER_CONFIG
    abort: AbortKey = field(default_factory=AbortKey)
    viewer: Any | None = None
    truth: Any | None = None
    measure: Callable[[Any], None] | None = None
    algorithm: str = "paper"
    arm_key: str = ""
    stopped_at_m: Any = None
    arm_record: dict[str, Any] | None = None

    @property
    def geometry(self) -> ArmGeometry:
        """The nominal geometry the controller software uses."""
        return self.ws.nominal_geometry

    @property
    def object_name(self) -> str:
        """The name traces are stored under: the simulated shape's, the truth's, or "unknown"."""
        if self.shape is not None:
            return str(self.shape.name)
        return str(self.truth.name) if self.truth is not None else UNKNOWN_OBJECT
