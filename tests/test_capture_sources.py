"""Every source path on fixtures: file replay, depthai's real ReplayVideo, spec parsing."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from capture import (BackendNotInstalled, ClipError, EndOfStream, SourceNotFound,
                     SourceStalled, UnknownBackend, open_source, parse_spec, register_backend)
from test_capture_support import best_match, close_to, write_clip

TREE = Path(__file__).resolve().parents[2] / "shared" / "clips" / "tree.avi"


@pytest.fixture
def clip(tmp_path):
    path = tmp_path / "clip.avi"
    return path, write_clip(path, frames=60, fps=30.0)


def test_replay_delivers_every_frame_in_order(clip):
    path, images = clip
    with open_source(f"replay:{path}", pace=False) as source:
        props = source.properties
        frames = list(source.frames())
    assert (props.width, props.height, props.fps) == (160, 120, 30.0)
    assert [f.index for f in frames] == list(range(60))
    assert all(b.timestamp > a.timestamp for a, b in zip(frames, frames[1:]))
    assert all(close_to(f.image, images[i]) for i, f in enumerate(frames))


def test_replay_is_paced_at_the_clip_rate(tmp_path):
    path = tmp_path / "fast.avi"
    write_clip(path, frames=20, fps=100.0)
    with open_source(f"replay:{path}") as source:
        start = time.monotonic()
        count = sum(1 for _ in source.frames())
        elapsed = time.monotonic() - start
    assert count == 20
    assert 0.17 <= elapsed < 0.6  # 20 frames at 100 fps


def test_replay_deadline_before_the_next_frame_is_a_timeout(tmp_path):
    path = tmp_path / "slow.avi"
    write_clip(path, frames=3, fps=2.0)
    with open_source(f"replay:{path}") as source:
        source.read(timeout=1.0)
        with pytest.raises(TimeoutError):
            source.read(timeout=0.05)
        assert source.read(timeout=1.0).index == 1  # the source carries on after a timeout


def test_replay_loops_with_monotonic_indices(clip):
    path, images = clip
    with open_source(f"replay:{path}", pace=False, loop=True) as source:
        frames = [source.read() for _ in range(150)]
    assert [f.index for f in frames] == list(range(150))
    assert close_to(frames[60].image, images[0]) and close_to(frames[149].image, images[29])


def test_replay_of_the_shared_tree_clip():
    if not TREE.exists():
        pytest.skip("../shared/clips/tree.avi is absent (the shared sample data is not mounted)")
    with open_source(f"replay:{TREE}", pace=False) as source:
        assert sum(1 for _ in source.frames()) == 68


def test_depthai_replay_runs_the_real_replayvideo_node(clip):
    pytest.importorskip("depthai")
    path, images = clip
    with open_source(f"depthai-replay:{path}", pace=False) as source:
        props = source.properties
        frames = list(source.frames(timeout=5.0))
        with pytest.raises(EndOfStream):
            source.read(timeout=0.5)
    assert (props.width, props.height, props.pixel_format) == (160, 120, "BGR888i")
    # A closing ReplayVideo drops what is still queued (at most the queue's 2 frames).
    assert len(frames) >= 58
    assert [f.index for f in frames] == list(range(len(frames)))
    assert all(f.image.dtype == np.uint8 and f.image.shape == (120, 160, 3) for f in frames)
    assert [best_match(f.image, images) for f in frames] == list(range(len(frames)))
    assert all(close_to(f.image, images[i]) for i, f in enumerate(frames))


def test_depthai_replay_paced_reads_with_a_deadline(clip):
    pytest.importorskip("depthai")
    path, _ = clip
    with open_source(f"depthai-replay:{path}", loop=True) as source:
        start = time.monotonic()
        frames = [source.read(timeout=2.0) for _ in range(15)]
        elapsed = time.monotonic() - start
    assert 0.3 < elapsed < 2.0  # about 15 frames at 30 fps, not as fast as possible
    assert all(b.timestamp > a.timestamp for a, b in zip(frames, frames[1:]))


@pytest.mark.parametrize("spec, expected", [
    ("v4l2:/dev/video0", ("v4l2", "/dev/video0")), ("v4l2:0", ("v4l2", "0")),
    ("v4l2:HD Webcam", ("v4l2", "HD Webcam")), ("depthai", ("depthai", "")),
    ("depthai:1844301011", ("depthai", "1844301011")),
    ("depthai-replay:/a/b.avi", ("depthai-replay", "/a/b.avi")),
    ("replay:c:d.avi", ("replay", "c:d.avi")),
])
def test_spec_parsing(spec, expected):
    assert parse_spec(spec) == expected


def test_spec_errors_say_what_is_wrong(tmp_path):
    with pytest.raises(UnknownBackend, match="replay:PATH"):
        open_source("clip.avi")
    with pytest.raises(UnknownBackend, match="needs a path"):
        open_source("replay:")
    with pytest.raises(UnknownBackend, match="width"):
        open_source(f"replay:{tmp_path / 'x.avi'}", width=3)
    with pytest.raises(FileNotFoundError, match="no such file"):
        open_source(f"replay:{tmp_path / 'missing.avi'}")
    (tmp_path / "junk.avi").write_bytes(b"not a video")
    with pytest.raises(ClipError):
        open_source(f"replay:{tmp_path / 'junk.avi'}")
    with pytest.raises(SourceNotFound, match="does not exist"):
        open_source("v4l2:/dev/video-nonexistent")


def test_backend_not_installed_differs_from_unknown():
    register_backend("test-missing", "capture.no_such_backend:X",
                     requires=("capture",), install="nothing")
    with pytest.raises(BackendNotInstalled, match="pip install nothing"):
        open_source("test-missing:x")
    with pytest.raises(ImportError):
        open_source("test-missing:x")


def test_depthai_without_a_device_fails_fast_and_clearly():
    pytest.importorskip("depthai")
    start = time.monotonic()
    with pytest.raises(SourceNotFound, match="OAK"):
        open_source("depthai:0000000000000000", search_timeout=0.3)
    assert time.monotonic() - start < 5.0  # never depthai's default 11 s search
