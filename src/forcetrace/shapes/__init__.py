"""Objects on the force table: prisms extruded from closed 2-D outlines.

Outlines are in [m] in the force-table frame (origin at the table centre, x along base x,
y along base y). The exact outline is the ground truth a recorded contour is compared against;
`Shape.convex_pieces` gives the convex decomposition the simulator collides with.
"""

from forcetrace.shapes.generate import RANDOM_KINDS, random_shape
from forcetrace.shapes.named import load_shape, named_shapes
from forcetrace.shapes.placement import NO_PLACEMENT, Placement, check_reach, parse_placement, place
from forcetrace.shapes.shape import (
    DEFAULT_HEIGHT_M,
    MAX_EXTENT_M,
    MIN_EXTENT_M,
    WORKSPACE_HALF_M,
    Shape,
    shape_from_outline,
)

__all__ = [
    "DEFAULT_HEIGHT_M",
    "MAX_EXTENT_M",
    "MIN_EXTENT_M",
    "NO_PLACEMENT",
    "Placement",
    "RANDOM_KINDS",
    "WORKSPACE_HALF_M",
    "check_reach",
    "Shape",
    "load_shape",
    "named_shapes",
    "parse_placement",
    "place",
    "random_shape",
    "shape_from_outline",
]
