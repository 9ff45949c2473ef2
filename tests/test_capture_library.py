"""The recorder and the clip library: frames in equal frames out, crashes, full disks, damage."""
from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from capture import ClipError, ClipLibrary, DiskFull, Frame, Recorder, load_clip
from helpers import next_millisecond, wait_for
from test_capture_support import H, W, close_to, frame_image

ROOT = Path(__file__).resolve().parents[1]


def record(library, count, name="clip", **options):
    recorder = Recorder(library, **options).start(name, fps=30.0, size=(W, H), source="test")
    for i in range(count):
        recorder.write(Frame(i, 10.0 + i / 30, frame_image(i)))
    return recorder.finish()


def decoded(path):
    cap = cv2.VideoCapture(str(path))
    images = []
    while True:
        ok, image = cap.read()
        if not ok:
            return images
        images.append(image)


def test_frames_in_equal_frames_out(tmp_path):
    library = ClipLibrary(tmp_path)
    clip = record(library, 60)
    images = decoded(clip.video)
    assert len(images) == clip.frames == 60
    assert all(close_to(img, frame_image(i)) for i, img in enumerate(images))  # order, content
    assert clip.timestamps[0] == 0.0 and clip.timestamps[-1] == pytest.approx(59 / 30)
    assert (clip.width, clip.height, clip.fps, clip.source) == (W, H, 30.0, "test")
    assert load_clip(clip.video).frames.shape == (60, H, W, 3)
    meta = json.loads((Path(clip.folder) / "meta.json").read_text())
    assert {"source", "width", "height", "fps", "frames", "timestamps", "created"} <= set(meta)
    assert sorted(os.listdir(clip.folder)) == ["meta.json", "video.avi"]


def test_write_returns_each_frames_clip_index_and_keeps_its_timestamp(tmp_path):
    """The camera part hands each frame to the live analysis under the index write() returns:
    the clip's (0, 1, ...), not the source's, and the clip keeps the source's timestamps."""
    library = ClipLibrary(tmp_path)
    recorder = Recorder(library).start("c", fps=30.0, size=(W, H), source="test")
    seen = [recorder.write(Frame(100 + i, 0.5 * i, frame_image(i))) for i in range(20)]
    clip = recorder.finish()
    assert seen == list(range(20)) and clip.frames == 20
    assert clip.timestamps == pytest.approx([0.5 * i for i in range(20)])  # from the first


def test_unfinished_recording_is_never_listed_and_names_do_not_clash(tmp_path):
    library = ClipLibrary(tmp_path)
    recorder = Recorder(library).start("same", fps=30.0, size=(W, H), source="test")
    recorder.write(frame_image(0))
    assert library.clips() == []
    assert ClipLibrary(tmp_path).clips() == []  # a live recording is not "recovered"
    recorder.finish()
    record(library, 3, name="same")
    assert sorted(c.name for c in library.clips()) == ["same", "same-2"]


def test_abort_leaves_nothing(tmp_path):
    library = ClipLibrary(tmp_path)
    with pytest.raises(RuntimeError):
        with Recorder(library).start("x", fps=30.0, size=(W, H), source="t") as recorder:
            recorder.write(frame_image(0))
            raise RuntimeError("boom")
    assert os.listdir(tmp_path) == []


def test_wrong_frame_size_is_refused(tmp_path):
    recorder = Recorder(ClipLibrary(tmp_path)).start("x", fps=30.0, size=(W, H), source="t")
    with pytest.raises(ValueError, match="does not fit"):
        recorder.write(np.zeros((10, 10, 3), np.uint8))
    recorder.abort()


RECORD_FOREVER = """
import sys, time
from capture import ClipLibrary, Recorder
from test_capture_support import W, H, frame_image
recorder = Recorder(ClipLibrary(sys.argv[1]), sync_interval=0.2).start(
    "killed", fps=30.0, size=(W, H), source="test")
i = 0
while True:
    recorder.write(frame_image(i))
    i += 1
    if i == 45:
        print("recording", flush=True)
    time.sleep(1 / 60)  # a camera's pace, so that the kill lands while it writes: the stimulus
"""


