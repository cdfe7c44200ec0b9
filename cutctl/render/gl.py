"""An OpenGL context for offscreen rendering: EGL headless, OSMesa as a fallback, GLFW on a display.

``mujoco`` reads ``MUJOCO_GL`` once, when it is first imported, and by then (inside
``cutctl execute``) it usually has been; so the context is made here from the backend
modules directly rather than through ``mujoco.Renderer``. Order tried: the backend
named by ``MUJOCO_GL`` if set; else ``glfw`` when a display exists (``DISPLAY`` or
``WAYLAND_DISPLAY``), then ``egl``, then ``osmesa``, each only if its native library
is found (PyOpenGL fixes its platform on first import, so an EGL that is installed but
fails to start cannot always hand over to OSMesa in the same process: then set
``MUJOCO_GL=osmesa``). The first that gives a current context wins; if none does,
:class:`~cutctl.errors.RenderError` names what was tried.
"""

from __future__ import annotations

import ctypes.util
import importlib
import os
from typing import Any

from cutctl.errors import RenderError

BACKENDS = ("egl", "osmesa", "glfw")


def has_display() -> bool:
    """Whether a window system is reachable (X11 or Wayland)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _library_present(backend: str) -> bool:
    """Whether the backend's native library can be found (checked before any import:
    PyOpenGL binds its platform once, so a failed EGL import would spoil OSMesa)."""
    library = {"egl": "EGL", "osmesa": "OSMesa", "glfw": "GL"}[backend]
    return ctypes.util.find_library(library) is not None


def backend_order() -> list[str]:
    """Backends to try, best first (see the module docstring), whose library exists."""
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    order = ["glfw", "egl", "osmesa"] if has_display() else ["egl", "osmesa"]
    if requested in BACKENDS:
        order = [requested, *(b for b in order if b != requested)]
    return [b for b in order if b == requested or _library_present(b)]


def make_gl_context(width: int, height: int) -> tuple[Any, str]:
    """Create and make current an offscreen OpenGL context.

    Args:
        width: Largest framebuffer width that will be rendered [px].
        height: Largest framebuffer height [px].

    Returns:
        (context, backend name); the context has ``make_current()`` and ``free()``.

    Raises:
        RenderError: No backend could create a context.
    """
    failures = []
    for backend in backend_order():
        platform = os.environ.get("PYOPENGL_PLATFORM")
        try:
            if backend in ("egl", "osmesa") and platform not in (None, "", backend):
                raise RuntimeError(f"PYOPENGL_PLATFORM={platform} already chosen")
            module = importlib.import_module(f"mujoco.{backend}")
            context = module.GLContext(width, height)
            context.make_current()
            return context, backend
        except Exception as exc:  # any failure of a backend: try the next one
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            failures.append(f"{backend}: {reason}")
            if os.environ.get("PYOPENGL_PLATFORM") == backend and platform is None:
                os.environ.pop("PYOPENGL_PLATFORM", None)  # let the next backend choose
    if not failures:
        failures.append("neither libEGL nor libOSMesa found, and no display")
    raise RenderError("no OpenGL context for rendering (" + "; ".join(failures)
                      + "); install EGL or OSMesa (e.g. libosmesa6), or set MUJOCO_GL=osmesa")
