"""The glfw window backend under Xvfb: open a window, draw, present, read the screen back."""
from __future__ import annotations

import numpy as np
import pytest

import render
from render import RegionLayer, Renderer, WindowOutput
from render_helpers import assert_images_close, smooth_noise


def read_screen(context) -> np.ndarray:
    """The window's back buffer as BGR, top row first."""
    screen = context.screen()
    w, h = screen.size
    rgb = np.frombuffer(screen.read(components=3), np.uint8).reshape(h, w, 3)
    return np.ascontiguousarray(rgb[::-1, :, ::-1])


def test_window_draws_presents_and_reads_back(display):
    image = smooth_noise(90, 160, seed=3)
    with render.create_context(headless=False, size=(320, 180), vsync=False) as context:
        assert not context.headless and context.size == (320, 180)
        renderer = Renderer(context, (160, 90), (160, 90), frame_provider=lambda c, i: image)
        try:
            renderer.draw([RegionLayer(0, ("c", 0))])
            assert_images_close(renderer.read(), image, 0, what="offscreen")
            out = WindowOutput(context, fps=60)
            for _ in range(3):
                out.write(renderer)
            renderer.present(context.screen())  # what the next swap would show
            shown = read_screen(context)
            assert out.pacer.frame == 3
        finally:
            renderer.release()
    upscaled = np.repeat(np.repeat(image, 2, 0), 2, 1).astype(np.int16)
    assert np.abs(shown.astype(np.int16) - upscaled)[4:-4, 4:-4].mean() < 3  # right way up


def test_fullscreen_on_a_monitor_by_index_and_name(display):
    with render.create_context(headless=False, fullscreen=True, monitor=0) as context:
        assert context.size == (1280, 720)  # Xvfb's screen mode
        name = render.context.window.list_monitors()[0]
    with render.create_context(headless=False, fullscreen=True, monitor=name) as context:
        assert context.size == (1280, 720)
    with pytest.raises(ValueError, match="not found"):
        render.create_context(headless=False, fullscreen=True, monitor="no such monitor")
