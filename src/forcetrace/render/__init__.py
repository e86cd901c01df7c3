"""Seeing the workstation: offscreen pictures, trace videos and MuJoCo's live viewer.

Pictures are drawn offscreen through the OpenGL backend `gl.choose_backend` picks (EGL when no
display is set, OSMesa when EGL is missing, GLFW with a display; MUJOCO_GL overrides).
"""

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from forcetrace.render.cameras import DEFAULT_CAMERA, PRESETS, camera_names
    from forcetrace.render.gl import BACKENDS, choose_backend
    from forcetrace.render.picture import (
        DEFAULT_SIZE,
        WorkstationCamera,
        contour_overlay,
        pose_arm,
        render_workstation,
        save_picture,
    )
    from forcetrace.render.scene import Overlay
    from forcetrace.render.video import VideoRecorder
    from forcetrace.render.viewer import LiveViewer

_HOMES = {
    "DEFAULT_CAMERA": "cameras", "PRESETS": "cameras", "camera_names": "cameras",
    "BACKENDS": "gl", "choose_backend": "gl",
    "DEFAULT_SIZE": "picture", "WorkstationCamera": "picture", "contour_overlay": "picture",
    "pose_arm": "picture", "render_workstation": "picture", "save_picture": "picture",
    "Overlay": "scene", "VideoRecorder": "video", "LiveViewer": "viewer",
}
"""Where each name lives: imported on first use, so a parser can read the camera presets
(`forcetrace.render.cameras.PRESETS`) without loading MuJoCo's renderer, imageio or GL."""


def __getattr__(name: str) -> Any:
    """The package's names, each imported from its module when first asked for."""
    if name in _HOMES:
        import importlib

        return getattr(importlib.import_module(f"forcetrace.render.{_HOMES[name]}"), name)
    raise AttributeError(f"module 'forcetrace.render' has no attribute {name!r}")


__all__ = [
    "BACKENDS",
    "DEFAULT_CAMERA",
    "DEFAULT_SIZE",
    "PRESETS",
    "LiveViewer",
    "Overlay",
    "VideoRecorder",
    "WorkstationCamera",
    "camera_names",
    "choose_backend",
    "contour_overlay",
    "pose_arm",
    "render_workstation",
    "save_picture",
]
