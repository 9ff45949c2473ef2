"""The glfw window backend: windowed or full-screen on a chosen monitor, with vsync.

Imported only when a window is asked for (:func:`render.context.create_context`), so that
importing ``render`` never loads glfw or needs a display. glfw is initialised by the first
window and terminated with the last one.
"""
from __future__ import annotations

import glfw
import moderngl

from ..errors import RenderError, RenderInputError
from .base import Clock, GLContext, egl_current_context

_open_windows = 0


class WindowUnavailableError(RenderError, RuntimeError):
    """glfw could not start (no display, no GLX/EGL) or could not open the window."""


def _glfw_error() -> str:
    code, text = glfw.get_error()
    if not code:
        return "no detail"
    return f"{text.decode() if isinstance(text, bytes) else text} (glfw error {code:#x})"


def list_monitors() -> list[str]:
    """Names of the connected monitors, in glfw's order (index 0 is the primary)."""
    return [glfw.get_monitor_name(m).decode(errors="replace") for m in glfw.get_monitors() or []]


def _pick_monitor(monitor: str | int | None):
    monitors = glfw.get_monitors() or []
    if not monitors:
        raise WindowUnavailableError("no monitor is connected")
    if monitor is None:
        return glfw.get_primary_monitor()
    names = list_monitors()
    if isinstance(monitor, int):
        if 0 <= monitor < len(monitors):
            return monitors[monitor]
    else:
        for handle, name in zip(monitors, names):
            if monitor.lower() in name.lower():
                return handle
    raise RenderInputError(f"monitor {monitor!r} not found; connected: {names}")


def _close_on_escape(window, key, scancode, action, mods) -> None:
    if key == glfw.KEY_ESCAPE and action == glfw.PRESS:
        glfw.set_window_should_close(window, True)


class WindowContext(GLContext):
    """A glfw window with a GL 3.3 core context; ``screen()`` is its default framebuffer."""

    headless = False

    def __init__(self, *, size: tuple[int, int], fullscreen: bool, monitor: str | int | None,
                 vsync: bool, title: str, clock: Clock | None):
        global _open_windows
        if egl_current_context():
            raise WindowUnavailableError("a headless (EGL) context is current on this thread; "
                                         "release it before opening a window")
        if _open_windows == 0 and not glfw.init():
            raise WindowUnavailableError(f"glfw could not start: {_glfw_error()}")
        _open_windows += 1
        try:
            self._window = self._open(size, fullscreen, monitor, title)
            glfw.make_context_current(self._window)
            glfw.swap_interval(1 if vsync else 0)
            ctx = moderngl.create_context(require=330)
        except BaseException:
            self._terminate_if_last()
            raise
        super().__init__(ctx, glfw.get_framebuffer_size(self._window), clock)
        self.vsync = vsync

    @staticmethod
    def _open(size, fullscreen, monitor, title):
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        glfw.window_hint(glfw.RESIZABLE, False)
        target = None
        if fullscreen:
            target = _pick_monitor(monitor)
            mode = glfw.get_video_mode(target)
            glfw.window_hint(glfw.REFRESH_RATE, mode.refresh_rate)
            size = (mode.size.width, mode.size.height)
        window = glfw.create_window(int(size[0]), int(size[1]), title, target, None)
        if not window:
            raise WindowUnavailableError(f"glfw could not open a window: {_glfw_error()}")
        if fullscreen:
            glfw.set_input_mode(window, glfw.CURSOR, glfw.CURSOR_HIDDEN)
        glfw.set_key_callback(window, _close_on_escape)
        return window

    @property
    def refresh_rate(self) -> float | None:
        """The refresh rate of the monitor the window is on, in Hz (None if unknown)."""
        monitor = glfw.get_window_monitor(self._window) or glfw.get_primary_monitor()
        mode = glfw.get_video_mode(monitor) if monitor else None
        return float(mode.refresh_rate) if mode and mode.refresh_rate else None

    def screen(self) -> moderngl.Framebuffer:
        return self.ctx.screen  # sized when the (non-resizable) window was made

    def swap(self) -> None:
        glfw.swap_buffers(self._window)
        glfw.poll_events()

    @property
    def should_close(self) -> bool:
        return bool(glfw.window_should_close(self._window))

    def _close(self) -> None:
        self.ctx.release()
        glfw.destroy_window(self._window)
        self._terminate_if_last()

    @staticmethod
    def _terminate_if_last() -> None:
        global _open_windows
        _open_windows -= 1
        if _open_windows == 0:
            glfw.terminate()
