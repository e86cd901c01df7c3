"""A video of a trace as it runs: one frame per recorded point (or per k-th point).

GIF is written with Pillow, every frame in one palette made from the first frame plus the exact
colours of the overlay and the part (so the yellow part, the blue contour and the green force
arrow keep their colours from frame to frame); MP4 with imageio and its ffmpeg plugin (the
``imageio-ffmpeg`` package, which ships the ffmpeg program), streamed frame by frame, full colour.

The default view is the close-up following the probe (`forcetrace.render.cameras`), with the
legend of the contour and the force arrow in each frame (`forcetrace.render.caption`).

Frames: with ``every = k`` a frame is taken at points 0, k, 2k, ... and, on `close`, one
closing frame; so n points give ceil(n / k) + 1 frames. Each frame shows the arm as it is at
that moment, the contour recorded so far and the force of the newest point as an arrow; the
closing frame shows the workstation as the trace left it (the probe backed off and lifted), the
whole contour and no arrow: its legend gives the last contact's force ("last contact 13.9 oz").

Example (the wiring into the tracer)::

    with VideoRecorder(ws, "trace.gif", fps=15) as video:
        run_trace(..., on_point=video.on_point)
"""

from __future__ import annotations

from typing import Any

from pathlib import Path
from typing import Any

import numpy as np

from forcetrace.contour import ContourPoint
from forcetrace.errors import RenderError
from forcetrace.render.picture import WorkstationCamera, contour_overlay
from forcetrace.render.scene import CONTOUR_RGBA, FORCE_RGBA

VIDEO_SUFFIXES = (".gif", ".mp4")
"""File types VideoRecorder writes."""

DEFAULT_VIDEO_SIZE = (480, 352)
"""Default frame size (width, height) [pixels]; multiples of 16, as MP4 wants."""

DEFAULT_VIDEO_CAMERA = "closeup"
"""Default view of a video: the close-up, following the probe."""

FIXED_COLOURS = (CONTOUR_RGBA, FORCE_RGBA, (0.85, 0.75, 0.4), (0.9, 0.3, 0.2), (0.0, 0.0, 0.0),
                 (1.0, 1.0, 1.0))
"""Colours every GIF palette holds exactly, with darker shades: contour, force arrow, the part,
the probe ball, the legend's text and box."""

SHADES = (0.35, 0.55, 0.75, 1.0)
"""Brightness factors of each fixed colour in the palette."""


class VideoRecorder:
    """Records frames of a running trace and writes the video on close (a context manager).

    Args:
        ws: An open Workstation.
        path: Output file, ending in .gif or .mp4.
        fps: Frames per second of the video [1/s].
        size: Frame (width, height) [pixels]; MP4 wants both multiples of 16.
        camera: A camera name ("closeup", "overview", "top", "side", ...).
        every: Take a frame at every `every`-th recorded point (>= 1).
        backend: OpenGL backend; default chosen from the environment.
        follow: Aim the camera at the probe in every frame (default: for the close-up).
        quiet: No progress line while the file is written (see `forcetrace.terminal.progress`).

    Attributes:
        written: The file written, once `close` has written it (None before, or with no frame).

    Raises:
        RenderError: Unknown file type, MP4 without imageio-ffmpeg, or every < 1.
    """

    def __init__(self, ws, path: str | Path, *, fps: float = 15.0,
                 size: tuple[int, int] = DEFAULT_VIDEO_SIZE, camera: str = DEFAULT_VIDEO_CAMERA,
                 every: int = 1, backend: str | None = None, follow: bool | None = None,
                 quiet: bool = False):
        self.path = Path(path)
        check_video_path(self.path)
        if int(every) < 1 or fps <= 0:
            raise RenderError(f"every={every} and fps={fps}: give every >= 1 and fps > 0")
        self.ws, self.fps, self.every, self.size = ws, float(fps), int(every), size
        self.quiet = quiet
        self.written: Path | None = None
        follow = camera == DEFAULT_VIDEO_CAMERA if follow is None else follow
        self._camera = WorkstationCamera(ws, camera=camera, size=size, backend=backend, follow=follow)
        self._p: list[np.ndarray] = []
        self._f: list[np.ndarray] = []
        self._sink: _GifSink | _Mp4Sink | None = None
        self.frames = 0

    def __enter__(self) -> VideoRecorder:
        self._camera.__enter__()
        self._sink = _GifSink(self.fps) if self.path.suffix.lower() == ".gif" else _Mp4Sink(self.path, self.fps)
        return self

    def __exit__(self, exc_type, *exc_info: object) -> None:
        self.close()

    def on_point(self, point: ContourPoint) -> None:
        """Note one recorded point; grab a frame if it is an `every`-th one (the tracer's hook)."""
        self._p.append(np.asarray(point.p_base_m, dtype=float))
        self._f.append(np.asarray(point.f_base_n, dtype=float))
        if (len(self._p) - 1) % self.every == 0:
            self._grab()

    def close(self) -> Path | None:
        """Take the closing frame (the workstation as the trace left it: the probe lifted off,
        the contour without the force arrow, the last contact's force in the legend), write
        the file, free the GL context.

        Returns:
            The file written, or None when no point was recorded (then nothing is written).
        """
        if self._sink is None:
            return None
        if self._p:
            self._grab(in_contact=False)
        sink, self._sink = self._sink, None
        self._camera.__exit__(None, None, None)
        if not self.frames:
            return sink.discard()
        from forcetrace.terminal.progress import Progress

        with Progress(f"video {self.path.name}", quiet=self.quiet) as progress:
            progress.show(f"writing {self.frames} frames", now=True)
            self.written = sink.finish(self.path)
            progress.show(f"{self.frames} frames written", now=True)
        return self.written

    def _grab(self, *, in_contact: bool = True) -> None:
        if self._sink is None:
            raise RenderError("the video recorder is not open; use it as `with VideoRecorder(...) as video:`")
        overlay = contour_overlay(np.array(self._p), np.array(self._f), in_contact=in_contact)
        self._sink.add(self._camera.picture(overlay))
        self.frames += 1


