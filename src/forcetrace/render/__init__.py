"""Seeing the workstation: offscreen pictures, trace videos and MuJoCo's live viewer.

Pictures are drawn offscreen through the OpenGL backend `gl.choose_backend` picks (EGL when no
display is set, OSMesa when EGL is missing, GLFW with a display; MUJOCO_GL overrides).
"""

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
