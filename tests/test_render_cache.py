"""The GPU frame cache: LRU eviction, layer reuse, budget and allocation failure."""
from __future__ import annotations

import numpy as np
import pytest

from render import FrameCache, GPUMemoryError, RegionLayer, Renderer
from render_helpers import assert_images_close

W, H = 16, 8


def frame(i):
    return np.full((H, W, 3), (i, 2 * i, 3 * i), np.uint8)


class Provider:
    def __init__(self):
        self.calls = []

    def __call__(self, clip, index):
        self.calls.append((clip, index))
        return frame(index)


@pytest.fixture
def cache(gl):
    c = FrameCache(gl.ctx, (W, H), cache_bytes=3 * W * H * 4 + 100)
    yield c
    c.release()


def test_capacity_comes_from_the_byte_budget(cache):
    assert cache.capacity == 3


def test_least_recently_used_frame_is_evicted(cache):
    provider = Provider()
    cache.layers([("c", 0), ("c", 1), ("c", 2)], provider)
    cache.layers([("c", 0)], provider)             # 0 is fresh again, 1 is now the oldest
    (layer,) = cache.layers([("c", 3)], provider)
    assert ("c", 1) not in cache and ("c", 0) in cache and ("c", 3) in cache
    assert layer == 1                              # 3 took over the evicted frame's layer
    cache.layers([("c", 0), ("c", 2), ("c", 3)], provider)
    assert provider.calls == [("c", 0), ("c", 1), ("c", 2), ("c", 3)]  # hits upload nothing


def test_frames_of_one_draw_never_evict_each_other(cache):
    provider = Provider()
    cache.layers([("c", 0), ("c", 1), ("c", 2)], provider)
    layers = cache.layers([("c", 2), ("c", 5), ("c", 6)], provider)
    assert len(set(layers)) == 3 and ("c", 2) in cache
    with pytest.raises(ValueError, match="cache_bytes"):
        cache.layers([("c", i) for i in range(4)], provider)


def test_wrong_frame_shape_is_refused(cache):
    with pytest.raises(ValueError, match="expected uint8"):
        cache.upload(("c", 0), np.zeros((H, W, 4), np.uint8))


def test_an_evicted_layer_shows_its_new_frame(gl):
    provider = Provider()
    renderer = Renderer(gl, (W, H), (W, H), frame_provider=provider, cache_bytes=2 * W * H * 4)
    try:
        for i in (1, 2, 3, 1):
            renderer.draw([RegionLayer(0, ("c", i))])
            assert_images_close(renderer.read(), frame(i), 0, what=f"frame_{i}")
        assert renderer.frames.uploads == 4  # 1 was evicted by 3 and uploaded again
    finally:
        renderer.release()


def test_missing_frame_without_provider_says_so(gl):
    renderer = Renderer(gl, (W, H), (W, H))
    try:
        with pytest.raises(KeyError, match="frame_provider"):
            renderer.draw([RegionLayer(0, ("c", 0))])
    finally:
        renderer.release()


def test_an_oversized_array_raises_memory_error(gl):
    # 16384 x 16384 x 2048 RGBA8 is 2 TiB: GL flags GL_OUT_OF_MEMORY and raises nothing.
    with pytest.raises(GPUMemoryError, match="out of GPU memory"):
        FrameCache(gl.ctx, (16384, 16384), cache_bytes=1 << 50)
    assert gl.ctx.error == "GL_NO_ERROR"
