"""Nothing recorded is lost: a disk that fills while a recording is written or finished, and
side files torn or garbled by a power cut, keep every frame that reached the disk."""
from __future__ import annotations

import builtins
import errno
import json
import os

import pytest

import capture.avi
import capture.durable
import capture.partial
from capture import ClipError, ClipLibrary, DiskFull, Recorder
from disk_helpers import decoded
from helpers import ROOT, wait_for
from installation.cli import main
from test_capture_support import H, W, close_to, frame_image


def synced_lines(folder) -> int:
    path = os.path.join(folder, "timestamps.txt")
    with builtins.open(path) as f:
        return f.read().count("\n")


def record_synced(recorder: Recorder, count: int) -> None:
    """Write ``count`` frames and wait until the writer thread has synced them all."""
    for i in range(count):
        recorder.write(frame_image(i))
    wait_for(lambda: synced_lines(recorder._partial.folder) >= count, seconds=30, every=0.01,
             what="the writer to sync the frames")


def assert_whole_clip(clip, frames: int) -> None:
    images = decoded(clip.video)
    assert clip.frames == len(images) == frames
    assert all(close_to(img, frame_image(i)) for i, img in enumerate(images))


def test_a_disk_that_fills_while_recording_keeps_the_synced_frames_for_later(tmp_path, disk):
    library = ClipLibrary(tmp_path)
    recorder = Recorder(library, open_file=disk.open, sync_interval=0.0)
    recorder.start("filled", fps=30.0, size=(W, H), source="test")
    record_synced(recorder, 12)
    disk.full = True  # from now on not even the index of the recovery fits
    with pytest.raises(DiskFull, match="kept partial recording") as caught:
        for i in range(12, 1000):
            recorder.write(frame_image(i))  # blocks while the writer's queue is full
    assert caught.value.errno == errno.ENOSPC and not recorder.recording
    assert library.clips() == []
    assert os.listdir(tmp_path) == [".recording-filled"]  # left for later, not deleted

    disk.full = False  # space is back: the next opening of the library finishes it
    reopened = ClipLibrary(tmp_path)
    assert "recovered interrupted recording" in reopened.recovery_notes[0]
    [clip] = reopened.clips()
    assert clip.name == "filled" and clip.recovered
    assert_whole_clip(clip, 12)
    assert os.listdir(tmp_path) == ["filled"]


@pytest.mark.parametrize("fails_at", ["index", "meta.json"])
def test_a_disk_full_while_finishing_keeps_the_whole_recording(tmp_path, disk, monkeypatch,
                                                                fails_at):
    library = ClipLibrary(tmp_path)
    recorder = Recorder(library, open_file=disk.open, sync_interval=0.0)
    recorder.start("late", fps=30.0, size=(W, H), source="test")
    record_synced(recorder, 9)
    if fails_at == "index":
        disk.full = True
    else:  # the video's index fits; meta.json does not
        real = capture.partial._finalize

        def finalize(*args, **kwargs):
            disk.full = True
            return real(*args, **kwargs)
        monkeypatch.setattr(capture.partial, "_finalize", finalize)
    with pytest.raises(DiskFull, match="kept partial recording"):
        recorder.finish()
    assert library.clips() == [] and os.listdir(tmp_path) == [".recording-late"]
    folder = tmp_path / ".recording-late"
    assert not [name for name in os.listdir(folder) if name.endswith(".tmp")]  # no torn JSON

    monkeypatch.undo()  # space is back
    [clip] = ClipLibrary(tmp_path).clips()
    assert clip.name == "late"
    assert_whole_clip(clip, 9)


def dead_recording(tmp_path, frames: int):
    """A recording of ``frames`` synced frames whose process died (its lock released)."""
    library = ClipLibrary(tmp_path)
    recorder = Recorder(library, sync_interval=0.0)
    recorder.start("cut", fps=30.0, size=(W, H), source="camera")
    record_synced(recorder, frames)
    recorder._stop_writer()
    recorder._partial.release()
    return tmp_path / ".recording-cut"


def test_a_garbled_tail_of_the_timestamps_keeps_the_good_part(tmp_path):
    folder = dead_recording(tmp_path, 20)
    with builtins.open(folder / "timestamps.txt", "ab") as f:  # what a power cut leaves
        f.write(b"\x00\x00\x00\x00\n12.3\xff\xfe garbage\n\x00\x00\n1e9999\n12.")
    [clip] = ClipLibrary(tmp_path).clips()
    assert clip.recovered and clip.source == "camera"
    assert_whole_clip(clip, 20)


def test_a_garbled_line_between_good_ones_is_interpolated(tmp_path):
    folder = dead_recording(tmp_path, 20)
    path = folder / "timestamps.txt"
    lines = path.read_bytes().split(b"\n")
    good = [float(line) for line in lines[:-1]]
    lines[7] = b"3.14\x00\x00\x00torn"
    path.write_bytes(b"\n".join(lines))
    [clip] = ClipLibrary(tmp_path).clips()
    assert_whole_clip(clip, 20)
    expected = [t - good[0] for t in good]
    assert clip.timestamps[7] == pytest.approx((expected[6] + expected[8]) / 2, abs=1e-6)
    assert [round(t, 6) for i, t in enumerate(clip.timestamps) if i != 7] == \
        [round(t, 6) for i, t in enumerate(expected) if i != 7]


@pytest.mark.parametrize("damage", ["garbled", "missing"])
def test_a_lost_timestamps_file_keeps_every_frame_at_the_clip_rate(tmp_path, damage):
    """The video is synced before its timestamps: a timestamps file that is all garbage (or
    gone) still leaves whole frames, which are kept and stamped on at the clip's fps."""
    folder = dead_recording(tmp_path, 12)
    path = folder / "timestamps.txt"
    if damage == "garbled":
        path.write_bytes(b"\x00" * 64 + b"\n\xff\xfe\n")
    else:
        path.unlink()
    [clip] = ClipLibrary(tmp_path).clips()
    assert clip.recovered
    assert_whole_clip(clip, 12)
    assert clip.timestamps == pytest.approx([k / 30.0 for k in range(12)], abs=1e-6)


def test_a_garbled_plan_file_is_rebuilt_from_the_video_header(tmp_path):
    folder = dead_recording(tmp_path, 15)
    (folder / "partial.json").write_bytes(b'{"name": "cut", "wid\x00\x00\x00')
    [clip] = ClipLibrary(tmp_path).clips()
    assert (clip.name, clip.width, clip.height, clip.fps) == ("cut", W, H, 30.0)
    assert clip.source == "unknown" and clip.recovered
    assert_whole_clip(clip, 15)
    json.loads((tmp_path / "cut" / "meta.json").read_text())  # a whole meta.json


def test_a_hidden_name_is_refused_before_anything_is_written(tmp_path, capsys):
    library = ClipLibrary(tmp_path)
    for name in ("a/b", ".."):
        with pytest.raises(ClipError, match="not a clip name"):
            Recorder(library).start(name, fps=30.0, size=(W, H), source="test")
    clip = ROOT / "fixtures" / "clips" / "pendulum.avi"
    code = main(["record", "--source", f"replay:{clip}", "--frames", "5", "--store",
                 str(tmp_path), "--name", ".hidden"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and "'.hidden' is not a clip name" in err[-1]
    assert [line for line in err if "error" in line] == err[-1:]
    assert os.listdir(tmp_path) == []