def check_video_path(path: Path) -> None:
    """Raise RenderError unless `path` ends in .gif, or in .mp4 with imageio-ffmpeg installed."""
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise RenderError(f"cannot write a video to {path.name!r}; use a name ending in "
                          f"{' or '.join(VIDEO_SUFFIXES)}")
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401  (the ffmpeg program imageio writes MP4 with)
        except ImportError:
            raise RenderError("MP4 needs the Python package imageio-ffmpeg "
                              "(pip install imageio-ffmpeg); or write a .gif") from None


class _GifSink:
    """Palette frames kept in memory (one byte per pixel), written by Pillow at the end; every
    frame in the one palette `gif_palette` makes from the first."""

    def __init__(self, fps: float):
        self.duration_ms = max(20, round(1000.0 / fps))
        self.images: list[Any] = []
        self.palette: Any = None

    def add(self, rgb: np.ndarray) -> None:
        from PIL import Image

        image = Image.fromarray(np.ascontiguousarray(rgb))
        if self.palette is None:
            self.palette = gif_palette(image)
        self.images.append(image.quantize(palette=self.palette, dither=Image.Dither.NONE))

    def finish(self, path: Path) -> Path:
        first, *rest = self.images
        first.save(path, save_all=True, append_images=rest, duration=self.duration_ms, loop=0)
        return path

    def discard(self) -> None:
        self.images.clear()


def gif_palette(first):
    """A 256-colour palette image: the first frame's colours (median cut) and FIXED_COLOURS in
    SHADES, so nothing that moves or appears later (contour, arrow, legend) is turned grey.

    Args:
        first: The first frame, a PIL RGB image.
    """
    from PIL import Image

    fixed = [tuple(int(round(255 * s * c)) for c in colour[:3]) for colour in FIXED_COLOURS
             for s in SHADES]
    from_frame = first.quantize(colors=256 - len(fixed), method=Image.Quantize.MEDIANCUT)
    colours = from_frame.getpalette()[: 3 * (256 - len(fixed))]
    colours += [0] * (3 * (256 - len(fixed)) - len(colours))
    palette = Image.new("P", (1, 1))
    palette.putpalette(colours + [v for rgb in fixed for v in rgb])
    return palette


class _Mp4Sink:
    """Frames streamed to ffmpeg through imageio (H.264, yuv420p: plays everywhere)."""

    def __init__(self, path: Path, fps: float):
        import imageio.v2 as imageio

        self.path = path
        self.writer = imageio.get_writer(path, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                                         pixelformat="yuv420p", macro_block_size=16)

    def add(self, rgb: np.ndarray) -> None:
        self.writer.append_data(rgb)

    def finish(self, path: Path) -> Path:
        self.writer.close()
        return path

    def discard(self) -> None:
        self.writer.close()
        self.path.unlink(missing_ok=True)
