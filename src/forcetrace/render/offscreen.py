"""Draw a MuJoCo model offscreen into numpy arrays: colour pictures and per-pixel geom ids.

The same steps as ``mujoco.Renderer`` (scene, render context, offscreen buffer, read pixels), but
on the GL context `forcetrace.render.gl` chose, so that the backend does not depend on when
mujoco was first imported.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from forcetrace.errors import RenderError
from forcetrace.render.gl import open_context

MAX_SIZE = 4096
"""Largest picture side [pixels]."""

SHADOW_SIZE_PX = 1024
"""Side of the shadow map [pixels]: the workstation model asks for 4096, which costs about
90 ms a 320x240 frame in Mesa's software renderer against 30 ms at 1024, with shadows
that look the same at picture sizes (measured with one core busy elsewhere)."""


class Offscreen:
    """An offscreen drawing surface for one model (a context manager; opens on enter).

    Typical use::

        with Offscreen(model, width=640, height=480) as surface:
            scene = surface.update(data, camera)    # MjvScene; user geoms may be added to it
            rgb = surface.read_rgb()                # (480, 640, 3) uint8, row 0 at the top
    """

    def __init__(self, model: mujoco.MjModel, *, width: int, height: int,
                 backend: str | None = None, max_geom: int = 20000,
                 shadow_size_px: int = SHADOW_SIZE_PX):
        check_size(width, height)
        self.model = model
        self.width, self.height = int(width), int(height)
        self.backend = backend
        self.max_geom = max_geom
        self.shadow_size_px = int(shadow_size_px)
        self.scene: Any = None  # mujoco.MjvScene once open
        self.option = mujoco.MjvOption()
        self._context: Any = None
        self._mjr = None

    def __enter__(self) -> Offscreen:
        vis = self.model.vis.global_
        vis.offwidth, vis.offheight = max(vis.offwidth, self.width), max(vis.offheight, self.height)
        self._context = open_context(self.width, self.height, backend=self.backend)
        quality, asked = self.model.vis.quality, self.model.vis.quality.shadowsize
        quality.shadowsize = self.shadow_size_px  # read once, by MjrContext; then put back
        try:
            self._mjr = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_150)
        finally:
            quality.shadowsize = asked
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._mjr)
        self.scene = mujoco.MjvScene(self.model, maxgeom=self.max_geom)
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        """Free the render context and the GL context (safe to call twice)."""
        if self._context is not None:
            self._context.make_current()
            if self._mjr is not None:
                self._mjr.free()
            self._mjr = None
            self._context.free()
            self._context = None

    def update(self, data: mujoco.MjData, camera: mujoco.MjvCamera) -> mujoco.MjvScene:
        """Fill the scene from the model's current state (replaces any user geoms).

        Args:
            data: The state to draw (its kinematics as of the last mj_forward / mj_step).
            camera: Where to look from.

        Returns:
            The scene; append user geoms to it before `read_rgb`.
        """
        self._require_open()
        mujoco.mjv_updateScene(self.model, data, self.option, None, camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self.scene)
        return self.scene

    def read_rgb(self) -> np.ndarray:
        """Draw the scene; the picture, shape (height, width, 3), uint8, row 0 at the top."""
        rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._draw_into(rgb)
        return np.flipud(rgb)

    def read_geom_ids(self) -> np.ndarray:
        """Which model geom each pixel shows, shape (height, width), int; -1 for none.

        Pixels of user geoms (overlays) and of the background are -1.
        """
        flags = self.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        try:
            rgb = self.read_rgb().astype(np.int64)
        finally:
            flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
        return self._segment_to_geom(rgb[..., 0] + 256 * rgb[..., 1] + 65536 * rgb[..., 2] - 1)

    def _segment_to_geom(self, segment: np.ndarray) -> np.ndarray:
        lookup = np.full(self.scene.ngeom + 1, -1, dtype=np.int64)
        for index in range(self.scene.ngeom):
            geom = self.scene.geoms[index]
            if geom.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lookup[index] = geom.objid
        valid = (segment >= 0) & (segment < self.scene.ngeom)
        return np.where(valid, lookup[np.clip(segment, 0, self.scene.ngeom)], -1)

    def _draw_into(self, rgb: np.ndarray) -> None:
        self._require_open()
        self._context.make_current()
        rect = mujoco.MjrRect(0, 0, self.width, self.height)
        mujoco.mjr_render(rect, self.scene, self._mjr)
        mujoco.mjr_readPixels(rgb, None, rect, self._mjr)

    def _require_open(self) -> None:
        if self._context is None:
            raise RenderError("the offscreen surface is not open; use it as `with Offscreen(...) as s:`")


def check_size(width: int, height: int) -> None:
    """Raise RenderError unless 16 <= width, height <= MAX_SIZE pixels."""
    for name, value in (("width", width), ("height", height)):
        if not 16 <= int(value) <= MAX_SIZE:
            raise RenderError(f"picture {name} {value} px is out of range; use 16 to {MAX_SIZE} px")


def parse_size(text: str) -> tuple[int, int]:
    """Parse "WxH" (pixels) as (width, height); raises RenderError naming the valid form."""
    from forcetrace.errors import UsageError
    from forcetrace.inputs.numeric import Range, parse_numbers, shown

    pixels = Range(16, MAX_SIZE, unit="px", integer=True)
    try:
        width, height = parse_numbers(str(text).lower().replace("x", ","), allowed=(pixels, pixels),
                                      names=("W", "H"), what="size")
    except UsageError as error:
        raise RenderError(f"size {shown(str(text))} is not WxH in pixels, e.g. 640x480 ({error})") from None
    return int(width), int(height)
