"""Pass 1 rendered headless against numpy: crossfade, cut, region masks and morph."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from render import RegionLayer
from render_helpers import assert_images_close, make_renderer, smooth_noise

W, H = 96, 64


@pytest.fixture(scope="module")
def frames():
    return {("c", i): smooth_noise(H, W, seed=i, blur=1.0) for i in range(4)}


@pytest.fixture
def renderer(gl, frames):
    r = make_renderer(gl, frames, (W, H))
    yield r
    r.release()


def blend(a, b, w):
    return np.rint(a * (1.0 - w) + b * w).astype(np.uint8)


@pytest.mark.parametrize("weight", [0.0, 0.25, 0.5, 0.8, 1.0])
def test_crossfade_matches_numpy_blend(renderer, frames, weight):
    renderer.draw([RegionLayer(0, ("c", 0), ("c", 1), weight, "crossfade")])
    expected = blend(frames["c", 0].astype(np.float32), frames["c", 1], weight)
    assert_images_close(renderer.read(), expected, 2, what=f"crossfade_{weight}")


def test_cut_shows_the_nearer_frame(renderer, frames):
    for weight, shown in ((0.3, 0), (0.7, 1)):
        renderer.draw([RegionLayer(0, ("c", 0), ("c", 1), weight, "cut")])
        assert_images_close(renderer.read(), frames["c", shown], 0, what=f"cut_{weight}")


def feathered_halves():
    x = np.arange(W, dtype=np.float32)
    right = np.clip((x - W / 2) / 16 + 0.5, 0, 1)[None, :].repeat(H, 0)
    return np.ones((H, W), np.float32), right


def test_regions_composite_through_masks(renderer, frames):
    background, right = feathered_halves()
    blob = np.zeros((H, W), np.float32)
    cv2.circle(blob, (30, 30), 12, 1.0, -1)
    blob = cv2.GaussianBlur(blob, (0, 0), 3)
    renderer.set_regions([background, right, blob])
    renderer.draw([RegionLayer(0, ("c", 0)),
                   RegionLayer(1, ("c", 1), ("c", 2), 0.5),
                   RegionLayer(2, ("c", 3))])
    out = frames["c", 0].astype(np.float32)

    def q(m):  # masks are stored as 8 bits
        return (np.rint(m * 255) / 255)[..., None]

    out = (out * (1 - q(right))
           + blend(frames["c", 1].astype(np.float32), frames["c", 2], 0.5) * q(right))
    out = out * (1 - q(blob)) + frames["c", 3] * q(blob)
    assert_images_close(renderer.read(), np.rint(out).astype(np.uint8), 2, what="regions")


def test_opacity_scales_a_layers_mask(renderer, frames):
    background, right = feathered_halves()  # right: opaque tiles and feathered ones
    renderer.set_regions([background, right, background])
    renderer.draw([RegionLayer(0, ("c", 0), opacity=0.6),
                   RegionLayer(1, ("c", 1), ("c", 2), 0.5, opacity=0.3),
                   RegionLayer(2, ("c", 3), opacity=0.0)])  # opacity 0: not drawn at all
    q = (np.rint(right * 255) / 255)[..., None]
    out = frames["c", 0].astype(np.float32) * 0.6  # over black
    mid = blend(frames["c", 1].astype(np.float32), frames["c", 2], 0.5)
    out = out * (1 - 0.3 * q) + mid * (0.3 * q)
    assert_images_close(renderer.read(), np.rint(out).astype(np.uint8), 2, what="opacity")


def test_uncovered_pixels_stay_black_and_feather_blurs(renderer, frames):
    left = np.zeros((H, W), np.float32)
    left[:, : W // 2] = 1
    renderer.set_regions([left], feather_px=6)
    renderer.draw([RegionLayer(0, ("c", 0))])
    out = renderer.read()
    assert out[:, W - 8:].max() == 0
    assert_images_close(out[:, :W // 2 - 12], frames["c", 0][:, :W // 2 - 12], 0, what="inside")
    edge = out[:, W // 2].astype(np.float32) / np.maximum(frames["c", 0][:, W // 2], 1)
    assert 0.3 < float(np.median(edge)) < 0.7  # half way across the soft edge


def test_layer_for_a_missing_region_raises(renderer):
    with pytest.raises(ValueError, match="region 3"):
        renderer.draw([RegionLayer(3, ("c", 0))])


@pytest.mark.parametrize("downscale", [1, 2])
def test_morph_puts_the_midpoint_of_a_translation_where_it_belongs(gl, downscale):
    size, shift = 160, np.array([10.0, 6.0])  # b is a moved right 10 px and down 6 px
    big = smooth_noise(size + 40, size + 40, seed=7, blur=2.5)
    a = big[20:20 + size, 20:20 + size]
    b = big[20 - 6:14 + size, 20 - 10:10 + size]
    frames = {("c", 0): np.ascontiguousarray(a), ("c", 1): np.ascontiguousarray(b)}
    renderer = make_renderer(gl, frames, (size, size), flow_downscale=downscale)
    try:
        renderer.draw([RegionLayer(0, ("c", 0), ("c", 1), 0.5, "morph")])
        mid = renderer.read()
        renderer.draw([RegionLayer(0, ("c", 0), ("c", 1), 0.5, "morph")])
        assert renderer.flows.computed == 1  # the pair's flow is computed once
    finally:
        renderer.release()

    def grey(img):
        return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(np.float32)

    window = cv2.createHanningWindow((size, size), cv2.CV_32F)
    (dx, dy), _ = cv2.phaseCorrelate(grey(a), grey(mid), window)
    assert np.hypot(dx - shift[0] / 2, dy - shift[1] / 2) < 1.0, (dx, dy)
    expected = big[17:17 + size, 15:15 + size]  # a moved by half the shift
    inner = slice(16, size - 16)
    assert np.abs(mid[inner, inner].astype(int) - expected[inner, inner]).mean() < 4
