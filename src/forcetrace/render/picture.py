"""Pictures of the simulated workstation: the arm, the probe, the force table, the object, and the
recorded contour with the current force drawn over them.

Example:
    >>> with Workstation.from_profile("ideal", shape=load_shape("star")) as ws:
    ...     rgb = render_workstation(ws, camera="top", size=(640, 480))
    ...     save_picture(rgb, "star.png")
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from forcetrace.errors import RenderError
from forcetrace.render.caption import draw_legend
from forcetrace.render.cameras import DEFAULT_CAMERA, arm_transparent, follow_lookat, make_camera
from forcetrace.render.offscreen import Offscreen
from forcetrace.render.scene import Overlay, add_overlay
from forcetrace.units import newtons_to_ozf

DEFAULT_SIZE = (640, 480)
"""Default picture size (width, height) [pixels]."""

PICTURE_SUFFIXES = (".png", ".jpg", ".jpeg")
"""File types `save_picture` writes."""

ARM_GEOMS = ("turret", "upper_arm", "forearm", "wrist", "tool", "probe_stem")
"""The arm's geoms above the probe ball, drawn as a ghost in views from above."""

GHOST_ALPHA = 0.12
"""Opacity of the ghosted arm (0 invisible, 1 solid)."""

HEADLIGHT = {"ambient": (0.35, 0.35, 0.35), "diffuse": (0.55, 0.55, 0.55), "specular": (0.15, 0.15, 0.15)}
"""The camera's headlight (MuJoCo's default is 0.1 ambient, 0.4 diffuse: a dark scene)."""


def light_scene(model: mujoco.MjModel) -> None:
    """Brighten the headlight of a model's visualisation (visual only; physics unchanged)."""
    for name, value in HEADLIGHT.items():
        getattr(model.vis.headlight, name)[:] = value


class WorkstationCamera:
    """Repeated pictures of one workstation from one camera (a context manager; opens on enter).

    Args:
        ws: An open Workstation (anything with .model, .data and .table_origin_m).
        camera: A camera name (see `forcetrace.render.cameras.camera_names`).
        size: (width, height) [pixels].
        backend: OpenGL backend; default `forcetrace.render.gl.choose_backend()`.
        follow: Aim the camera at the newest contour point of each overlay (the probe).
        legend: Draw the legend of the contour and the force arrow into pictures with an overlay.
    """

    def __init__(self, ws, *, camera: str = DEFAULT_CAMERA, size: tuple[int, int] = DEFAULT_SIZE,
                 backend: str | None = None, follow: bool = False, legend: bool = True):
        self.ws = ws
        self.camera_name = camera
        self.follow, self.legend = follow, legend
        self._camera = make_camera(ws.model, camera, table_origin_m=ws.table_origin_m)
        self._surface = Offscreen(ws.model, width=size[0], height=size[1], backend=backend)
        self._ghost = _geom_ids(ws.model, ARM_GEOMS) if arm_transparent(camera) else set()
        light_scene(ws.model)

    def __enter__(self) -> WorkstationCamera:
        self._surface.__enter__()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._surface.close()

    def picture(self, overlay: Overlay | None = None) -> np.ndarray:
        """The workstation as it is now, shape (height, width, 3), uint8, row 0 at the top;
        with the overlay's legend when it draws a contour (and `legend` is on)."""
        self._fill(overlay)
        rgb = self._surface.read_rgb()
        if not self.legend or overlay is None or len(overlay.contour_base_m) == 0:
            return rgb
        return draw_legend(rgb, points=len(overlay.contour_base_m), force_oz=_oz(overlay.force_base_n),
                           last_contact_oz=_oz(overlay.last_contact_n))

    def geom_ids(self, overlay: Overlay | None = None) -> np.ndarray:
        """Which model geom each pixel shows, shape (height, width), int; -1 for none/overlay."""
        self._fill(overlay)
        return self._surface.read_geom_ids()

    def _fill(self, overlay: Overlay | None) -> None:
        if self.follow and overlay is not None and len(overlay.contour_base_m):
            follow_lookat(self._camera, overlay.contour_base_m[-1],
                          centre_xy_m=np.asarray(self.ws.table_origin_m, dtype=float)[:2])
        scene = self._surface.update(self.ws.data, self._camera)
        if self._ghost:  # from above, the arm's shadow would cover the part as the arm did
            scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        for index in range(scene.ngeom):
            geom = scene.geoms[index]
            if geom.objtype == mujoco.mjtObj.mjOBJ_GEOM and geom.objid in self._ghost:
                geom.rgba[3] = GHOST_ALPHA
        if overlay is not None:
            add_overlay(scene, overlay)


