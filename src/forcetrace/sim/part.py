"""The part on the simulated force table: a shape loaded, placed (``--place``) and checked to lie
on the table and within reach of a profile's probe, before anything opens or moves.

Shared by the commands (`forcetrace trace`, ``calibrate``, ``model``, ...) and the sweeps'
planning and runs. Shapes and MuJoCo are imported on first call, so a command line can name
this module while its parser is built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from forcetrace.arm.kinematics import ArmGeometry
    from forcetrace.shapes import Placement, Shape

MAX_PART_REFLEX = 200
"""Most reflex (inward) vertices of a simulated part: each one costs the convex decomposition
about one more piece and a pass over the outline (200: about 2 s)."""


def load_placed_shape(spec: str, placement: Placement, *, profile: str, geometry: ArmGeometry,
                      probe: str | None = None, table_origin_m: Any = None,
                      layer: str | None = None) -> Shape:
    """The shape `spec` placed on the table (`--place`), checked on the table and within reach.

    Args:
        spec: A named shape or a .json/.svg/.dxf file.
        placement: Where it stands on the table (table frame).
        profile: The workstation profile (its probe radius, with `probe`).
        geometry: The arm's nominal geometry (whose reach is checked).
        probe: The probe kind, or None for the profile's.
        table_origin_m: Force-table origin, (2,) [m] in the base frame (default: the simulator's).
        layer: The DXF layer to read, or None.

    Raises:
        ShapeError: unknown shape, or the placement puts it off the table or out of reach
            (exit 2, before anything moves).
    """
    from forcetrace.shapes import check_reach, load_shape, place
    from forcetrace.sim import DEFAULT_TABLE_ORIGIN_M
    from forcetrace.sim.profile import Profile

    shape = place(load_shape(spec, layer=layer), placement)
    check_simulable(shape)
    origin = DEFAULT_TABLE_ORIGIN_M if table_origin_m is None else table_origin_m
    check_reach(shape, origin, Profile.named(profile).with_probe(probe).probe_radius_m, geometry=geometry)
    return shape


def check_simulable(shape: Shape) -> None:
    """Refuse, in milliseconds, a shape too detailed to simulate (before its decomposition
    into convex pieces, which grows with vertices x reflex vertices).

    Raises:
        ShapeError: more than `forcetrace.shapes.shape.MAX_PART_VERTICES` vertices or
            MAX_PART_REFLEX reflex ones.
    """
    import numpy as np

    from forcetrace.errors import ShapeError
    from forcetrace.shapes.decompose import reflex_count
    from forcetrace.shapes.shape import check_part_detail

    vertices = check_part_detail(shape.vertices_m, f"shape {shape.name!r}", use="on the simulated table")
    reflex = reflex_count(np.asarray(vertices))
    if reflex > MAX_PART_REFLEX:
        raise ShapeError(f"shape {shape.name!r} has {reflex} inward (reflex) corners; valid on the "
                         f"simulated table: at most {MAX_PART_REFLEX}")
