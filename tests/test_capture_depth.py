"""Depth recorded with the video: lossless, crash-safe (video and depth always end up the same
length), stopped with the video by a full disk, listed and checked by the library, replayed by
``replay:CLIPDIR``; and every clip-without-depth path says so in one line."""
from __future__ import annotations

import builtins
import errno
import json
import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from capture import ClipError, ClipLibrary, DiskFull, Frame, Recorder, depth_frames, open_source
from capture.avi import AviWriter
from capture.depth_frames import NoDepth, depth_count, has_depth, read_depth, require_depth
from capture.partial import PartialClip
from disk_helpers import decoded
from helpers import ROOT, wait_for
from test_capture_support import H, W, close_to, frame_image


def depth_image(i: int) -> np.ndarray:
    """Depth frame ``i``: every 16-bit value can occur (0, the far end 65535, odd values), so
    any lossy step or byte-order slip shows."""
    rng = np.random.default_rng(i)
    depth = rng.integers(0, 65536, (H, W), dtype=np.uint16)
    depth[0, :4] = (0, 1, 65534, 65535)
    return depth


def depth_frame(i: int) -> Frame:
    return Frame(i, 1.0 + i / 30, frame_image(i), depth_image(i))


def record(library: ClipLibrary, count: int, name: str = "deep", **options):
    recorder = Recorder(library, **options)
    recorder.start(name, fps=30.0, size=(W, H), source="test", depth=True)
    for i in range(count):
        recorder.write(depth_frame(i))
    return recorder.finish()


def assert_same_length_and_content(clip, frames: int) -> None:
    """The clip's video and depth both hold exactly frames 0..frames-1, in order."""
    images = decoded(clip.video)
    assert clip.frames == clip.depth_frames == len(images) == depth_count(clip.folder) == frames
    assert all(close_to(image, frame_image(i)) for i, image in enumerate(images))
    assert all(np.array_equal(read_depth(clip.folder, i), depth_image(i)) for i in range(frames))


def test_depth_is_recorded_losslessly_and_listed(tmp_path):
    clip = record(ClipLibrary(tmp_path), 12)
    assert clip.has_depth
    assert_same_length_and_content(clip, 12)
    meta = json.loads((tmp_path / "deep" / "meta.json").read_text())
    assert meta["depth"] == {"units": "mm", "frames": 12}
    assert sorted(os.listdir(tmp_path / "deep" / "depth")) == [f"{i:06d}.png" for i in range(12)]
    assert has_depth(clip.folder) and require_depth(clip.folder) is None


def test_replay_of_a_clip_folder_gives_every_frame_its_depth_bit_exact(tmp_path):
    clip = record(ClipLibrary(tmp_path), 10)
    with open_source(f"replay:{clip.folder}", pace=False) as source:
        assert source.has_depth and source.properties.device == clip.video
        frames = list(source.frames())
    assert [f.index for f in frames] == list(range(10))
    assert all(f.depth.dtype == np.uint16 and np.array_equal(f.depth, depth_image(i))
               for i, f in enumerate(frames))
    assert all(close_to(f.image, frame_image(i)) for i, f in enumerate(frames))


def test_a_looping_replay_starts_the_depth_over_with_the_video(tmp_path):
    clip = record(ClipLibrary(tmp_path), 4)
    with open_source(f"replay:{clip.folder}", pace=False, loop=True) as source:
        frames = [source.read() for _ in range(10)]
    assert all(np.array_equal(f.depth, depth_image(f.index % 4)) for f in frames)


def test_a_clip_recorded_again_from_its_replay_is_the_same_depth(tmp_path):
    """record -> replay -> record: the depth survives a round trip through the library."""
    first = record(ClipLibrary(tmp_path / "a"), 6)
    library = ClipLibrary(tmp_path / "b")
    recorder = Recorder(library)
    with open_source(f"replay:{first.folder}", pace=False) as source:
        recorder.start("again", fps=30.0, size=(W, H), source=source.spec, depth=True)
        for frame in source.frames():
            recorder.write(frame)
    again = recorder.finish()
    assert again.depth_frames == 6
    assert all(np.array_equal(read_depth(again.folder, i), depth_image(i)) for i in range(6))


def test_colour_only_clips_are_as_before(tmp_path):
    library = ClipLibrary(tmp_path)
    recorder = Recorder(library)
    recorder.start("flat", fps=30.0, size=(W, H), source="test")
    for i in range(5):
        recorder.write(depth_frame(i))  # a depth the clip does not record is ignored
    clip = recorder.finish()
    assert not clip.has_depth and clip.depth_frames == 0
    assert sorted(os.listdir(clip.folder)) == ["meta.json", "video.avi"]
    assert "depth" not in json.loads((tmp_path / "flat" / "meta.json").read_text())
    with open_source(f"replay:{clip.folder}", pace=False) as source:
        assert not source.has_depth
        assert all(f.depth is None for f in source.frames())


