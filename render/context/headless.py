"""The headless backend: an EGL context with no surface, what tests, ``synth`` and the
benchmarks draw on (Mesa llvmpipe on a bare machine, the GPU where one is)."""
from __future__ import annotations

import moderngl

from .base import Clock, GLContext, egl_current_context, egl_unbind


class HeadlessContext(GLContext):
    """An EGL context with no surface: Mesa llvmpipe on a bare machine, the GPU where one is."""

    def __init__(self, size: tuple[int, int] = (1280, 720), clock: Clock | None = None):
        super().__init__(moderngl.create_standalone_context(backend="egl"), size, clock)
        self._egl_context = egl_current_context()

    def _close(self) -> None:
        self.ctx.release()
        egl_unbind(self._egl_context)
