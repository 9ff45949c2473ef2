"""Depth through depthai without a device: ``depthai-replay:CLIPDIR`` pairs each ReplayVideo
frame with its recorded depth through a host Sync node, the OAK consumer takes Sync groups and
rebuilds a lost pipeline, the camera part records what a depth source delivers, and the depth
fixture is a real library clip with a known truth."""
from __future__ import annotations

import datetime
import threading
import time

import numpy as np
import pytest

from capture import ClipError, ClipLibrary, Recorder, SourceNotFound, open_source
from capture.depth_frames import frame_path, read_depth
from test_capture_depth import depth_image, record
from test_capture_sources import (
    best_match,
    fake_connection,
    read_frames,
    read_through_one_loss,
)
from test_capture_support import H, W, frame_image

dai = pytest.importorskip("depthai")


@pytest.fixture
def deep_clip(tmp_path):
    return record(ClipLibrary(tmp_path / "store"), 30)


def test_depthai_replay_pairs_every_frame_with_its_own_depth(deep_clip):
    images = [frame_image(i) for i in range(30)]
    with open_source(f"depthai-replay:{deep_clip.folder}", pace=False) as source:
        assert source.has_depth
        props = source.properties
        frames = list(source.frames(timeout=5.0))
    assert (props.width, props.height, props.fps) == (W, H, 30.0)
    # a non-looping ReplayVideo loses its last queued frames at the end (see capture.oak_replay):
    # at most the replay's queue and the frame the depth feeder holds, one more on a busy machine
    assert len(frames) >= 26
    shown = [best_match(f.image, images) for f in frames]
    assert shown == list(range(len(frames)))
    assert all(np.array_equal(f.depth, depth_image(i)) for i, f in zip(shown, frames))


def test_depthai_replay_of_a_colour_only_clip_folder_has_no_depth(tmp_path):
    recorder = Recorder(ClipLibrary(tmp_path))
    recorder.start("flat", fps=30.0, size=(W, H), source="test")
    for i in range(8):
        recorder.write(frame_image(i))
    clip = recorder.finish()
    with open_source(f"depthai-replay:{clip.folder}", pace=False) as source:
        assert not source.has_depth
        frames = list(source.frames(timeout=5.0))
    assert frames and all(f.depth is None for f in frames)


def test_depthai_replay_rebuilds_a_lost_pipeline_with_depth_from_the_start(deep_clip):
    images = [frame_image(i) for i in range(30)]
    before, after = read_through_one_loss(deep_clip.folder, 8, 12)
    frames = before + after
    matches = [best_match(f.image, images) for f in frames]
    assert matches[:8] == list(range(8)) and 0 in matches[8:]  # played again from its start
    assert all(np.array_equal(f.depth, depth_image(m)) for m, f in zip(matches, frames))


def test_depthai_replay_stops_on_a_damaged_depth_frame_saying_which(deep_clip):
    with open(frame_path(deep_clip.folder, 5), "r+b") as f:
        f.truncate(50)
    with open_source(f"depthai-replay:{deep_clip.folder}", pace=False) as source:
        with pytest.raises(ClipError, match="000005.png: not a readable PNG"):
            list(source.frames(timeout=5.0))


def test_depthai_replay_refuses_to_scale_depth_and_names_a_folder_that_is_no_clip(deep_clip,
                                                                               tmp_path):
    with pytest.raises(ClipError, match="has depth, which is never scaled"):
        open_source(f"depthai-replay:{deep_clip.folder}", width=80, height=60)
    (tmp_path / "empty").mkdir()
    for scheme in ("replay", "depthai-replay"):
        with pytest.raises(ClipError, match="is a folder but not a whole clip"):
            open_source(f"{scheme}:{tmp_path / 'empty'}")
        with pytest.raises(SourceNotFound, match="no such file or folder"):
            open_source(f"{scheme}:{tmp_path / 'missing'}")


class FakeDepthOak:
    """What an OAK with depth sends the host: Sync groups of a BGR888i colour frame and a RAW16
    depth frame, device timestamps at 30 fps, the depth's values telling the frames apart."""

    def __init__(self, depth_size=(W, H)):
        from capture.oak import COLOUR, DEPTH
        self.queue = dai.MessageQueue("fake-oak-depth", 2, False)
        self.stopped = threading.Event()
        self.names, self.depth_size = (COLOUR, DEPTH), depth_size
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        n = 0
        while not self.stopped.is_set():
            colour, depth = dai.ImgFrame(), dai.ImgFrame()
            colour.setCvFrame(frame_image(n % 256), dai.ImgFrame.Type.BGR888i)
            depth.setFrame(np.full(self.depth_size[::-1], 1000 + n, np.uint16))
            depth.setType(dai.ImgFrame.Type.RAW16)
            depth.setWidth(self.depth_size[0])
            depth.setHeight(self.depth_size[1])
            group = dai.MessageGroup()
            group[self.names[0]], group[self.names[1]] = colour, depth
            group.setSequenceNum(n)
            group.setTimestampDevice(datetime.timedelta(seconds=2 + n / 30))
            try:
                self.queue.send(group)
            except dai.MessageQueue.QueueException:
                return
            n += 1
            time.sleep(0.005)  # the device's frame period: the stimulus, not a wait

    def stop(self):
        self.stopped.set()
        self.thread.join(2)
        self.queue.close()


