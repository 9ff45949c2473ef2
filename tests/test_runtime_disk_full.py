"""A full disk in the running installation: the camera part stops recording instead of crashing
and restarting into one-second clips, the status page says "disk full", and recording resumes,
with what the full disk left recovered, once space returns."""
from __future__ import annotations

import logging
import os
import shutil
from collections import namedtuple

import pytest

from capture import ClipLibrary, Recorder
from fake_clock import FakeClock
from installation.runtime.assemble import texture_settings
from installation.runtime.gallery import Gallery
from installation.runtime.parts.camera import SPACE_CHECK_SECONDS, CameraPart
from installation.runtime.parts.live_clip import LiveClip
from runtime_helpers import gallery_config

FPS = 30.0


def test_a_full_disk_stops_recording_until_space_returns(tmp_path, fixture_clips, disk, caplog):
    spec = f"replay:{fixture_clips['pendulum']}"
    settings = texture_settings(gallery_config(tmp_path, spec))
    library = ClipLibrary(tmp_path / "library")
    free = [1 << 40]
    recorder = Recorder(library, open_file=disk.open, sync_interval=0.0,
                        free_bytes=lambda path: free[0])
    clock, started, recorded = FakeClock(0.0), [], []
    part = CameraPart(spec, library, width=160, height=120, fps=FPS, record_seconds=2.0,
                      motion_threshold=0.01, on_clip=started.append, on_recorded=recorded.append,
                      make_live=lambda fps, size: LiveClip(fps, size, size, settings),
                      source_options={"loop": True, "pace": False}, recorder=recorder,
                      clock=clock)

    def run(frames: int, request: bool = False) -> None:
        for _ in range(frames):
            if request:  # motion asks for a recording on every frame
                part.request_recording()
            assert part.step()
            clock.now += 1 / FPS

    part.setup()
    try:
        part.request_recording()
        run(20)
        disk.full, free[0] = True, 0  # the disk fills in the middle of the recording
        with caplog.at_level(logging.ERROR):
            run(40, request=True)  # a crash here ("not recording") made the part restart
        assert part.disk_full and not part.recording and len(started) == 1
        assert started[0].failed and "disk full" in started[0].failed
        assert [r.getMessage() for r in caplog.records].count(
            started[0].failed + "; no recording until space is freed") == 1
        assert recorded == [] and library.clips() == []
        assert sorted(os.listdir(library.root)) == [".recording-" + recorder._final_name]

        run(int(SPACE_CHECK_SECONDS * FPS) * 3, request=True)  # still full: nothing starts
        assert part.disk_full and len(started) == 1

        disk.full, free[0] = False, 1 << 40  # space is back
        run(int(SPACE_CHECK_SECONDS * FPS) + 1)
        assert not part.disk_full
        [kept] = library.clips()  # the interrupted recording, finished now
        assert kept.recovered and kept.frames >= 1

        part.request_recording()
        run(int(2.0 * FPS) + 1)
        assert len(started) == 2 and [r.frames for r in recorded] == [int(2.0 * FPS)]
        assert len(library.clips()) == 2
    finally:
        part.teardown()
        for live in started:
            live.close_analyzers()


Usage = namedtuple("Usage", "total used free")


@pytest.mark.realtime  # a whole gallery run on the wall clock
def test_the_status_page_says_disk_full_and_nothing_thrashes(tmp_path, fixture_clips,
                                                             monkeypatch):
    store = str(tmp_path / "library")
    real_usage = shutil.disk_usage

    def usage(path):  # the store's disk is full; every other disk is as it is
        if os.path.abspath(path).startswith(store):
            return Usage(1 << 30, 1 << 30, 0)
        return real_usage(path)
    monkeypatch.setattr(shutil, "disk_usage", usage)
    cfg = gallery_config(tmp_path, f"replay:{fixture_clips['back_and_forth']}",
                         recording=('seconds = 1\ntrigger = "motion"\nmotion_threshold = 0.005\n'
                                    'cooldown_seconds = 0'))
    gallery = Gallery(cfg, seconds=5.0)
    assert gallery.run() == 0
    status = gallery.board.snapshot()
    assert status["devices"]["store"]["state"] == "disk full"
    assert status["parts"]["capture"] == {**status["parts"]["capture"], "state": "running",
                                          "restarts": 0}
    assert gallery.parts.camera.frames_read > 0 and gallery.parts.camera.clips_recorded == 0
    assert any("disk full" in e["message"] for e in status["recent_errors"])
    assert os.listdir(store) == []  # no recording was even begun
    assert 'installation_device_up{device="store"} 0' in gallery.board.metrics()
