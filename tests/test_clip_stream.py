"""The streamed analysis (issue 26): memory set by the method, not by frames x pixels; the same
features and thumbnails as from the held clip; what would not fit refused up front."""
from __future__ import annotations

import tracemalloc

import cv2
import numpy as np
import pytest

from capture import ClipError, load_clip
from capture.clip_file import open_clip
from helpers import real_clip, run_cli
from installation import clip_stream
from installation.clip_stream import stream_clip
from installation.errors import UserError
from installation.texture import features as features_module
from installation.texture.features import frame_features, shrink_float
from installation.texture.visibility import thumbnails


def write_clip(path, n: int, w: int, h: int) -> None:
    """Two discs on periodic paths over a fixed texture (MJPG: quick to write and read)."""
    rng = np.random.default_rng(0)
    tex = cv2.resize(rng.integers(40, 200, (h // 8, w // 8, 3), dtype=np.uint8), (w, h))
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (w, h))
    for t in range(n):
        img = tex.copy()
        for k, period in enumerate((17, 29)):
            a = 2 * np.pi * t / period
            cv2.circle(img, (int(w * (0.3 + 0.4 * k + 0.1 * np.sin(a))),
                             int(h * (0.5 + 0.3 * np.cos(a)))), h // 10, (200, 60 * k, 90), -1)
        out.write(img)
    out.release()


def test_streamed_analysis_memory_is_set_by_the_features_not_the_pixels(tmp_path):
    """140 frames of 960x720: the clip is 290 MB of pixels; the stream holds the features and
    thumbnails (N x 64x48x3 float32 each, 10 MB) and a window of frames. Holding the clip, as
    load_clip does, traces the whole clip (the bound below fails for it)."""
    path = tmp_path / "clip.avi"
    n, w, h = 140, 960, 720
    write_clip(path, n, w, h)
    pixels = n * w * h * 3
    features = n * 64 * 48 * 3 * 4
    bound = 2 * features + clip_stream.WINDOW_BYTES + 4 * w * h * 3 + features_module.STRIP_BYTES
    assert bound < pixels / 3
    tracemalloc.start()
    try:
        clip = stream_clip(str(path), 64, thumbs=True)
        _, streamed = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        held = load_clip(str(path))
        _, holding = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(clip) == n and clip.features.shape == (n, 64 * 48 * 3)
    assert streamed < bound, f"peak {streamed / 2**20:.0f} MiB, bound {bound / 2**20:.0f} MiB"
    assert holding > pixels  # the measure sees held frames: the bound above is not vacuous
    # and what the stream made is what the held clip gives
    np.testing.assert_array_equal(clip.features, frame_features(held.frames, 64))
    np.testing.assert_array_equal(clip.thumbs, thumbnails(held.frames))


@pytest.mark.parametrize("size", [(1920, 1080), (1081, 721), (640, 480)])
def test_strips_give_the_whole_frame_resize_bit_for_bit(monkeypatch, size):
    monkeypatch.setattr(features_module, "STRIP_BYTES", 50_000)  # many strips
    w, h = size
    frame = np.random.default_rng(3).integers(0, 256, (h, w, 3), dtype=np.uint8)
    for target in [(64, 48), (64, 36), (17, 13)]:
        whole = cv2.resize(frame.astype(np.float32), target,
                           interpolation=cv2.INTER_AREA) * np.float32(1 / 255)
        np.testing.assert_array_equal(shrink_float(frame, target), whole)


def test_real_clips_stream_to_the_held_clips_features():
    for name in ("tree.avi", "box.mp4"):
        held = load_clip(str(real_clip(name)))
        clip = stream_clip(str(real_clip(name)), 64, thumbs=True, small_width=160)
        np.testing.assert_array_equal(clip.features, frame_features(held.frames, 64))
        np.testing.assert_array_equal(clip.thumbs, thumbnails(held.frames))
        assert clip.small.shape[0] == len(held.frames) and clip.small.shape[2] <= 160 * 1.5


def test_a_truncated_clip_streams_the_frames_that_decode():
    clip = stream_clip(str(real_clip("tree_truncated.avi")), 64)
    assert len(clip) == 68 and clip.truncated and "promises 444" in clip.describe_truncation()


def test_what_would_not_fit_is_refused_before_decoding(tmp_path, monkeypatch):
    path = tmp_path / "clip.avi"
    write_clip(path, 30, 320, 240)
    monkeypatch.setattr(clip_stream, "available_memory", lambda: 100 << 20)
    with pytest.raises(UserError, match=r"analysing 30 frames of 320x240 needs about 0\.\d GiB"):
        stream_clip(str(path), 64, progress=lambda *_: pytest.fail("a frame was decoded"))


def test_a_side_over_8192_is_refused_when_opened(tmp_path):
    path = tmp_path / "wide.avi"
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (8200, 16))
    out.write(np.zeros((16, 8200, 3), np.uint8))
    out.release()
    with pytest.raises(ClipError, match="8200x16 pixels; a side may be at most 8192"):
        open_clip(str(path))
    res = run_cli("analyze", str(path))
    assert res.returncode == 2 and "8192" in res.stderr and "Traceback" not in res.stderr


def test_a_reader_left_early_stops_its_decoder(tmp_path):
    path = tmp_path / "clip.avi"
    write_clip(path, 40, 320, 240)
    with open_clip(str(path)) as reader:
        for k, _ in enumerate(reader.frames()):
            if k == 2:
                break
    assert reader._thread is None  # joined by close(), not left blocked on a full window


def test_the_catalog_streams_a_clip_to_the_analysis_and_velocities_it_held():
    """Without regions a library clip is prepared from its small frames as they are decoded
    (none kept): the same graph, and the same velocities, as from the held small frames."""
    from installation.runtime.parts import prepare
    from installation.texture.analysis import TextureParams
    from installation.texture.velocity import VelocityMaker, frame_velocities
    path = str(real_clip("tree.avi"))
    settings = prepare.TextureSettings(TextureParams())
    streamed = prepare.prepare_clip(path, "tree", (160, 120), settings)
    small, fps, native = prepare.decode_small(path)
    held, _, _, _ = prepare.analyze_small(small, settings, native, fps)
    for name in ("src", "dst", "prob"):
        np.testing.assert_array_equal(getattr(streamed.analysis.graph, name),
                                      getattr(held.graph, name))
    make = VelocityMaker(small.shape[2], small.shape[1], capacity=1)  # grown as frames come
    for frame in small:
        make.add(frame)
    np.testing.assert_array_equal(make.result(), frame_velocities(small))
    assert np.abs(make.result()).max() > 0  # the leaves move: not a trivially equal zero
    streamed.store.close()
