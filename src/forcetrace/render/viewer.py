"""MuJoCo's own interactive viewer, following a running trace: the arm moving and the contour
growing, with the newest point's force as an arrow.

The viewer is ``mujoco.viewer.launch_passive``: it runs its window in a thread of its own and
shows the workstation's MjData whenever `LiveViewer.on_point` syncs it. It needs a display (an X
server: DISPLAY set); without one `LiveViewer` says so in one line instead of hanging.

Example (the wiring into the tracer)::

    with LiveViewer(ws) as viewer:
        run_trace(..., on_point=viewer.on_point)
"""

from __future__ import annotations

from typing import Any

import os
import threading

import numpy as np

from forcetrace.contour import ContourPoint
from forcetrace.errors import RenderError
from forcetrace.render.cameras import DEFAULT_CAMERA, PRESETS
from forcetrace.render.picture import contour_overlay, light_scene
from forcetrace.render.scene import add_overlay

CLOSE_TIMEOUT_S = 5.0
"""How long closing waits for the viewer's window thread to end [s]."""

NO_DISPLAY_MESSAGE = ("the live viewer needs a display: set DISPLAY (e.g. run under xvfb-run, "
                      "from Debian's xvfb) or leave out --view")


class LiveViewer:
    """A passive MuJoCo viewer window on an open workstation (a context manager; opens on enter).

    Args:
        ws: An open Workstation.
        every: Sync the window at every `every`-th recorded point (>= 1); the last point is
            always shown on close.
        keep_open: On close, wait until the user closes the window.
        camera: Where the window looks from first: a preset name (`forcetrace.render.cameras`;
            default overview); the user can turn the view with the mouse.
    """

    def __init__(self, ws, *, every: int = 1, keep_open: bool = False, camera: str | None = None):
        if int(every) < 1:
            raise RenderError(f"every={every}: give every >= 1")
        camera = camera or DEFAULT_CAMERA
        if camera not in PRESETS:
            raise RenderError(f"the live viewer has no camera {camera!r}; use one of {', '.join(PRESETS)}")
        self.ws, self.every, self.keep_open, self.camera = ws, int(every), keep_open, camera
        self._p: list[np.ndarray] = []
        self._f: list[np.ndarray] = []
        self._handle: Any = None  # mujoco.viewer.Handle while open
        self._threads: set[threading.Thread] = set()
        self.syncs = 0

    def __enter__(self) -> LiveViewer:
        require_display()
        import mujoco.viewer

        light_scene(self.ws.model)
        before = set(threading.enumerate())
        self._handle = mujoco.viewer.launch_passive(self.ws.model, self.ws.data,
                                                    show_left_ui=False, show_right_ui=False)
        self._threads = set(threading.enumerate()) - before
        self._aim(PRESETS[self.camera])
        self._show()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    @property
    def is_running(self) -> bool:
        """True while the window is open."""
        return self._handle is not None and self._handle.is_running()

    def on_point(self, point: ContourPoint) -> None:
        """Note one recorded point and, at every `every`-th, show it (the tracer's hook)."""
        self._p.append(np.asarray(point.p_base_m, dtype=float))
        self._f.append(np.asarray(point.f_base_n, dtype=float))
        if (len(self._p) - 1) % self.every == 0:
            self._show()

    def refresh(self) -> None:
        """Show the arm where it is now, with the contour so far (e.g. after a shell command)."""
        self._show()

    def close(self) -> None:
        """Show the last state, optionally wait for the user, close the window."""
        if self._handle is None:
            return
        self._show()
        if self.keep_open:
            import time

            while self.is_running:
                time.sleep(0.05)
        handle, self._handle = self._handle, None
        handle.close()
        for thread in self._threads:  # the window's thread uses the model: let it finish first
            thread.join(timeout=CLOSE_TIMEOUT_S)

    def _show(self) -> None:
        if not self.is_running:
            return  # the user closed the window: the trace goes on without it
        with self._handle.lock():
            scene = self._handle.user_scn
            scene.ngeom = 0
            add_overlay(scene, contour_overlay(np.array(self._p).reshape(-1, 3),
                                               np.array(self._f).reshape(-1, 3)))
        self._handle.sync()
        self.syncs += 1

    def _aim(self, view) -> None:
        with self._handle.lock():
            cam = self._handle.cam
            cam.lookat[:] = np.array([*self.ws.table_origin_m, 0.0]) + np.asarray(view.lookat_offset_m)
            cam.distance, cam.azimuth, cam.elevation = view.distance_m, view.azimuth_deg, view.elevation_deg


def require_display() -> None:
    """Raise RenderError (one line) unless an X display can be opened."""
    if not os.environ.get("DISPLAY"):
        raise RenderError(NO_DISPLAY_MESSAGE)
    import glfw

    if not glfw.init():
        raise RenderError(f"cannot open the display {os.environ['DISPLAY']!r}: {NO_DISPLAY_MESSAGE}")
