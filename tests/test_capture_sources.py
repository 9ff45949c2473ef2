"""Every source path on fixtures: file replay, depthai's real ReplayVideo, spec parsing."""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from capture import (
    BackendNotInstalled,
    ClipError,
    DeviceLost,
    EndOfStream,
    SourceNotFound,
    UnknownBackend,
    open_source,
    parse_spec,
    register_backend,
)
from fake_clock import FakeClock
from helpers import wait_for
from test_capture_support import best_match, close_to, write_clip

TREE = Path(__file__).resolve().parents[1] / "fixtures" / "real" / "tree.avi"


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
    clock = FakeClock()
    with open_source(f"replay:{path}", clock=clock, sleep=clock.sleep) as source:
        start = clock()
        frames = list(source.frames())
    assert len(frames) == 20
    # frame k arrives when it is due, k / 100 s after the open, on the source's own schedule
    assert [f.timestamp - start for f in frames] == pytest.approx([k / 100 for k in range(20)])
    assert clock() - start == pytest.approx(0.20)  # it waited for a 21st slot, then the end


def test_replay_deadline_before_the_next_frame_is_a_timeout(tmp_path):
    path = tmp_path / "slow.avi"
    write_clip(path, frames=3, fps=2.0)
    clock = FakeClock()
    with open_source(f"replay:{path}", clock=clock, sleep=clock.sleep) as source:
        start = clock()
        source.read(timeout=1.0)
        with pytest.raises(TimeoutError):
            source.read(timeout=0.05)
        assert clock() - start == pytest.approx(0.05)  # it gave up at the deadline, not later
        second = source.read(timeout=1.0)
    assert second.index == 1  # the source carries on after a timeout, on its schedule
    assert second.timestamp - start == pytest.approx(0.5)


def test_replay_loops_with_monotonic_indices(clip):
    path, images = clip
    with open_source(f"replay:{path}", pace=False, loop=True) as source:
        frames = [source.read() for _ in range(150)]
    assert [f.index for f in frames] == list(range(150))
    assert close_to(frames[60].image, images[0]) and close_to(frames[149].image, images[29])


def test_replay_loops_a_clip_of_one_frame(tmp_path):
    """OpenCV cannot seek a one-frame clip back to its frame: the camera of a gallery replaying
    one failed with "cannot seek back to the start to loop" at every restart."""
    path = tmp_path / "one.avi"
    images = write_clip(path, frames=1, fps=30.0)
    with open_source(f"replay:{path}", pace=False, loop=True) as source:
        frames = [source.read() for _ in range(5)]
    assert [f.index for f in frames] == list(range(5))
    assert all(close_to(f.image, images[0]) for f in frames)


def test_replay_of_the_real_tree_clip():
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


@pytest.mark.realtime  # depthai's ReplayVideo paces on the wall clock in its own threads
def test_depthai_replay_paced_reads_with_a_deadline(clip):
    pytest.importorskip("depthai")
    path, _ = clip
    with open_source(f"depthai-replay:{path}", loop=True) as source:
        start = time.monotonic()
        frames = [source.read(timeout=2.0) for _ in range(15)]
        elapsed = time.monotonic() - start
    # paced: 15 frames at 30 fps take 0.47 s (as fast as possible, a few ms); a sleep is never
    # shorter than asked, so this bound holds however busy the machine is
    assert elapsed > 0.3
    assert all(b.timestamp > a.timestamp for a, b in zip(frames, frames[1:]))


def test_depthai_replay_properties_are_the_delivered_frames_not_the_file(clip):
    """Asked for another size than the file's, ReplayVideo scales; properties say what came."""
    pytest.importorskip("depthai")
    import cv2
    path, images = clip
    with open_source(f"depthai-replay:{path}", pace=False, width=320, height=200) as source:
        props = source.properties
        frames = list(source.frames(timeout=5.0))
    assert (props.width, props.height, props.fps) == (320, 200, 30.0)
    assert len(frames) >= 58 and all(f.image.shape == (200, 320, 3) for f in frames)
    scaled = [cv2.resize(image, (320, 200)) for image in images]
    assert [best_match(f.image, scaled) for f in frames] == list(range(len(frames)))  # frame 0 kept
    with pytest.raises(UnknownBackend, match="both width and height"):
        open_source(f"depthai-replay:{path}", width=320)


