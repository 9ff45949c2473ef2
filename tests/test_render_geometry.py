"""Letterbox and crop: the placement arithmetic, and the rendered pictures."""
from __future__ import annotations

import numpy as np
import pytest

from render import RegionLayer, place
from render_helpers import assert_images_close, make_renderer


def test_letterbox_centres_the_whole_picture():
    assert place((640, 480), (1920, 1080)).viewport == (240, 0, 1440, 1080)  # side bars
    assert place((1920, 1080), (640, 480)).viewport == (0, 60, 640, 360)   # top/bottom bars
    assert place((1280, 720), (1920, 1080)).viewport == (0, 0, 1920, 1080)
    assert place((640, 480), (1920, 1080)).uv == (0.0, 0.0, 1.0, 1.0)


def test_crop_fills_the_output_with_the_centre():
    p = place((640, 480), (1920, 1080), "crop")
    assert p.viewport == (0, 0, 1920, 1080)
    assert p.uv == pytest.approx((0.0, 0.125, 1.0, 0.875))  # 360 of 480 rows
    assert place((200, 100), (100, 100), "crop").uv == pytest.approx((0.25, 0.0, 0.75, 1.0))


def test_unknown_fit_is_refused():
    with pytest.raises(ValueError, match="fit"):
        place((4, 4), (4, 4), "stretch")


def quadrants(w, h):
    """Four flat colours, one a quadrant: easy to find after scaling."""
    image = np.empty((h, w, 3), np.uint8)
    image[: h // 2, : w // 2] = (255, 0, 0)
    image[: h // 2, w // 2:] = (0, 255, 0)
    image[h // 2:, : w // 2] = (0, 0, 255)
    image[h // 2:, w // 2:] = (255, 255, 255)
    return image


def render_once(gl, image, output, fit):
    h, w = image.shape[:2]
    renderer = make_renderer(gl, {("c", 0): image}, (w, h), output, fit=fit)
    try:
        renderer.draw([RegionLayer(0, ("c", 0))])
        return renderer.read()
    finally:
        renderer.release()


def test_letterbox_draws_black_bars_and_the_upscaled_picture(gl):
    out = render_once(gl, quadrants(32, 24), (128, 48), "letterbox")  # picture 64x48 at x=32
    assert out.shape == (48, 128, 3)
    assert out[:, :32].max() == 0 and out[:, 96:].max() == 0
    expected = np.repeat(np.repeat(quadrants(32, 24), 2, 0), 2, 1)
    inside = (np.r_[0:22, 26:48][:, None], np.r_[0:30, 34:64][None, :])  # away from the seams
    assert_images_close(out[:, 32:96], expected, 0, region=inside, what="letterbox")


def test_crop_shows_the_centre_of_the_picture(gl):
    image = quadrants(64, 32)
    image[:, :16] = 90  # the outer quarters must be cut away
    image[:, 48:] = 90
    out = render_once(gl, image, (32, 32), "crop")
    assert_images_close(out, image[:, 16:48], 0, what="crop")
