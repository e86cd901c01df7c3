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
from forcetrace.render.cameras import DEFAULT_CAMERA, arm_transparent, make_camera
from forcetrace.render.offscreen import Offscreen
from forcetrace.render.scene import Overlay, add_overlay

DEFAULT_SIZE = (640, 480)
"""Default picture size (width, height) [pixels]."""

PICTURE_SUFFIXES = (".png", ".jpg", ".jpeg")
"""File types `save_picture` writes."""


class WorkstationCamera:
    """Repeated pictures of one workstation from one camera (a context manager; opens on enter).

    Args:
        ws: An open Workstation (anything with .model, .data and .table_origin_m).
        camera: A camera name (see `forcetrace.render.cameras.camera_names`).
        size: (width, height) [pixels].
        backend: OpenGL backend; default `forcetrace.render.gl.choose_backend()`.
    """

    def __init__(self, ws, *, camera: str = DEFAULT_CAMERA, size: tuple[int, int] = DEFAULT_SIZE,
                 backend: str | None = None):
        self.ws = ws
        self.camera_name = camera
        self._camera = make_camera(ws.model, camera, table_origin_m=ws.table_origin_m)
        self._surface = Offscreen(ws.model, width=size[0], height=size[1], backend=backend)
        self._surface.option.flags[mujoco.mjtVisFlag.mjVIS_TRANSPARENT] = arm_transparent(camera)

    def __enter__(self) -> WorkstationCamera:
        self._surface.__enter__()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._surface.close()

    def picture(self, overlay: Overlay | None = None) -> np.ndarray:
        """The workstation as it is now, shape (height, width, 3), uint8, row 0 at the top."""
        self._fill(overlay)
        return self._surface.read_rgb()

    def geom_ids(self, overlay: Overlay | None = None) -> np.ndarray:
        """Which model geom each pixel shows, shape (height, width), int; -1 for none/overlay."""
        self._fill(overlay)
        return self._surface.read_geom_ids()

    def _fill(self, overlay: Overlay | None) -> None:
        scene = self._surface.update(self.ws.data, self._camera)
        if overlay is not None:
            add_overlay(scene, overlay)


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


def contour_overlay(p_base_m: np.ndarray, f_base_n: np.ndarray) -> Overlay:
    """The contour so far and the last point's force as an overlay.

    Args:
        p_base_m: Recorded tip centres, shape (n, 3), in [m] in the base frame.
        f_base_n: Recorded forces, shape (n, 3), in [N] in the base frame.
    """
    p = np.asarray(p_base_m, dtype=float).reshape(-1, 3)
    f = np.asarray(f_base_n, dtype=float).reshape(-1, 3)
    if len(p) == 0:
        return Overlay()
    return Overlay(contour_base_m=p, force_at_m=p[-1], force_base_n=f[-1])


def pose_arm(ws, q_rad: np.ndarray) -> None:
    """Put the simulated arm at rest where its joint sensors read `q_rad`.

    Args:
        ws: An open Workstation.
        q_rad: Joint sensor angles (the nominal equation angles a contour stores), shape (5,),
            in [rad]. The motors go where the controller would send them for these angles (the
            true geometry's gear ratios and zero offsets), springs unwound.
    """
    units = ws.nominal_geometry.to_controller(np.asarray(q_rad, dtype=float).reshape(5))
    ws.plant.set_motor_rad(ws.true_geometry.from_controller(units))


def save_picture(rgb: np.ndarray, path: str | Path) -> Path:
    """Write an RGB picture (height, width, 3) uint8 as PNG or JPEG (by the file's suffix)."""
    from PIL import Image

    path = Path(path)
    if path.suffix.lower() not in PICTURE_SUFFIXES:
        raise RenderError(f"cannot write a picture to {path.name!r}; use a name ending in "
                          f"{', '.join(PICTURE_SUFFIXES)}")
    Image.fromarray(np.ascontiguousarray(rgb)).save(path)
    return path
