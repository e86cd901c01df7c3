"""Which OpenGL backend draws offscreen pictures, and a clear error when none can.

MuJoCo draws through an OpenGL context made by one of three backends: GLFW (needs an X display),
EGL (headless; Mesa's llvmpipe software renderer on a machine without a GPU) and OSMesa
(headless, pure software). The choice follows the MUJOCO_GL environment variable when it is set;
otherwise GLFW when a display is set, else EGL, else OSMesa when the EGL library is missing.

The context is made here from the backend's own class (``mujoco.egl``, ``mujoco.osmesa``,
``mujoco.glfw``) rather than through ``mujoco.Renderer``, whose backend is fixed once, when
mujoco is first imported: the simulator imports mujoco long before anything is drawn, and often
before anyone knew a picture would be wanted.
"""

from __future__ import annotations

import ctypes.util
import importlib
import os
from collections.abc import Mapping

from forcetrace.errors import RenderError

BACKENDS = ("egl", "osmesa", "glfw")
"""The backends MUJOCO_GL may name (Linux)."""

SYSTEM_PACKAGES = {
    "egl": "libegl1 libegl-mesa0 libgl1-mesa-dri",
    "osmesa": "libosmesa6",
    "glfw": "libgl1 libglx-mesa0 and an X display (Debian's xvfb gives one without a screen)",
}
"""Debian packages each backend needs."""

_LIBRARY = {"egl": "EGL", "osmesa": "OSMesa", "glfw": "GL"}


def choose_backend(environ: Mapping[str, str] | None = None) -> str:
    """The backend to draw offscreen with.

    Args:
        environ: Environment to read MUJOCO_GL and DISPLAY from (default: os.environ).

    Returns:
        One of BACKENDS.

    Raises:
        RenderError: MUJOCO_GL names no backend, or no backend's system library is installed
            (the message names the Debian packages).
    """
    environ = os.environ if environ is None else environ
    requested = environ.get("MUJOCO_GL", "").strip().lower()
    if requested:
        if requested not in BACKENDS:
            raise RenderError(f"MUJOCO_GL={requested!r} is not a backend; use one of {', '.join(BACKENDS)}")
        return requested
    if environ.get("DISPLAY"):
        return "glfw"
    for backend in ("egl", "osmesa"):
        if library_installed(backend):
            return backend
    raise RenderError(no_backend_message())


def library_installed(backend: str) -> bool:
    """True when the backend's system library (libEGL, libOSMesa, libGL) can be found."""
    return ctypes.util.find_library(_LIBRARY[backend]) is not None


def no_backend_message() -> str:
    """The one-line message for a machine with no usable OpenGL library."""
    return ("no OpenGL backend for offscreen pictures: install Debian's "
            f"{SYSTEM_PACKAGES['egl']} (EGL) or {SYSTEM_PACKAGES['osmesa']} (OSMesa), "
            "or set DISPLAY to an X display")


def open_context(width: int, height: int, *, backend: str | None = None):
    """Make an OpenGL context and make it current.

    Args:
        width: Largest picture width [pixels].
        height: Largest picture height [pixels].
        backend: One of BACKENDS; default `choose_backend()`.

    Returns:
        The backend's GLContext (has ``make_current()`` and ``free()``).

    Raises:
        RenderError: The backend cannot make a context; the message says what to install or set.
    """
    backend = backend or choose_backend()
    try:
        module = importlib.import_module(f"mujoco.{backend}")
        context = module.GLContext(width, height)
        context.make_current()
    except Exception as error:  # each backend fails differently (ImportError, RuntimeError, GLError)
        raise RenderError(_context_message(backend, error)) from error
    return context


def _context_message(backend: str, error: BaseException) -> str:
    others = [name for name in BACKENDS if name != backend]
    detail = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
    return (f"cannot make an OpenGL context with MUJOCO_GL={backend} ({detail}); it needs Debian's "
            f"{SYSTEM_PACKAGES[backend]}; or start again with MUJOCO_GL set to one of "
            f"{', '.join(others)}")