def replay_recording_connections(path, **options):
    """A depthai-replay source recording every (re)connection: (source, times, connections)."""
    from capture.oak_replay import DepthaiReplaySource
    source = DepthaiReplaySource(str(path), **options)
    attempts, connections = [], []
    connect = source._connect

    def recording():
        attempts.append(time.monotonic())
        connection = connect()
        connections.append(connection)
        return connection

    source._connect = recording
    return source, attempts, connections


def lose_device(connection):
    """What depthai does when an OAK goes: the output queue closes under a running pipeline."""
    connection.queue.close()


def read_frames(source, count, timeout=5.0):
    return [source.read(timeout=timeout) for _ in range(count)]


def read_through_one_loss(path, before: int, after: int):
    """(before, after): the frames a depthai-replay of ``path`` (unpaced) delivers before its
    device is lost and after, checked to have rebuilt the pipeline once and numbered every
    frame on without a gap."""
    source, _, connections = replay_recording_connections(path, pace=False)
    with source:
        first = read_frames(source, before)
        lose_device(connections[-1])
        then = read_frames(source, after)
        reconnects = source.feed.reconnects
    assert reconnects == 1 and len(connections) == 2
    assert [f.index for f in first + then] == list(range(before + after))
    return first, then


def test_depthai_replay_reconnects_after_a_lost_queue(clip):
    """The OAK consumer path: a closed queue mid-stream rebuilds the pipeline, nothing skipped."""
    pytest.importorskip("depthai")
    path, images = clip
    before, after = read_through_one_loss(path, 10, 20)
    frames = before + after
    assert all(b.timestamp > a.timestamp for a, b in zip(frames, frames[1:]))
    assert [best_match(f.image, images) for f in before] == list(range(10))
    # the rebuilt pipeline plays the file from its start; at most one frame of the old one is
    # still in the feed (pace=False fetches a frame only after the previous one was taken)
    matches = [best_match(f.image, images) for f in after]
    restart = matches.index(0)
    assert matches[:restart] in ([], [10])
    assert matches[restart:] == list(range(len(matches) - restart))


@pytest.mark.realtime  # the reconnect backoff runs in the feed's thread on the wall clock
def test_depthai_replay_that_never_comes_back_is_a_lost_device_with_backoff(clip, tmp_path):
    """While the pipeline cannot be rebuilt, reads raise DeviceLost saying why (as V4L2 does),
    attempts are spaced by a growing backoff, and frames resume when it can be rebuilt."""
    pytest.importorskip("depthai")
    path, _ = clip
    source, attempts, connections = replay_recording_connections(
        path, loop=True, backoff_initial=0.05, backoff_max=0.4)
    gone = tmp_path / "gone.avi"
    with source:
        before = read_frames(source, 5)
        path.rename(gone)  # the device will not come back
        lose_device(connections[-1])
        # three failed attempts: the backoff's growth shows (0.05, 0.1, 0.2 s...)
        wait_for(lambda: len(attempts) >= 4, seconds=30, every=0.01, what="3 failed attempts")
        with pytest.raises(DeviceLost, match=r"cannot reconnect .*no such file.*reconnecting"):
            source.read(timeout=0.2)
        with pytest.raises(ConnectionResetError):  # the builtin callers catch
            source.read(timeout=0.1)
        failed = list(attempts[1:])
        gone.rename(path)
        after = read_frames(source, 10, timeout=2.0)
        reconnects = source.feed.reconnects
    assert len(connections) == 2 and reconnects == 1
    gaps = [b - a for a, b in zip(failed, failed[1:])]
    # 0.05, 0.1, 0.2, 0.4, 0.4 s...: a sleep is never shorter than asked, so no gap is under
    # the first backoff (a busy machine only makes them longer)
    assert len(failed) >= 3 and min(gaps) >= 0.05 * 0.9, gaps  # backing off, not spinning
    assert all(b >= 0.5 * a for a, b in zip(gaps, gaps[1:])), gaps  # growing...
    assert max(gaps) < 0.4 + 1.0, gaps  # ...up to the maximum, not beyond
    frames = before + after
    assert [f.index for f in frames] == list(range(15))
    assert all(b.timestamp > a.timestamp for a, b in zip(frames, frames[1:]))