def test_the_oak_consumer_takes_colour_and_depth_paired(monkeypatch):
    fake = FakeDepthOak()
    fake_connection(monkeypatch, fake)
    try:
        with open_source("depthai", width=W, height=H, fps=30.0, depth=True) as source:
            frames = [source.read(timeout=2.0) for _ in range(5)]
    finally:
        fake.stop()
    for frame in frames:  # each picture came with the depth sent beside it
        n = int(frame.depth[0, 0]) - 1000
        assert frame.depth.shape == (H, W) and np.all(frame.depth == 1000 + n)
        assert best_match(frame.image, [frame_image(i) for i in range(256)]) == n % 256


def test_an_oak_depth_of_another_size_than_the_colour_is_refused_at_open(monkeypatch):
    fake = FakeDepthOak(depth_size=(W // 2, H // 2))
    fake_connection(monkeypatch, fake)
    try:
        with pytest.raises(SourceNotFound, match="depth arrives at 80x60, the colour at 160x120"):
            open_source("depthai", width=W, height=H, fps=30.0, depth=True)
    finally:
        fake.stop()


def test_the_camera_part_records_the_depth_its_source_delivers(deep_clip, tmp_path):
    from installation.runtime.parts.camera import CameraPart
    library = ClipLibrary(tmp_path / "library")
    recorded = []
    part = CameraPart(f"replay:{deep_clip.folder}", library, width=W, height=H, fps=30.0,
                      record_seconds=0.5, motion_threshold=0.01, depth=True,
                      on_clip=lambda live: None, on_recorded=recorded.append,
                      make_live=lambda fps, size: None, source_options={"pace": False})
    part.setup()
    try:
        part.request_recording()
        for _ in range(16):
            assert part.step()
    finally:
        part.teardown()
    [clip] = recorded
    assert clip.has_depth and clip.depth_frames == clip.frames == 15
    assert all(np.array_equal(read_depth(clip.folder, i), depth_image(i)) for i in range(15))


def test_the_depth_fixture_is_a_library_clip_with_its_truth(tmp_path):
    import cv2

    from depth_clip import SUBJECT_MM, WALL_MM, generate_depth_clip
    folder = generate_depth_clip(tmp_path, frames=12)
    [clip] = ClipLibrary(tmp_path).clips()
    assert clip.name == "portrait" and clip.depth_frames == clip.frames == 12
    again = generate_depth_clip(tmp_path / "again", frames=12)
    for i in range(12):
        depth = read_depth(folder, i)
        assert np.array_equal(depth, read_depth(again, i))  # deterministic
        truth = cv2.imread(str(folder / "truth" / f"{i:06d}.png"), cv2.IMREAD_UNCHANGED)
        subject = truth == 255
        assert truth.dtype == np.uint8 and set(np.unique(truth)) == {0, 255}
        assert 0.1 < subject.mean() < 0.6
        measured = depth > 0
        assert abs(np.median(depth[subject & measured]) - SUBJECT_MM) < 150
        assert abs(np.median(depth[~subject & measured]) - WALL_MM) < 400
        edge = cv2.dilate(subject.astype(np.uint8), np.ones((5, 5))) != cv2.erode(
            subject.astype(np.uint8), np.ones((5, 5)))
        assert (depth[edge] == 0).mean() > 0.5  # stereo-like holes along the edges...
        assert 0 < (depth[~edge] == 0).mean() < 0.1  # ...and a few elsewhere
    with pytest.raises(FileExistsError, match="exists; remove it"):
        generate_depth_clip(tmp_path, frames=2)


@pytest.mark.parametrize("platform", ["RVC2", "RVC4"])
def test_oak_depth_is_aligned_to_the_colour_camera_the_platforms_way(platform):
    """No device here, so the pipeline is a recorder of the calls: RVC2 aligns inside
    StereoDepth, RVC4 through an ImageAlign node fed the colour output; both at colour size."""
    from unittest import mock

    from capture.oak import aligned_depth
    nodes = {}

    def create(kind):
        node = nodes.setdefault(kind, mock.MagicMock(name=kind.__name__))
        node.build.return_value = node
        return node
    pipeline = mock.MagicMock()
    pipeline.create.side_effect = create
    colour = mock.MagicMock(name="colour")
    depth = aligned_depth(getattr(dai.Platform, platform), pipeline, colour,
                          dai.CameraBoardSocket.CAM_A, (1280, 720, 30.0))
    stereo = nodes[dai.node.StereoDepth]
    stereo.setLeftRightCheck.assert_called_once_with(True)
    if platform == "RVC2":
        stereo.setDepthAlign.assert_called_once_with(dai.CameraBoardSocket.CAM_A)
        stereo.setOutputSize.assert_called_once_with(1280, 720)
        assert depth is stereo.depth and dai.node.ImageAlign not in nodes
    else:
        align = nodes[dai.node.ImageAlign]
        stereo.depth.link.assert_called_once_with(align.input)
        colour.link.assert_called_once_with(align.inputAlignTo)
        align.setOutputSize.assert_called_once_with(1280, 720)
        assert depth is align.outputAligned and not stereo.setDepthAlign.called


def test_a_looping_depthai_replay_starts_the_depth_over_with_the_video(tmp_path):
    clip = record(ClipLibrary(tmp_path), 5)
    images = [frame_image(i) for i in range(5)]
    with open_source(f"depthai-replay:{clip.folder}", pace=False, loop=True) as source:
        frames = read_frames(source, 13)
    shown = [best_match(f.image, images) for f in frames]
    assert shown == [i % 5 for i in range(13)]
    assert all(np.array_equal(f.depth, depth_image(m)) for m, f in zip(shown, frames))