def test_killed_recording_is_recovered_as_a_shorter_whole_clip(tmp_path):
    store = tmp_path / "store"
    env = dict(os.environ, PYTHONPATH=f"{ROOT}{os.pathsep}{ROOT / 'tests'}")
    process = subprocess.Popen([sys.executable, "-c", RECORD_FOREVER, str(store)], env=env,
                               stdout=subprocess.PIPE, text=True)
    try:
        assert process.stdout.readline().strip() == "recording"
        timestamps = store / ".recording-killed" / "timestamps.txt"
        wait_for(lambda: len(timestamps.read_text().splitlines()) >= 45, seconds=30,
                 every=0.02, what="45 synced frames")  # then kill it, still writing
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    written = len((store / ".recording-killed" / "timestamps.txt").read_text().splitlines())
    library = ClipLibrary(store)
    clips = library.clips()
    assert [c.name for c in clips] == ["killed"] and clips[0].recovered
    assert library.recovery_notes and "recovered" in library.recovery_notes[0]
    images = decoded(clips[0].video)
    # every whole frame is kept: those with a timestamp line, and any the video holds beyond
    # them (it is synced first), stamped on at the clip's rate
    assert len(images) == clips[0].frames >= written >= 45
    assert all(close_to(img, frame_image(i)) for i, img in enumerate(images))
    assert [e for e in os.listdir(store) if e.startswith(".")] == []


@pytest.mark.parametrize("dies_in", ["_finalize", "_publish"])
def test_a_death_while_finishing_keeps_the_whole_clip(tmp_path, monkeypatch, dies_in):
    """Killed after the video is closed: before meta.json is written, or before the rename."""
    import capture.partial as partial

    real = getattr(partial, dies_in)

    def power_cut(folder, *args, **kwargs):
        if dies_in == "_publish":
            raise SystemExit("power cut")
        real(folder, *args, **kwargs)  # meta.json written, then the lights go out
        raise SystemExit("power cut")

    monkeypatch.setattr(partial, dies_in, power_cut)
    with pytest.raises(SystemExit):
        record(ClipLibrary(tmp_path), 6, name="late")
    monkeypatch.undo()
    library = ClipLibrary(tmp_path)
    clips = library.clips()
    assert [c.name for c in clips] == ["late"] and clips[0].frames == 6
    assert "published finished recording" in library.recovery_notes[0]
    assert all(close_to(img, frame_image(i)) for i, img in enumerate(decoded(clips[0].video)))
    assert [e for e in os.listdir(tmp_path) if e.startswith(".")] == []


def test_partial_without_any_complete_frame_is_removed(tmp_path):
    library = ClipLibrary(tmp_path)
    recorder = Recorder(library).start("empty", fps=30.0, size=(W, H), source="t")
    recorder._stop_writer()
    recorder._partial.release()  # as if the process died before its first sync
    library = ClipLibrary(tmp_path)
    assert library.clips() == [] and os.listdir(tmp_path) == []
    assert "removed" in library.recovery_notes[0]


class FillingDisk:
    """open() for the recorder's video file: raises ENOSPC once ``capacity`` bytes are written."""

    def __init__(self, capacity):
        self.capacity = capacity

    def __call__(self, path, mode):
        disk = self
        real = open(path, mode)

        class File:
            def __getattr__(self, name):
                return getattr(real, name)

            def write(self, data):
                if real.tell() + len(data) > disk.capacity:
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), path)
                return real.write(data)
        return File()


def test_full_disk_stops_cleanly_and_keeps_the_library_valid(tmp_path):
    library = ClipLibrary(tmp_path)
    record(library, 5, name="earlier")
    recorder = Recorder(library, open_file=FillingDisk(60_000), sync_interval=0.0)
    recorder.start("full", fps=30.0, size=(W, H), source="test")
    with pytest.raises(DiskFull, match="disk full") as caught:
        for i in range(1000):
            recorder.write(frame_image(i))  # blocks while the writer's queue is full
    assert isinstance(caught.value, OSError) and caught.value.errno == errno.ENOSPC
    assert not recorder.recording
    clips = {c.name: c for c in ClipLibrary(tmp_path).clips()}
    assert clips["earlier"].frames == 5
    if "full" in clips:  # what reached the disk was kept as a whole clip
        assert len(decoded(clips["full"].video)) == clips["full"].frames
        assert "recovered" in str(caught.value)
    assert [e for e in os.listdir(tmp_path) if e.startswith(".")] == []


def test_low_free_space_stops_before_the_disk_is_full(tmp_path):
    library = ClipLibrary(tmp_path)
    recorder = Recorder(library, sync_interval=0.0, free_bytes=lambda path: 1 << 20)
    recorder.start("low", fps=30.0, size=(W, H), source="test")
    with pytest.raises(DiskFull, match="reserve"):
        for i in range(200):
            recorder.write(frame_image(i))  # blocks while the writer's queue is full
    clip = ClipLibrary(tmp_path).get("low")
    assert clip.frames >= 1 and len(decoded(clip.video)) == clip.frames


