"""What a shell session holds: the open workstation, the object's shape, the library file."""

from __future__ import annotations

from dataclasses import dataclass, field

from shapely.geometry import Polygon

from forcetrace.kinematics import ArmGeometry
from forcetrace.shell.abort import AbortKey
from forcetrace.shapes import Shape
from forcetrace.tracing.config import PAPER_CONFIG, TraceConfig
from forcetrace.workstation import Workstation


@dataclass
class ShellContext:
    """One interactive session.

    Attributes:
        ws: The open workstation.
        shape: The object on the force table (`forcetrace.shapes.Shape`).
        profile: Workstation profile name, stored with each trace.
        seed: Seed of the workstation, stored with each trace.
        db: Path of the part library file (opened per TRACE / RETRACE).
        probe: Probe type stored with each trace (None: the profile's).
        config: Tracer parameters; ``safe_p_base_m`` is the SAFE position.
        abort: The Ctrl-X watcher.
        viewer: A `forcetrace.render.LiveViewer` showing the workstation (shell --view), or None.
    """

    ws: Workstation
    shape: Shape
    profile: str
    seed: int
    db: str
    probe: str | None = None
    config: TraceConfig = PAPER_CONFIG
    abort: AbortKey = field(default_factory=AbortKey)
    viewer: object | None = None

    @property
    def geometry(self) -> ArmGeometry:
        """The nominal geometry the controller software uses."""
        return self.ws.nominal_geometry

    @property
    def outline_base(self) -> Polygon:
        """The object's true outline in [m] in the base frame."""
        return self.shape.placed(self.ws.table_origin_m)