def test_a_frame_without_depth_is_refused_by_a_depth_recording(tmp_path):
    recorder = Recorder(ClipLibrary(tmp_path))
    recorder.start("deep", fps=30.0, size=(W, H), source="test", depth=True)
    with pytest.raises(ValueError, match="records depth.*this one has no depth"):
        recorder.write(frame_image(0))
    with pytest.raises(ValueError, match=r"this one has depth \(60, 80\) uint16"):
        recorder.write(Frame(0, 0.0, frame_image(0), np.zeros((60, 80), np.uint16)))
    recorder.abort()


def test_no_depth_says_what_to_do(tmp_path, fixture_clips):
    library = ClipLibrary(tmp_path)
    recorder = Recorder(library)
    recorder.start("flat", fps=30.0, size=(W, H), source="test")
    recorder.write(frame_image(0))
    flat = recorder.finish()
    for call in (lambda: require_depth(flat.folder), lambda: read_depth(flat.folder, 0)):
        with pytest.raises(NoDepth, match="has no depth; record it with an OAK camera with "
                                          r"\[camera\] depth = true$"):
            call()
    assert issubclass(NoDepth, ClipError) and not has_depth(fixture_clips["pendulum"])


def test_a_damaged_depth_frame_is_a_clear_error(tmp_path):
    clip = record(ClipLibrary(tmp_path), 3)
    path = depth_frames.frame_path(clip.folder, 1)
    with builtins.open(path, "r+b") as f:
        f.truncate(40)
    with pytest.raises(ClipError, match="000001.png: not a readable PNG"):
        read_depth(clip.folder, 1)
    with pytest.raises(ClipError, match="no depth frame 7; the clip has 3"):
        read_depth(clip.folder, 7)
    import cv2
    cv2.imwrite(path, frame_image(1))  # 8-bit colour in place of depth
    with pytest.raises(ClipError, match="16-bit single-channel PNG in mm"):
        read_depth(clip.folder, 1)


def test_the_library_refuses_a_clip_whose_depth_count_is_off(tmp_path):
    library = ClipLibrary(tmp_path)
    record(library, 5, "short")
    record(library, 5, "extra")
    record(library, 5, "units")
    os.remove(depth_frames.frame_path(tmp_path / "short", 4))
    np.save(tmp_path / "scratch.npy", 0)  # a file, not a folder: never a clip
    import shutil
    shutil.copy(depth_frames.frame_path(tmp_path / "extra", 0),
                depth_frames.frame_path(tmp_path / "extra", 5))
    meta_path = tmp_path / "units" / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta["depth"]["units"] = "m"
    meta_path.write_text(json.dumps(meta))
    clips, problems = library.scan()
    assert clips == []
    messages = sorted(str(p) for p in problems)
    assert "5 depth frames declared, 6 found" in messages[0]
    assert "5 depth frames declared, 4 found" in messages[1]
    assert "declares depth in 'm'" in messages[2]


# -- crashes ---------------------------------------------------------------------------------

def dead_recording(store, synced: int, *, extra_video: int = 0, extra_depth: int = 0) -> str:
    """A recording whose process died after ``synced`` whole frames, with ``extra_video``
    further frames only in the video and ``extra_depth`` only in the depth (a crash between the
    two writes, or a tail lost from one of them); returns its folder."""
    import cv2
    partial = PartialClip(str(store), "dead", width=W, height=H, fps=30.0, source="test",
                          depth=True)
    jpeg = [cv2.imencode(".jpg", frame_image(i))[1].tobytes()
            for i in range(synced + max(extra_video, extra_depth))]
    for i in range(synced):
        partial.append(jpeg[i], 1.0 + i / 30, depth_frames.encode_depth(depth_image(i)))
    for i in range(synced, synced + extra_video):
        partial.video.add(jpeg[i])
    for i in range(synced, synced + extra_depth):
        partial.depth.add(depth_image(i))
    partial.sync()
    partial.release()
    return partial.folder


@pytest.mark.parametrize("extra_video, extra_depth", [(0, 0), (3, 0), (0, 2), (1, 0)])
def test_recovery_trims_the_longer_of_video_and_depth(tmp_path, extra_video, extra_depth):
    dead_recording(tmp_path, 7, extra_video=extra_video, extra_depth=extra_depth)
    library = ClipLibrary(tmp_path)
    [clip] = library.clips()
    assert clip.recovered
    assert_same_length_and_content(clip, 7)
    assert sorted(os.listdir(clip.folder)) == ["depth", "meta.json", "video.avi"]


def test_recovery_drops_a_torn_depth_file_and_the_writers_temporary(tmp_path):
    folder = dead_recording(tmp_path, 6, extra_video=1)
    with builtins.open(depth_frames.frame_path(folder, 5), "r+b") as f:
        f.truncate(100)  # a power cut: the newest file is not whole
    with builtins.open(os.path.join(folder, "depth", "000006.png.tmp"), "wb") as f:
        f.write(b"\x89PNG")
    [clip] = ClipLibrary(tmp_path).clips()
    assert_same_length_and_content(clip, 5)
    assert sorted(os.listdir(os.path.join(clip.folder, "depth")))[-1] == "000004.png"