def test_damaged_clips_are_reported_and_skipped(tmp_path):
    library = ClipLibrary(tmp_path)
    record(library, 3, name="good")
    (tmp_path / "no-meta").mkdir()
    (tmp_path / "bad-json").mkdir()
    (tmp_path / "bad-json" / "meta.json").write_text("{not json")
    bad_video = Path(record(library, 3, name="bad-video").folder)
    (bad_video / "video.avi").write_bytes(b"garbage")
    inconsistent = Path(record(library, 3, name="inconsistent").folder)
    meta = json.loads((inconsistent / "meta.json").read_text())
    meta["frames"] = 7
    (inconsistent / "meta.json").write_text(json.dumps(meta))
    clips, problems = library.scan()
    assert [c.name for c in clips] == ["good"]
    assert len(problems) == 4 and all(isinstance(p, ClipError) for p in problems)
    assert any("not an AVI" in str(p) for p in problems)
    with pytest.raises(ClipError):
        library.get("no-meta")


@pytest.mark.parametrize("fps", [float("nan"), float("inf")])
def test_a_frame_rate_that_is_no_number_is_inconsistent(tmp_path, fps):
    """Python's JSON reader takes NaN and Infinity: such a clip was listed, lasting nan s."""
    library = ClipLibrary(tmp_path)
    folder = Path(record(library, 3, name="odd").folder)
    meta = json.loads((folder / "meta.json").read_text())
    meta["fps"] = fps
    (folder / "meta.json").write_text(json.dumps(meta))
    clips, problems = library.scan()
    assert clips == [] and len(problems) == 1, (clips, problems)
    assert f"meta.json is inconsistent (3 frames, 3 timestamps, fps {fps})" in str(problems[0])


def test_truncated_or_garbled_videos_are_reported_and_skipped(tmp_path):
    """A cheap structural check (sizes and the index) finds damage without decoding anything."""
    library = ClipLibrary(tmp_path)
    record(library, 10, name="good")
    halved = Path(record(library, 10, name="halved").folder) / "video.avi"
    whole = halved.read_bytes()
    halved.write_bytes(whole[:len(whole) // 2])
    garbled = Path(record(library, 10, name="garbled-index").folder) / "video.avi"
    data = bytearray(garbled.read_bytes())
    index_middle = len(data) - 16 * 10 // 2  # idx1 is the last chunk: 16 bytes per frame
    data[index_middle:index_middle + 8] = b"\x5a" * 8
    garbled.write_bytes(bytes(data))
    short = Path(record(library, 10, name="fewer-frames").folder)
    meta = json.loads((short / "meta.json").read_text())
    meta["frames"], meta["timestamps"] = 9, meta["timestamps"][:9]
    (short / "meta.json").write_text(json.dumps(meta))
    clips, problems = library.scan()
    assert [c.name for c in clips] == ["good"]
    messages = sorted(str(p) for p in problems)
    assert len(messages) == 3
    assert "fewer-frames: video.avi has an index of 10 frames, not the 9" in messages[0]
    assert "garbled-index: video.avi has a garbled index (entry 5 of 10)" in messages[1]
    assert f"halved: video.avi is truncated ({len(whole) // 2} of {len(whole)} bytes)" \
        in messages[2]
    assert all("remove the clip or restore it" in m for m in messages)
    with pytest.raises(ClipError, match="truncated"):
        library.get("halved")


def test_recovered_and_recorded_clips_pass_the_structure_check(tmp_path):
    library = ClipLibrary(tmp_path)
    for count in (1, 2, 31):
        record(library, count, name=f"n{count}")
    recorder = Recorder(library, sync_interval=0.0).start("cut", fps=30.0, size=(W, H),
                                                          source="t")
    for i in range(12):
        recorder.write(frame_image(i))
    recorder._stop_writer()  # the writer takes every queued frame before it stops
    recorder._partial.sync()
    with open(Path(recorder._partial.folder) / "video.avi", "ab") as f:
        f.write(b"00dc\x00\x10\x00\x00\xff\xd8 half a frame")  # the tail a crash cuts off
    recorder._partial.release()
    library = ClipLibrary(tmp_path)
    clips, problems = library.scan()
    assert problems == []
    assert sorted(c.name for c in clips) == ["cut", "n1", "n2", "n31"]
    cut = library.get("cut")
    assert cut.recovered and 1 <= cut.frames <= 12 and len(decoded(cut.video)) == cut.frames


def test_retention_removes_oldest_first(tmp_path):
    library = ClipLibrary(tmp_path)
    for name in ("a", "b", "c", "d"):
        record(library, 4, name=name)
        next_millisecond()  # distinct creation times
    assert library.enforce_retention(max_clips=3) == ["a"]
    size = library.get("d").size_bytes
    assert library.enforce_retention(max_bytes=int(size * 2.5), keep=("b",)) == ["c"]
    assert [c.name for c in library.clips()] == ["b", "d"]
    library.remove("b")
    assert [c.name for c in library.clips()] == ["d"]
    assert library.video_path("d").endswith("d/video.avi")
    with pytest.raises(ClipError):
        library.remove("../etc")
