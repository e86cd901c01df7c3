"""The part on the simulated force table: a shape loaded, placed (``--place``) and checked to lie
on the table and within reach of a profile's probe, before anything opens or moves.

Shared by the commands (`forcetrace trace`, ``calibrate``, ``model``, ...) and the sweeps'
planning and runs. Shapes and MuJoCo are imported on first call, so a command line can name
this module while its parser is built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from forcetrace.kinematics import ArmGeometry
    from forcetrace.shapes import Placement, Shape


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
    origin = DEFAULT_TABLE_ORIGIN_M if table_origin_m is None else table_origin_m
    check_reach(shape, origin, Profile.named(profile).with_probe(probe).probe_radius_m, geometry=geometry)
    return shape