class FakeOak:
    """An OAK's output queue on the host: ``size`` BGR888i frames, device timestamps at ``fps``."""

    def __init__(self, size, fps, *, every=0.005):
        import threading

        import depthai as dai
        self.queue = dai.MessageQueue("fake-oak", 2, False)
        self.size, self.fps, self.every = size, fps, every
        self.stopped = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        import datetime

        import depthai as dai
        width, height = self.size
        n = 0
        while not self.stopped.is_set():
            frame = dai.ImgFrame()
            frame.setCvFrame(np.full((height, width, 3), n % 256, np.uint8),
                             dai.ImgFrame.Type.BGR888i)
            frame.setSequenceNum(n)
            frame.setTimestampDevice(datetime.timedelta(seconds=5 + n / self.fps))
            try:
                self.queue.send(frame)
            except dai.MessageQueue.QueueException:
                return  # closed
            n += 1
            time.sleep(self.every)  # the OAK's frame period: the stimulus, not a wait

    def stop(self):
        self.stopped.set()
        self.thread.join(2)
        self.queue.close()


def fake_connection(monkeypatch, fake):
    """Every depthai source connects to ``fake`` (its ``queue`` the pipeline's output queue, its
    ``stop`` the pipeline's), on a device named FAKE."""
    from capture import oak

    class Pipeline:
        def stop(self):
            fake.stop()

        def wait(self):  # the real one joins the host threads: the fake's stop has joined its own
            assert fake.stopped.is_set()
    monkeypatch.setattr(oak.DepthaiSource, "_connect",
                        lambda self: (oak._PipelineConnection(None, Pipeline(), fake.queue),
                                      "FAKE"))


@pytest.mark.parametrize("delivered, expected_fps", [((640, 400), 25.0), ((1280, 720), 30.0)])
def test_oak_properties_come_from_the_first_frames(monkeypatch, delivered, expected_fps):
    """An OAK asked for 1280x720 at 30 fps: properties say what its frames show."""
    pytest.importorskip("depthai")
    fake = FakeOak(delivered, 25.0 if delivered == (640, 400) else 29.97)
    fake_connection(monkeypatch, fake)
    try:
        with open_source("depthai", width=1280, height=720, fps=30.0) as source:
            props = source.properties
            frames = [source.read(timeout=2.0) for _ in range(3)]
    finally:
        fake.stop()
    assert (props.width, props.height, props.fps) == (*delivered, expected_fps)
    assert props.device == "OAK FAKE"
    assert all(f.image.shape == (delivered[1], delivered[0], 3) for f in frames)


def test_measured_fps_keeps_the_requested_rate_unless_it_is_clearly_off():
    import datetime

    from capture.oak import measured_fps

    class Message:
        def __init__(self, seq, t):
            self.seq, self.t = seq, t

        def getSequenceNum(self):
            return self.seq

        def getTimestampDevice(self):
            return datetime.timedelta(seconds=self.t)

    assert measured_fps([Message(0, 1.0)], 30.0) == 30.0  # one frame: nothing to measure
    assert measured_fps([Message(3, 1.0), Message(8, 1 + 5 / 29.5)], 30.0) == 30.0
    assert measured_fps([Message(3, 1.0), Message(9, 1.4)], 30.0) == 15.0  # 2 dropped, counted
    assert measured_fps([Message(3, 1.0), Message(3, 1.0)], 60.0) == 60.0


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


@pytest.mark.realtime  # depthai's device search runs on the wall clock
def test_depthai_without_a_device_fails_fast_and_clearly(monkeypatch):
    """The search is bounded by search_timeout, handed to depthai as DEPTHAI_SEARCH_TIMEOUT
    (ms), never depthai's default 11 s; the message names the bound."""
    pytest.importorskip("depthai")
    import capture.oak
    monkeypatch.setattr(capture.oak, "_USER_SEARCH_TIMEOUT", False)
    monkeypatch.delenv("DEPTHAI_SEARCH_TIMEOUT", raising=False)
    with pytest.raises(SourceNotFound, match=r"OAK device '0000000000000000' within 0.3 s"):
        open_source("depthai:0000000000000000", search_timeout=0.3)
    assert os.environ["DEPTHAI_SEARCH_TIMEOUT"] == "300"
