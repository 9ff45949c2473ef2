"""GL contexts: one backend per module under a shared base, as moderngl-window lays them out, so
the renderer never knows which it runs on.

* :mod:`.base` - :class:`GLContext`, GL error checks, the EGL probe;
* :mod:`.headless` - EGL with no surface (tests, ``synth``, the benchmarks);
* :mod:`.window` - a glfw window, windowed or full-screen.

:func:`create_context` imports a backend by name from :data:`BACKENDS` only when it is asked
for, so a machine without a display or glfw never loads the window backend.
"""
from __future__ import annotations

import importlib

from .base import Clock, GLContext, GPUMemoryError, check_gl, egl_current_context
from .headless import HeadlessContext

BACKENDS = {"headless": "render.context.headless:HeadlessContext",
            "window": "render.context.window:WindowContext"}


def backend_class(name: str) -> type[GLContext]:
    """The context class of backend ``name`` (a key of :data:`BACKENDS`), imported now."""
    module, _, cls = BACKENDS[name].partition(":")
    return getattr(importlib.import_module(module), cls)


def create_context(
    headless: bool = True,
    *,
    fullscreen: bool = False,
    monitor: str | int | None = None,
    size: tuple[int, int] = (1280, 720),
    vsync: bool = True,
    title: str = "installation",
    clock: Clock | None = None,
) -> GLContext:
    """Open a GL context: headless EGL, or a glfw window (windowed or full-screen).

    ``monitor`` picks the full-screen monitor by index or by (a part of) its name; with
    ``fullscreen`` the window takes that monitor's current video mode and ``size`` is ignored.
    """
    if headless:
        return backend_class("headless")(size, clock)
    return backend_class("window")(size=size, fullscreen=fullscreen, monitor=monitor,
                                   vsync=vsync, title=title, clock=clock)


__all__ = ["BACKENDS", "Clock", "GLContext", "GPUMemoryError", "HeadlessContext", "backend_class",
           "check_gl", "create_context", "egl_current_context"]
