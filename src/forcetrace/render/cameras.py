"""Named views of the workstation: the model's own cameras, else free-camera presets.

A camera named in the MJCF (``<camera name="overview" .../>``) is used as it is. The presets
below are free cameras (look-at point, distance, azimuth, elevation) placed relative to the
force table, so that they frame the object wherever the table stands:

* ``overview``: the arm, the probe, the table and the object, from in front and to the right.
* ``top``: straight down on the force table, the arm see-through; base +x points up in the
  picture, +y left.
* ``side``: from the robot's right (-y), level with the table, the arm in profile.
* ``closeup``: the force table, the object, the probe and the forearm, from in front and left.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from forcetrace.errors import RenderError


@dataclass(frozen=True)
class FreeView:
    """A free camera relative to the force table.

    Attributes:
        lookat_offset_m: Look-at point minus the table origin, shape (3,), in [m], base frame.
        distance_m: Distance from the look-at point [m].
        azimuth_deg: Horizontal angle of the viewing direction from base +x [deg].
        elevation_deg: Vertical angle of the viewing direction, negative looks down [deg].
        transparent_arm: Draw the arm see-through (it would hide the table from above).
    """

    lookat_offset_m: tuple[float, float, float]
    distance_m: float
    azimuth_deg: float
    elevation_deg: float
    transparent_arm: bool = False


PRESETS = {
    "overview": FreeView((-0.13, 0.0, 0.14), 0.95, 145.0, -28.0),
    "top": FreeView((0.0, 0.0, 0.0), 0.34, 0.0, -90.0, transparent_arm=True),
    "side": FreeView((-0.15, 0.0, 0.15), 0.9, 90.0, -8.0),
    "closeup": FreeView((-0.02, 0.0, 0.02), 0.38, 215.0, -45.0),
}
"""Free-camera presets by name."""

DEFAULT_CAMERA = "overview"


def camera_names(model: mujoco.MjModel) -> list[str]:
    """Every camera name valid for this model: its own named cameras and the presets."""
    own = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
    return sorted({name for name in own if name} | set(PRESETS))


def make_camera(model: mujoco.MjModel, name: str, *, table_origin_m) -> mujoco.MjvCamera:
    """The camera called `name`.

    Args:
        model: The workstation's model (its named cameras take precedence over the presets).
        name: A camera name (see `camera_names`).
        table_origin_m: Force-table origin, shape (2,) or (3,), in [m] in the base frame.

    Raises:
        RenderError: No camera of that name; the message lists the valid names.
    """
    camera = mujoco.MjvCamera()
    camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    if camera_id >= 0:
        camera.type, camera.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, camera_id
        return camera
    if name not in PRESETS:
        raise RenderError(f"no camera {name!r}; use one of {', '.join(camera_names(model))}")
    return _free_camera(camera, PRESETS[name], table_origin_m)


def _free_camera(camera: mujoco.MjvCamera, view: FreeView, table_origin_m) -> mujoco.MjvCamera:
    origin = np.zeros(3)
    given = np.asarray(table_origin_m, dtype=float).reshape(-1)[:3]
    origin[: given.size] = given
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = origin + np.asarray(view.lookat_offset_m)
    camera.distance, camera.azimuth, camera.elevation = (
        view.distance_m, view.azimuth_deg, view.elevation_deg)
    return camera


def arm_transparent(name: str) -> bool:
    """True when the view called `name` draws the arm see-through (the ``top`` preset)."""
    return name in PRESETS and PRESETS[name].transparent_arm
