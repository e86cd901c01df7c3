"""Where a shape stands on the force table: `--place DX,DY,DEG`.

A placement rotates the outline DEG degrees counter-clockwise about the force-table origin,
then shifts it by (DX, DY) metres, all in the table frame (axes parallel to the base frame).
The placed shape must still lie on the table (`forcetrace.shapes.shape.WORKSPACE_HALF_M`) and
its probe path within the arm's reach at the tracing height; otherwise `place` raises a
ShapeError (exit 2) before anything moves.

This only says where the *simulated* part is (and where a known outline given with
``--truth-place`` lies). Nothing that moves the arm reads it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.arm.kinematics import ArmGeometry, inverse
from forcetrace.errors import ShapeError, Unreachable, UsageError
from forcetrace.inputs.numeric import Range, parse_numbers
from forcetrace.shapes.shape import Shape, shape_from_outline

REACH_MARGIN_M = 0.003
"""The probe path checked for reach is the outline offset by the probe radius plus this [m]."""

TRACE_HEIGHT_M = 0.02
"""Probe-centre height at which reach is checked [m] (the tracer's default tracing height)."""

MAX_SHIFT_M = 1.0
"""Largest |DX|, |DY| accepted by the parser [m]; the table check is the real limit."""

MAX_TURN_DEG = 3600.0
"""Largest |DEG| of a placement [deg] (ten turns: any angle, and cos/sin stay exact enough)."""


@dataclass(frozen=True)
class Placement:
    """A rigid placement of a shape on the force table (table frame).

    Attributes:
        dx_m, dy_m: Shift along the table's x and y axes [m], applied after the rotation.
        angle_deg: Counter-clockwise rotation about the table origin [deg] (seen from above).
    """

    dx_m: float = 0.0
    dy_m: float = 0.0
    angle_deg: float = 0.0

    @property
    def is_identity(self) -> bool:
        """True for 0,0,0 (the shape stays where its file puts it)."""
        return self.dx_m == 0.0 and self.dy_m == 0.0 and self.angle_deg == 0.0

    def text(self) -> str:
        """The placement as `--place` text, "DX,DY,DEG"."""
        return f"{self.dx_m:g},{self.dy_m:g},{self.angle_deg:g}"

    def apply_xy(self, xy_table_m: ArrayLike) -> np.ndarray:
        """Placed points: rotate about the table origin, then shift; (n, 2) [m] table frame."""
        xy = np.asarray(xy_table_m, dtype=float).reshape(-1, 2)
        a = math.radians(self.angle_deg)
        rotation = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        return xy @ rotation.T + np.array([self.dx_m, self.dy_m])


NO_PLACEMENT = Placement()


def parse_placement(text: str) -> Placement:
    """`--place` text "DX,DY,DEG" (metres, metres, degrees) as a Placement.

    Raises:
        ShapeError: not three finite numbers, or a shift beyond MAX_SHIFT_M.
    """
    shift = Range(-MAX_SHIFT_M, MAX_SHIFT_M, unit="m")
    try:
        dx, dy, deg = parse_numbers(str(text), allowed=(shift, shift, Range(-MAX_TURN_DEG, MAX_TURN_DEG, unit="deg")),
                                    names=("DX", "DY", "DEG"), what="placement")
    except UsageError as error:
        raise ShapeError(f"{error} (DX, DY: shift in m along the table's x and y, DEG: rotation "
                         "in degrees CCW; the shape must stay on the table)") from None
    return Placement(dx, dy, deg)


def place(shape: Shape, placement: Placement = NO_PLACEMENT) -> Shape:
    """The shape moved by `placement` (same name and height), validated on the table.

    Raises:
        ShapeError: the placed outline leaves the force table (one line, what is valid).
    """
    if placement.is_identity:
        return shape
    xy = placement.apply_xy(shape.vertices_m)
    try:
        return shape_from_outline(shape.name, xy, height_m=shape.height_m)
    except ShapeError as error:
        raise ShapeError(f"--place {placement.text()} puts {shape.name} partly off the force "
                         f"table: {error}") from None


def check_reach(shape: Shape, table_origin_m: ArrayLike, probe_radius_m: float, *,
                geometry: ArmGeometry, z_m: float = TRACE_HEIGHT_M) -> None:
    """Raise ShapeError if the probe cannot reach all round the placed shape.

    A check of the simulated set-up before anything moves (the tracer itself never sees it):
    the outline offset by the probe radius plus REACH_MARGIN_M, in the base frame at height z_m,
    must have inverse kinematics.

    Args:
        shape: The placed shape (outline in the table frame).
        table_origin_m: Table origin in [m] in the base frame, (2,) or (3,).
        probe_radius_m: Probe ball radius [m].
        geometry: The arm's nominal geometry.
        z_m: Probe-centre height of the check [m].
    """
    origin = np.asarray(table_origin_m, dtype=float).reshape(-1)[:2]
    ring = shape.outline.buffer(probe_radius_m + REACH_MARGIN_M, quad_segs=16).exterior
    xy = np.asarray(ring.coords) + origin
    points = np.column_stack([xy, np.full(len(xy), z_m)])
    try:
        inverse(points, geometry)
    except Unreachable as error:
        raise ShapeError(f"{shape.name} as placed is out of the arm's reach: {error}") from None