def test_recovery_without_partial_json_still_knows_the_clip_has_depth(tmp_path):
    folder = dead_recording(tmp_path, 4, extra_depth=1)
    os.remove(os.path.join(folder, "partial.json"))
    [clip] = ClipLibrary(tmp_path).clips()
    assert_same_length_and_content(clip, 4)


def test_a_recording_with_no_whole_depth_frame_is_removed(tmp_path):
    folder = dead_recording(tmp_path, 0, extra_video=3)
    assert not ClipLibrary(tmp_path).clips() and not os.path.exists(folder)


CHILD = textwrap.dedent("""
    import sys, time
    sys.path[:0] = [{root!r}, {tests!r}]
    from capture import ClipLibrary, Recorder
    from test_capture_depth import depth_frame
    from test_capture_support import W, H
    recorder = Recorder(ClipLibrary(sys.argv[1], recover=False), sync_interval=0.0)
    recorder.start("killed", fps=30.0, size=(W, H), source="test", depth=True)
    i = 0
    while True:
        recorder.write(depth_frame(i))
        i += 1
        time.sleep(0.002)  # a pace, so that the kill lands between and inside writes: the stimulus
""")


def synced_frames(store) -> int:
    try:
        with builtins.open(os.path.join(store, ".recording-killed", "timestamps.txt")) as f:
            return f.read().count("\n")
    except FileNotFoundError:
        return 0


@pytest.mark.parametrize("after", [1, 6, 15])
def test_a_recording_killed_with_sigkill_recovers_equal_counts(tmp_path, after):
    """A real recorder process killed at a moment while it writes: whichever of the video and
    the depth got further, the recovered clip has the same number of each, all correct."""
    script = CHILD.format(root=str(ROOT), tests=str(ROOT / "tests"))
    child = subprocess.Popen([sys.executable, "-c", script, str(tmp_path)])
    try:
        def synced() -> bool:
            assert child.poll() is None, "the recorder process died by itself"
            return synced_frames(tmp_path) >= after
        wait_for(synced, seconds=60, every=0.005, what=f"{after} synced frames")
        child.send_signal(signal.SIGKILL)
    finally:
        child.kill()
        child.wait()
    [clip] = ClipLibrary(tmp_path).clips()
    assert clip.recovered and clip.frames >= after
    assert_same_length_and_content(clip, clip.frames)


# -- a full disk -----------------------------------------------------------------------------

def test_a_full_disk_stops_video_and_depth_together(tmp_path, disk):
    library = ClipLibrary(tmp_path)
    recorder = Recorder(library, open_file=disk.open, sync_interval=0.0)
    recorder.start("filled", fps=30.0, size=(W, H), source="test", depth=True)
    with pytest.raises(DiskFull, match="recording stopped") as caught:
        for i in range(1000):
            if i == 9:
                disk.full = True
            recorder.write(depth_frame(i))  # blocks while the writer's queue is full
    assert caught.value.errno == errno.ENOSPC and not recorder.recording
    disk.full = False
    [clip] = ClipLibrary(tmp_path).clips()  # finished now, or already by the recorder
    assert clip.recovered and 1 <= clip.frames <= 9
    assert_same_length_and_content(clip, clip.frames)


def test_a_disk_that_fills_on_a_depth_file_stops_the_video_too(tmp_path, monkeypatch):
    """The depth PNG is what does not fit: the video frame already written is cut again."""
    real_add = AviWriter.add
    frames_in_video = []

    def add(self, jpeg):
        frames_in_video.append(1)
        return real_add(self, jpeg)
    monkeypatch.setattr(AviWriter, "add", add)

    def open_file(path, mode="r", *args, **kwargs):
        if path.endswith(".png.tmp") and len(frames_in_video) > 5:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), path)
        return builtins.open(path, mode, *args, **kwargs)
    library = ClipLibrary(tmp_path)
    recorder = Recorder(library, open_file=open_file, sync_interval=0.0)
    recorder.start("filled", fps=30.0, size=(W, H), source="test", depth=True)
    with pytest.raises(DiskFull, match="recovered interrupted recording"):
        for i in range(100):
            recorder.write(depth_frame(i))  # blocks while the writer's queue is full
    [clip] = library.clips()
    assert_same_length_and_content(clip, 5)
    assert not any(name.endswith(".tmp") for name in os.listdir(os.path.join(clip.folder, "depth")))


# -- the camera setting ----------------------------------------------------------------------

def test_depth_on_a_v4l2_camera_is_one_line_in_the_config():
    from installation.runtime.config import ConfigError, parse_config
    with pytest.raises(ConfigError) as caught:
        parse_config("[camera]\nsource = 'v4l2:0'\ndepth = true\n", "g.toml")
    assert caught.value.problems == [
        "g.toml: camera.depth: a V4L2 camera measures no depth; set source to depthai (an OAK "
        "camera) or depth = false"]
    assert parse_config("[camera]\nsource = 'depthai'\ndepth = true\n", "g.toml").camera.depth
    assert not parse_config("", "g.toml").camera.depth