def _geom_ids(model: mujoco.MjModel, names: tuple[str, ...]) -> set[int]:
    """Ids of the named geoms that the model has."""
    ids = (mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name) for name in names)
    return {i for i in ids if i >= 0}


def render_workstation(ws, *, camera: str = DEFAULT_CAMERA, size: tuple[int, int] = DEFAULT_SIZE,
                       overlay: Overlay | None = None, backend: str | None = None) -> np.ndarray:
    """One picture of the workstation as it is now.

    Args:
        ws: An open Workstation.
        camera: A camera name ("overview", "top", ...).
        size: (width, height) [pixels].
        overlay: Contour and force to draw over it, or None.
        backend: OpenGL backend; default chosen from the environment.

    Returns:
        RGB picture, shape (height, width, 3), uint8.
    """
    with WorkstationCamera(ws, camera=camera, size=size, backend=backend) as view:
        return view.picture(overlay)


def _oz(force_n: np.ndarray | None) -> float | None:
    """|F_xy| [oz] of a force (3,) [N], or None."""
    return None if force_n is None else float(newtons_to_ozf(np.hypot(*np.asarray(force_n)[:2])))


def contour_overlay(p_base_m: np.ndarray, f_base_n: np.ndarray, *, in_contact: bool = True) -> Overlay:
    """The contour so far and the last point's force as an overlay.

    Args:
        p_base_m: Recorded tip centres, shape (n, 3), in [m] in the base frame.
        f_base_n: Recorded forces, shape (n, 3), in [N] in the base frame.
        in_contact: The probe is at the last point now (its force drawn as an arrow); False
            once it has lifted off: no arrow, the legend gives the last contact's force.
    """
    p = np.asarray(p_base_m, dtype=float).reshape(-1, 3)
    f = np.asarray(f_base_n, dtype=float).reshape(-1, 3)
    if len(p) == 0:
        return Overlay()
    if not in_contact:
        return Overlay(contour_base_m=p, last_contact_n=f[-1])
    return Overlay(contour_base_m=p, force_at_m=p[-1], force_base_n=f[-1])


def pose_arm(ws, q_rad: np.ndarray) -> None:
    """Put the simulated arm at rest where its joint sensors read `q_rad`.

    Args:
        ws: An open Workstation.
        q_rad: Joint sensor angles (the nominal equation angles a contour stores), shape (5,),
            in [rad]. The motors go where the controller would send them for these angles (the
            true geometry's gear ratios and zero offsets, and the gears' eccentricity), springs unwound.
    """
    units = ws.nominal_geometry.to_controller(np.asarray(q_rad, dtype=float).reshape(5))
    ws.plant.set_motor_rad(ws.transmission.output_rad(units))


def save_picture(rgb: np.ndarray, path: str | Path) -> Path:
    """Write an RGB picture (height, width, 3) uint8 as PNG or JPEG (by the file's suffix)."""
    from PIL import Image

    path = Path(path)
    if path.suffix.lower() not in PICTURE_SUFFIXES:
        raise RenderError(f"cannot write a picture to {path.name!r}; use a name ending in "
                          f"{', '.join(PICTURE_SUFFIXES)}")
    Image.fromarray(np.ascontiguousarray(rgb)).save(path)
    return path
