"""What every GL context backend shares: the :class:`GLContext` base (a moderngl context with
a size, a clock and presentation hooks), GL error checks, and the EGL probe the backends use to
keep EGL and GLX contexts apart on one thread. Every backend carries an injectable ``clock``
(seconds, a float) so time-driven code (frame pacing) can be tested without waiting.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import time
from typing import Callable

import moderngl

from ..errors import RenderError

Clock = Callable[[], float]


class GPUMemoryError(RenderError, MemoryError):
    """The GL implementation could not allocate a texture or buffer.

    OpenGL reports this through ``glGetError`` only; the call that failed returns normally, so
    :func:`check_gl` must be called after every large allocation.
    """


def check_gl(ctx: moderngl.Context, what: str) -> None:
    """Raise if ``ctx.error`` reports a failure of the call that made ``what``."""
    error = ctx.error
    if error == "GL_NO_ERROR":
        return
    if error == "GL_OUT_OF_MEMORY":
        raise GPUMemoryError(f"out of GPU memory allocating {what}; lower the budget or size")
    raise RuntimeError(f"OpenGL error {error} while creating {what}")


class GLContext:
    """A moderngl context plus what a backend adds: a size, a clock, presentation hooks.

    ``ctx`` is the moderngl context. ``size`` is the drawable size in pixels (for headless
    contexts, the size asked for; nothing is drawn to it directly). Backends override
    :meth:`screen`, :meth:`swap` and :meth:`_close`.
    """

    headless = True

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], clock: Clock | None):
        self.ctx = ctx
        self.size = (int(size[0]), int(size[1]))
        self.clock: Clock = clock or time.perf_counter
        self._released = False

    @property
    def renderer_name(self) -> str:
        """The GL renderer string, e.g. ``llvmpipe (LLVM 15.0.6, 256 bits)``."""
        return self.ctx.info["GL_RENDERER"]

    def screen(self) -> moderngl.Framebuffer:
        """The framebuffer a window presents; headless contexts have none."""
        raise RuntimeError("a headless context has no screen; use Renderer.read() instead")

    def swap(self) -> None:
        """Show the screen framebuffer (waits for vsync when it is on)."""
        raise RuntimeError("a headless context has no screen to swap")

    @property
    def should_close(self) -> bool:
        """True once the user asked to close the window (never for headless contexts)."""
        return False

    def release(self) -> None:
        """Release the context and what the backend holds; safe to call twice."""
        if self._released:
            return
        self._released = True
        self._close()

    def _close(self) -> None:
        self.ctx.release()

    def __enter__(self) -> "GLContext":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _load_egl():
    try:
        egl = ctypes.CDLL(ctypes.util.find_library("EGL") or "libEGL.so.1")
    except OSError:
        return None
    egl.eglGetCurrentContext.restype = egl.eglGetCurrentDisplay.restype = ctypes.c_void_p
    egl.eglMakeCurrent.argtypes = [ctypes.c_void_p] * 4
    return egl


_EGL = _load_egl()


def egl_current_context() -> int:
    """The EGL context current on this thread (0 if none).

    Needed because moderngl's release destroys an EGL context without unbinding it, and with one
    still current the GLX window context cannot be made current (libglvnd: BadAccess, which
    Xlib turns into the process exiting).
    """
    return (_EGL.eglGetCurrentContext() or 0) if _EGL else 0


def egl_unbind(context: int) -> None:
    """Unbind ``context`` where it is still current on this thread (after its release)."""
    if context and egl_current_context() == context:
        _EGL.eglMakeCurrent(_EGL.eglGetCurrentDisplay(), None, None, None)
