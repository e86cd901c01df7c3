"""Overlays drawn into a MuJoCo scene: the recorded contour and the current contact force.

They are user geoms (``mjv_initGeom`` / ``mjv_connector``) appended to an ``MjvScene`` after
it was filled from the model (``mjv_updateScene``) or to a viewer's ``user_scn``; they do not
collide and are not part of the model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

CONTOUR_RGBA = (0.1, 0.45, 1.0, 1.0)
"""Colour of the recorded contour (blue)."""

FORCE_RGBA = (0.1, 0.8, 0.2, 1.0)
"""Colour of the force arrow (green)."""

CONTOUR_RADIUS_M = 0.0012
"""Radius of the contour's capsules [m]."""

CONTOUR_MAX_SEGMENTS = 150
"""Most capsules one contour is drawn with: each costs about 0.3 ms a frame in Mesa's software
renderer (shadow pass), and 150 segments of a 300 mm contour are 2 mm each, finer than a pixel
at picture sizes."""

ARROW_M_PER_N = 0.02
"""Length of the force arrow per newton of force [m/N] (10 oz = 2.78 N gives 56 mm)."""

ARROW_WIDTH_M = 0.003
"""Shaft width of the force arrow [m]."""


@dataclass(frozen=True)
class Overlay:
    """What to draw on top of the workstation.

    Attributes:
        contour_base_m: Recorded tip centres, shape (n, 3), in [m] in the base frame; drawn as a
            polyline of capsules (n = 1 draws a dot, n = 0 nothing).
        force_at_m: Where the force arrow starts (the tip), shape (3,), in [m], or None.
        force_base_n: Force of the probe on the object, shape (3,), in [N] in the base frame;
            drawn as an arrow along the force ending at `force_at_m` (it pushes on the object
            there, and stays outside it), ARROW_M_PER_N long per newton.
        last_contact_n: The force of the last contact, shape (3,), in [N], when contact is gone
            (the probe lifted off after the trace): no arrow, only the legend says it.
    """

    contour_base_m: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))
    force_at_m: np.ndarray | None = None
    force_base_n: np.ndarray | None = None
    last_contact_n: np.ndarray | None = None


def add_overlay(scene: mujoco.MjvScene, overlay: Overlay) -> int:
    """Append the overlay's geoms to the scene; returns how many were added.

    A contour of more than CONTOUR_MAX_SEGMENTS segments (or than the scene's free geom slots)
    is drawn through every k-th point, with k the smallest stride that fits (the last point is
    always kept).
    """
    before = scene.ngeom
    if overlay.force_at_m is not None and overlay.force_base_n is not None:
        vector_m = np.asarray(overlay.force_base_n, dtype=float) * ARROW_M_PER_N
        add_arrow(scene, np.asarray(overlay.force_at_m, dtype=float) - vector_m, vector_m)
    add_polyline(scene, overlay.contour_base_m)
    return scene.ngeom - before


def add_polyline(scene: mujoco.MjvScene, points_m: np.ndarray, *,
                 radius_m: float = CONTOUR_RADIUS_M, rgba=CONTOUR_RGBA,
                 max_segments: int = CONTOUR_MAX_SEGMENTS) -> None:
    """Append capsules joining consecutive points (a sphere for a single point).

    Args:
        scene: The scene to draw into.
        points_m: Vertices, shape (n, 3), in [m] in the world (= base) frame.
        radius_m: Capsule radius [m].
        rgba: Colour, four numbers in 0..1.
        max_segments: Most capsules to draw; a longer polyline is drawn through every k-th point.
    """
    slots = min(max_segments, scene.maxgeom - scene.ngeom)
    points = _fit(np.asarray(points_m, dtype=float).reshape(-1, 3), slots)
    if len(points) == 1:
        _sphere(scene, points[0], radius_m, rgba)
    for start, end in zip(points[:-1], points[1:]):
        if np.linalg.norm(end - start) > 1e-9:
            _connector(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, radius_m, start, end, rgba)


def add_arrow(scene: mujoco.MjvScene, start_m, vector_m, *, width_m: float = ARROW_WIDTH_M,
              rgba=FORCE_RGBA) -> None:
    """Append an arrow from `start_m` to `start_m + vector_m` (both shape (3,), [m]).

    Nothing is drawn for a vector shorter than 0.1 mm, or when the scene is full.
    """
    start = np.asarray(start_m, dtype=float)
    vector = np.asarray(vector_m, dtype=float)
    if np.linalg.norm(vector) > 1e-4 and scene.ngeom < scene.maxgeom:
        _connector(scene, mujoco.mjtGeom.mjGEOM_ARROW, width_m, start, start + vector, rgba)
        # mjv_connector sets size[2] to the full length, but MuJoCo draws an arrow
        # size[2] / 2 long (measured: a 60 mm arrow covered 30 mm of the top view): double it
        scene.geoms[scene.ngeom - 1].size[2] = 2.0 * float(np.linalg.norm(vector))


def _fit(points: np.ndarray, free_slots: int) -> np.ndarray:
    """Every k-th point (and the last) so that the polyline needs at most free_slots geoms."""
    if len(points) <= free_slots + 1 or free_slots <= 0:
        return points if free_slots > 0 else points[:0]
    stride = int(np.ceil((len(points) - 1) / free_slots))
    index = np.arange(0, len(points), stride)
    return points[index if index[-1] == len(points) - 1 else np.append(index, len(points) - 1)]


def _next_geom(scene: mujoco.MjvScene) -> mujoco.MjvGeom:
    geom = scene.geoms[scene.ngeom]
    scene.ngeom += 1
    return geom


def _own_segment(geom: mujoco.MjvGeom, index: int) -> None:
    """Give a user geom its own segmentation id (mjv_initGeom leaves it at 0, the first geom's)."""
    geom.segid, geom.objid, geom.objtype = index, -1, mujoco.mjtObj.mjOBJ_UNKNOWN


def _connector(scene, geom_type, width_m, start, end, rgba) -> None:
    geom = _next_geom(scene)
    mujoco.mjv_initGeom(geom, geom_type, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                        np.asarray(rgba, dtype=np.float32))
    mujoco.mjv_connector(geom, geom_type, width_m, start, end)
    _own_segment(geom, scene.ngeom - 1)


def _sphere(scene, centre, radius_m, rgba) -> None:
    if scene.ngeom < scene.maxgeom:
        geom = _next_geom(scene)
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_SPHERE, np.full(3, radius_m),
                            np.asarray(centre, dtype=float), np.eye(3).ravel(),
                            np.asarray(rgba, dtype=np.float32))
        _own_segment(geom, scene.ngeom - 1)
