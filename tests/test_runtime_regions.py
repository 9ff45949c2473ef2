"""Live clips get regions: with ``texture.regions = "auto"`` a visitor's live clip plays region
by region (each region has its own incremental analyzer; how soon after the recording starts is
benchmarks/regions.py's figure, since it depends on the machine). And a
clip change crossfades region shows whole: both keep playing region by region through the fade."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import render
from installation.runtime.gallery import Gallery
from installation.runtime.remote.osc import OscLink
from installation.runtime.show import Show, Track
from installation.texture.player import LoopPlayer, Stepper
from render_helpers import assert_images_close, smooth_noise
from runtime_helpers import HANG, gallery_config, some_parts, until


@pytest.mark.realtime  # a recording by the running gallery, on the wall clock
def test_a_live_clip_plays_region_by_region(tmp_path, fixture_clips):
    cfg = gallery_config(
        tmp_path, f"replay:{fixture_clips['two_pendulums']}",
        recording='seconds = 120\ntrigger = "motion"\nmotion_threshold = 0.005\n'
                  'cooldown_seconds = 600',
        texture='regions = "auto"')
    seen = []

    def on_frame(g):
        show = g.show
        if show is not None and show.clip_id.startswith("live-") and show.region_ids:
            seen.append((show.region_ids, show.masks is not None))

    # regions are found after 2 s of recording, then three analyzers (the clip, two regions)
    # and their steering tables share two cores with the camera and the display: the recording
    # goes on (up to the config's maximum) until the live clip plays with regions
    gallery = Gallery(cfg, seconds=HANG, on_frame=until(lambda g: seen, on_frame))
    assert gallery.run() == 0
    assert seen, "the live clip never played with regions"
    ids, masked = seen[0]
    assert ids == [1, 2] and masked


@pytest.mark.realtime  # a recording by the running gallery, on the wall clock
def test_a_region_file_in_the_config_shapes_the_live_clip(tmp_path, fixture_clips):
    """texture.regions = FILE: the masks, drawn at the camera's size, are the ones played
    (scaled to the render size), on the clip recorded by the gallery."""
    import json
    regions = tmp_path / "regions.json"
    regions.write_text(json.dumps({"regions": [
        {"polygon": [[0, 0], [79, 0], [79, 119], [0, 119]]},
        {"polygon": [[80, 0], [159, 0], [159, 119], [80, 119]]}]}))
    cfg = gallery_config(
        tmp_path, f"replay:{fixture_clips['two_pendulums']}",
        recording='seconds = 8\ntrigger = "motion"\nmotion_threshold = 0.005\n'
                  'cooldown_seconds = 600',
        texture=f'regions = "{regions}"')
    masks = []

    def on_frame(g):
        show = g.show
        if show is not None and show.region_ids == [1, 2] and not masks:
            masks.extend(show.masks)

    # the live or the finished clip: the masks are the point here, not how soon they play
    gallery = Gallery(cfg, seconds=HANG, on_frame=until(lambda g: masks, on_frame))
    assert gallery.run() == 0
    assert len(masks) == 3, "the regions of the file never played"  # background + 2
    h, w = masks[1].shape
    left, right = masks[1] > 0.5, masks[2] > 0.5
    assert left[:, : w // 2 - 1].all() and not left[:, w // 2 + 1:].any()
    assert right[:, w // 2 + 1:].all() and not right[:, : w // 2 - 1].any()


# --- a clip change fades region shows in and out whole ------------------------------------
W, H, CLIP_FRAMES = 64, 48, 40


class ArrayStore:
    def __init__(self, frames):
        self.frames = frames

    def get(self, index):
        return self.frames[index]

    def close(self):
        pass


def clip_frames(seed: int) -> list[np.ndarray]:
    return [smooth_noise(H, W, seed=seed + i, blur=1.5) for i in range(CLIP_FRAMES)]


def box(x0, y0, x1, y1) -> np.ndarray:
    mask = np.zeros((H, W), np.float32)
    mask[y0:y1, x0:x1] = 1.0
    return mask


def track(region: int, start: int) -> Track:
    player = LoopPlayer(list(range(start, CLIP_FRAMES)))
    return Track(region, Stepper(player, 0, CLIP_FRAMES), analysis=None)


def make_show(clip_id: str, mask: np.ndarray | None) -> Show:
    """A region show (a still background, frame 0, and one region playing on) or, without a
    mask, one full-picture track."""
    if mask is None:
        return Show(clip_id, (W, H), [track(0, 1)])
    return Show(clip_id, (W, H), [track(1, 1)], masks=[np.ones((H, W), np.float32), mask],
                background_still=0)


def composite(frames, show: Show) -> np.ndarray:
    """The show's picture for the frames it just chose, in numpy (masks are hard)."""
    out = frames[show.shown[0]].astype(np.float32)
    for mask, index in zip((show.masks or [])[1:], show.shown[1:]):
        out = out * (1 - mask[..., None]) + frames[index] * mask[..., None]
    return out


