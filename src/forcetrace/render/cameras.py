"""Named views of the workstation: free-camera presets, else the model's own cameras.

The presets are free cameras (look-at point, distance, azimuth, elevation) placed relative to
the force table, so that they frame the object wherever the table stands; they come first, so
the MJCF's own far ``overview`` camera is reachable only as ``mjcf:overview``. Other cameras
named in the MJCF (``<camera name="..."/>``) are used as they are.

* ``overview``: the arm, the probe, the table and the object, from in front and to the right.
* ``top``: straight down on the force table with base +x to the right and +y up the picture,
  as in the outline and workspace plots; the arm is drawn as a faint ghost so it hides nothing.
* ``side``: from the robot's right (-y), level with the table, the arm in profile.
* ``closeup``: the force table, the object, the probe and the forearm, from in front and left;
  a video follows the probe with it (`follow_lookat`): the camera looks at the probe from the
  outside of the part (from the force table's centre through the probe), never from the robot's
  side (the arm would hide the probe), turning at most MAX_TURN_DEG between frames.
"""

from __future__ import annotations

from dataclasses import dataclass

from typing import TYPE_CHECKING

import numpy as np

from forcetrace.errors import RenderError

if TYPE_CHECKING:  # MuJoCo loads when a camera is made: the presets' names come without it
    import mujoco


@dataclass(frozen=True)
class FreeView:
    """A free camera relative to the force table.

    Attributes:
        lookat_offset_m: Look-at point minus the table origin, shape (3,), in [m], base frame.
        distance_m: Distance from the look-at point [m].
        azimuth_deg: Horizontal angle of the viewing direction from base +x [deg].
        elevation_deg: Vertical angle of the viewing direction, negative looks down [deg].
        transparent_arm: Draw the arm as a faint ghost (it would hide the table from above).
    """

    lookat_offset_m: tuple[float, float, float]
    distance_m: float
    azimuth_deg: float
    elevation_deg: float
    transparent_arm: bool = False


PRESETS = {
    "overview": FreeView((-0.12, 0.0, 0.12), 0.8, 145.0, -28.0),
    "top": FreeView((0.0, 0.0, 0.0), 0.34, 90.0, -90.0, transparent_arm=True),
    "side": FreeView((-0.15, 0.0, 0.15), 0.9, 90.0, -8.0),
    "closeup": FreeView((-0.02, 0.0, 0.02), 0.30, 215.0, -50.0),
}
"""Free-camera presets by name."""

DEFAULT_CAMERA = "overview"

MJCF_PREFIX = "mjcf:"
"""Prefix naming the model's own camera when a preset has the same name ("mjcf:overview")."""

FOLLOW_ABOVE_M = 0.01
"""A following camera looks at this far above the probe centre [m]."""

MAX_FORWARD_X = 0.3
"""Largest +x component of a following camera's horizontal viewing direction: it stays out of
the arm, which reaches over from the base at -x."""

MAX_TURN_DEG = 15.0
"""Most a following camera turns between two frames [deg] (a corner turns it smoothly)."""


def camera_names(model: mujoco.MjModel) -> list[str]:
    """Every camera name valid for this model: the presets and its own named cameras."""
    import mujoco

    own = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
    return [*PRESETS, *sorted(MJCF_PREFIX + name if name in PRESETS else name
                              for name in own if name)]


def make_camera(model: mujoco.MjModel, name: str, *, table_origin_m) -> mujoco.MjvCamera:
    """The camera called `name`.

    Args:
        model: The workstation's model (its named cameras take precedence over the presets).
        name: A camera name (see `camera_names`).
        table_origin_m: Force-table origin, shape (2,) or (3,), in [m] in the base frame.

    Raises:
        RenderError: No camera of that name; the message lists the valid names.
    """
    import mujoco

    camera = mujoco.MjvCamera()
    if name in PRESETS:
        return _free_camera(camera, PRESETS[name], table_origin_m)
    camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name.removeprefix(MJCF_PREFIX))
    if camera_id < 0:
        raise RenderError(f"no camera {name!r}; use one of {', '.join(camera_names(model))}")
    camera.type, camera.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, camera_id
    return camera


def follow_lookat(camera: mujoco.MjvCamera, p_base_m, *, centre_xy_m=None) -> None:
    """Aim a free camera at a point (the probe), FOLLOW_ABOVE_M above it; fixed cameras stay.

    Args:
        camera: A camera from `make_camera`.
        p_base_m: The point followed, shape (3,), in [m] in the base (= world) frame.
        centre_xy_m: With a centre (the force table's, shape (2,), [m]), the camera also turns
            to look from outside the part: along centre -> probe, reversed, its +x component
            at most MAX_FORWARD_X, by at most MAX_TURN_DEG from where it looked before.
    """
    import mujoco

    if camera.type != mujoco.mjtCamera.mjCAMERA_FREE:
        return
    p = np.asarray(p_base_m, dtype=float).reshape(3)
    camera.lookat[:] = p + (0.0, 0.0, FOLLOW_ABOVE_M)
    if centre_xy_m is None:
        return
    forward = np.asarray(centre_xy_m, dtype=float)[:2] - p[:2]
    if np.hypot(*forward) < 1e-6:
        return
    forward /= np.hypot(*forward)
    if forward[0] > MAX_FORWARD_X:
        forward = np.array([MAX_FORWARD_X, np.copysign(np.sqrt(1 - MAX_FORWARD_X**2), forward[1])])
    wanted = np.degrees(np.arctan2(forward[1], forward[0]))
    turn = (wanted - camera.azimuth + 180.0) % 360.0 - 180.0
    camera.azimuth = camera.azimuth + float(np.clip(turn, -MAX_TURN_DEG, MAX_TURN_DEG))


def _free_camera(camera: mujoco.MjvCamera, view: FreeView, table_origin_m) -> mujoco.MjvCamera:
    import mujoco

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
