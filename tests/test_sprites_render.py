"""render/sprites.py headless against numpy: premultiplied sprites over a background, flipped
crops, crossfades between two crops at two places, many sprites in order, sheets released."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from render.sprites import SpriteDraw, SpriteRenderer
from render_helpers import assert_images_close, smooth_noise

W, H = 96, 64


def premultiplied(h: int, w: int, seed: int) -> np.ndarray:
    """A BGRA crop: textured colour, an alpha ramp (opaque to clear), premultiplied."""
    colour = smooth_noise(h, w, seed=seed, blur=1.0).astype(np.float32)
    alpha = np.tile(np.linspace(1.0, 0.0, w, dtype=np.float32), (h, 1))
    alpha[:, : w // 3] = 1.0
    return np.dstack([colour * alpha[..., None], alpha * 255]).round().astype(np.uint8)


def over(background: np.ndarray, crop: np.ndarray, x: int, y: int) -> np.ndarray:
    """numpy's premultiplied 'over' of ``crop`` at integer (x, y)."""
    out = background.astype(np.float32).copy()
    h, w = crop.shape[:2]
    c = crop.astype(np.float32)
    region = out[y:y + h, x:x + w]
    region[:] = c[..., :3] + region * (1 - c[..., 3:] / 255)
    return out


@pytest.fixture(scope="module")
def background():
    return smooth_noise(H, W, seed=9)


@pytest.fixture
def renderer(gl, background):
    r = SpriteRenderer(gl, (W, H), background)
    yield r
    r.release()


def test_one_sprite_over_the_background(renderer, background):
    crop = premultiplied(20, 30, 1)
    sheet = renderer.add_sheet([crop, premultiplied(10, 12, 2)])
    renderer.draw([SpriteDraw(sheet, 0, (17, 9))])
    assert_images_close(renderer.read(), np.rint(over(background, crop, 17, 9)).astype(np.uint8),
                        tolerance=2)


def test_flipped_crop(renderer, background):
    crop = premultiplied(20, 30, 3)
    sheet = renderer.add_sheet([crop])
    renderer.draw([SpriteDraw(sheet, 0, (40, 30), a_flip=True)])
    want = over(background, crop[:, ::-1], 40, 30)
    assert_images_close(renderer.read(), np.rint(want).astype(np.uint8), tolerance=2)


@pytest.mark.parametrize("weight", [0.25, 0.5, 0.8])
def test_crossfade_of_two_crops_at_their_own_places(renderer, background, weight):
    a, b = premultiplied(16, 20, 4), premultiplied(12, 24, 5)
    sheet = renderer.add_sheet([a, b])
    renderer.draw([SpriteDraw(sheet, 0, (10, 10), False, 1, (20, 14), False, weight)])
    mix = np.zeros((H, W, 4), np.float32)
    mix[10:26, 10:30] += (1 - weight) * a
    mix[14:26, 20:44] += weight * b
    want = mix[..., :3] + background * (1 - mix[..., 3:] / 255)
    assert_images_close(renderer.read(), np.rint(want).astype(np.uint8), tolerance=2)


def test_many_sprites_drawn_in_order_across_sheets(renderer, background):
    crops = [premultiplied(10, 14, s) for s in range(6)]
    first, second = renderer.add_sheet(crops[:3]), renderer.add_sheet(crops[3:])
    places = [(3, 4), (9, 8), (60, 40), (12, 10), (70, 5), (64, 44)]
    draws = [SpriteDraw(first if k < 3 else second, k % 3, p) for k, p in enumerate(places)]
    draws = draws[:2] + draws[3:4] + draws[2:3] + draws[4:]  # two runs of sheet 0 and 1
    renderer.draw(draws)
    want = background.astype(np.float32)
    for d in draws:
        crop = crops[d.a + (3 if d.sheet == second else 0)]
        want = over(want, crop, int(d.a_origin[0]), int(d.a_origin[1]))
    assert_images_close(renderer.read(), np.rint(want).astype(np.uint8), tolerance=3)


def test_a_removed_sheet_is_released_and_refused(renderer):
    sheet = renderer.add_sheet([premultiplied(8, 8, 7)])
    texture = renderer._sheets[sheet][0]
    renderer.remove_sheet(sheet)
    assert texture not in renderer._resources
    with pytest.raises(ValueError, match="removed"):
        renderer.draw([SpriteDraw(sheet, 0, (0, 0))])


def test_present_shows_the_canvas_letterboxed(gl, renderer):
    """What a window output shows: the canvas fitted into the screen's framebuffer."""
    crop = premultiplied(20, 30, 8)
    sheet = renderer.add_sheet([crop])
    renderer.draw([SpriteDraw(sheet, 0, (30, 20))])
    canvas = renderer.read()
    target = gl.ctx.texture((2 * W, 2 * H), 4)
    fbo = gl.ctx.framebuffer(color_attachments=[target])
    try:
        renderer.present(fbo, flip=False)
        shown = np.frombuffer(fbo.read(components=3), np.uint8).reshape(2 * H, 2 * W, 3)
        want = cv2.cvtColor(cv2.resize(canvas, (2 * W, 2 * H), interpolation=cv2.INTER_LINEAR),
                            cv2.COLOR_BGR2RGB)
        assert np.abs(shown.astype(int) - want).mean() < 3
    finally:
        fbo.release()
        target.release()