def fading_gallery(tmp_path, gl, old_mask, new_mask, fade_frames: int = 5):
    cfg = gallery_config(tmp_path, "replay:unused.mp4", texture="feather = 0")
    gallery = Gallery(cfg)
    gallery.parts = some_parts(
        size=(W, H), fps=fade_frames / cfg.attract.crossfade_seconds,
        renderer=render.Renderer(gl, (W, H), (W, H), frame_provider=gallery.stores.frame),
        osc=OscLink(cfg.osc, gallery.board, zones=1))  # cfg.osc is off: it sends nothing
    frames = {"old": clip_frames(0), "new": clip_frames(100)}
    old, new = make_show("old", old_mask), make_show("new", new_mask)
    gallery._play(SimpleNamespace(store=ArrayStore(frames["old"])), old, 0.0)
    for _ in range(3):
        gallery.parts.renderer.draw(gallery._layers())
    gallery._play(SimpleNamespace(store=ArrayStore(frames["new"])), new, 1.0)
    return gallery, frames, old, new


def test_a_clip_change_between_region_shows_keeps_both_playing(tmp_path, gl):
    old_mask, new_mask = box(4, 4, 36, 40), box(24, 8, 60, 44)
    gallery, frames, old, new = fading_gallery(tmp_path, gl, old_mask, new_mask)
    renderer = gallery.parts.renderer
    shots = []
    try:
        for t in range(8):
            if t == 2:  # the gallery closed and reopened: _tick resets the regions
                renderer.set_regions([np.ones((H, W), np.float32)])
            layers = gallery._layers()
            renderer.draw(layers)
            image = renderer.read()
            shots.append(image)
            if t < 5:  # the fade: old show, then the new one laid over it at opacity w
                w = (t + 1) / 6
                assert [layer.opacity for layer in layers] == [1.0, 1.0, w, w]
                expected = composite(frames["old"], old) * (1 - w) + frames["new"][0] * w
                m = new_mask[..., None] * w
                expected = expected * (1 - m) + frames["new"][new.shown[1]] * m
            else:  # the new show alone, on its own regions
                assert renderer.regions == 2 and len(layers) == 2
                expected = composite(frames["new"], new)
            assert_images_close(image, np.rint(expected).astype(np.uint8), 2, what=f"frame{t}")
        assert gallery.fade is None
    finally:
        renderer.release()
    # inside both regions the picture moves on every frame of the fade: nothing freezes
    area = (old_mask > 0) | (new_mask > 0)
    for before, after in zip(shots, shots[1:6]):
        moved = np.abs(after.astype(int) - before.astype(int))[area].mean()
        assert moved > 5, moved


def test_a_clip_change_without_regions_is_a_plain_crossfade(tmp_path, gl):
    gallery, frames, old, new = fading_gallery(tmp_path, gl, None, None, fade_frames=3)
    try:
        for t in range(5):
            layers = gallery._layers()
            gallery.parts.renderer.draw(layers)
            w = (t + 1) / 4 if t < 3 else 1.0
            expected = frames["old"][old.shown[0]] * (1 - w) + frames["new"][new.shown[0]] * w
            if t >= 3:
                assert len(layers) == 1 and gallery.parts.renderer.regions == 1
            assert_images_close(gallery.parts.renderer.read(), np.rint(expected).astype(np.uint8),
                                2, what=f"frame{t}")
    finally:
        gallery.parts.renderer.release()
