"""Loop mode in a show with regions (installation/runtime/parts/loop_layers.py): the loop takes
over from each region's own frame with a fade, as it does from a whole-picture texture, each
region drawing its own picture of the loop for those frames, then every region the one loop;
released, no region is left showing the loop.

The clip is the three-disc fixture; two regions whose tracks show different frames."""
from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
import pytest

import flow_clip
import periodic_clip
from installation.runtime.frames import FileFrames
from installation.runtime.parts.loop_layers import HANDOVER, ShowLoop
from render.frame_cache import FrameCache

SHOWN = {1: 5, 2: 30}  # region: the frame its track shows


@pytest.fixture(scope="module")
def clip_path(tmp_path_factory):
    clip = periodic_clip.three_motions(frames=80)
    path = str(tmp_path_factory.mktemp("loop_regions") / "discs.mkv")
    flow_clip.write_clip(clip, path, 25)
    return path


def cached(frames: FrameCache, key) -> np.ndarray:
    """The picture under ``key`` in the frame cache, BGR."""
    (layer,) = frames.layers([key], lambda *_: pytest.fail(f"{key} is not cached"))
    w, h = frames.size
    data = np.frombuffer(frames.texture.read(), np.uint8).reshape(-1, h, w, 4)
    return data[layer, ..., 2::-1].astype(int)


def test_each_region_fades_from_its_own_frame(gl, clip_path):
    store = FileFrames(clip_path, (128, 96))
    decoded = {k: store.get(k).astype(int) for k in SHOWN.values()}
    show = SimpleNamespace(clip_id="discs", tracks=[SimpleNamespace(region=r) for r in SHOWN],
                           background_still=None, shown=list(SHOWN.values()), flowing={})
    renderer = SimpleNamespace(ctx=gl.ctx, frames=FrameCache(gl.ctx, store.size, 60 << 16))
    loop = ShowLoop(show, store, serial=1)
    try:
        deadline = time.monotonic() + 240  # a solve and its upload; only a hang runs out
        while loop.t == 0:
            assert not loop.failed and time.monotonic() < deadline
            loop.tick(renderer, 1.0)
            loop.solve.join(timeout=0.01)   # wakes as soon as the solve ends
        keys = {r: show.flowing[r] for r in SHOWN}
        assert len(set(keys.values())) == 2 and loop.key not in keys.values()
        for region, frame in SHOWN.items():  # the first picture is the region's own frame
            assert np.abs(cached(renderer.frames, keys[region]) - decoded[frame]).max() <= 1
        while loop.t < HANDOVER // 2:
            loop.tick(renderer, 1.0)
        weight = 1 - (loop.t - 1) / HANDOVER
        loop.playback.draw(loop.t - 1, loop.dynamism)
        alone = loop.playback.read().astype(int)   # the loop with nothing laid over it
        for region, frame in SHOWN.items():
            picture = cached(renderer.frames, keys[region])
            assert np.abs(picture - (weight * decoded[frame] + (1 - weight) * alone)).max() <= 1
        assert np.abs(decoded[5] - alone).mean() > 1  # the two differ: the mix is measured
        while loop.t <= HANDOVER:
            loop.tick(renderer, 1.0)
        assert all(show.flowing[r] == loop.key for r in SHOWN)  # one loop for every region
    finally:
        loop.release()
        store.close()
        renderer.frames.release()
    assert show.flowing == {}
