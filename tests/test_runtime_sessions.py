"""How a visit starts and how attract mode moves on: the controller's record button, the crossfade
between library clips, SIGTERM in the middle of a recording (the demo: test_cli_demo.py)."""
from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from capture import ClipLibrary, Recorder, load_clip
from helpers import ROOT, next_millisecond, start_cli, wait_for
from installation.runtime.gallery import Gallery
from runtime_helpers import HANG, Played, gallery_config, until

BUTTONS = ROOT / "fixtures" / "controllers" / "ds4_buttons_trigger.jsonl"  # Triangle at 3.0 s


def seed(store, clips) -> list[str]:
    lib = ClipLibrary(str(store))
    names = []
    for name, path in clips:
        frames = load_clip(str(path)).frames
        rec = Recorder(lib).start(name, fps=30.0, size=(frames.shape[2], frames.shape[1]),
                                  source="test")
        for f in frames:
            rec.write(f)
        names.append(rec.finish().name)
        next_millisecond()  # distinct creation times: a stable library order
    return names


@pytest.mark.realtime  # the press is at 3.0 s of the replay, on the wall clock
def test_the_record_button_starts_a_visitor_session(tmp_path, fixture_clips):
    cfg = gallery_config(tmp_path, f"replay:{fixture_clips['back_and_forth']}",
                         recording='seconds = 2\ntrigger = "button"\ncooldown_seconds = 600',
                         controller=f'device = "replay:{BUTTONS}"')
    # the press at 3.0 s, its 2 s recording, then the visitor's clip on screen once playable
    gallery = Gallery(cfg, seconds=HANG, on_frame=until(
        lambda g: g.board.snapshot()["counters"]["visitor_sessions"]))
    assert gallery.run() == 0
    assert gallery.parts.camera.clips_recorded == 1  # that press, and nothing else
    status = gallery.board.snapshot()
    assert status["counters"]["visitor_sessions"] == 1
    assert len(ClipLibrary(str(tmp_path / "library")).clips()) == 1


@pytest.mark.realtime  # the library clips are prepared in a thread while the display runs
def test_attract_mode_crossfades_from_clip_to_clip(tmp_path, fixture_clips):
    names = seed(tmp_path / "library", [("swing", fixture_clips["pendulum"]),
                                        ("slide", fixture_clips["back_and_forth"])])
    cfg = gallery_config(tmp_path, f"replay:{fixture_clips['pendulum']}",
                         recording='seconds = 2\ntrigger = "button"',
                         display='output = "headless"\nsize = [160, 120]',
                         attract="clip_seconds = 1.5\ncrossfade_seconds = 0.5\nidle_seconds = 1")
    played, fading = Played(), []

    def on_frame(g):
        played(g)
        fading.append(g.fade is not None)

    gallery = Gallery(cfg, seconds=12.0, on_frame=on_frame)  # margin for a loaded machine
    assert gallery.run() == 0
    rows = [(t, clip, fade) for (t, clip, _), fade in zip(played.rows, fading) if clip]
    shown = [clip for _, clip, _ in rows]
    changes = [i for i in range(1, len(shown)) if shown[i] != shown[i - 1]]
    when = [round(rows[i][0], 1) for i in changes]
    fading = [fade for _, _, fade in rows]
    assert set(shown) == set(names), (set(shown), when)  # both library clips came on
    assert len(changes) >= 2, when  # and the rotation went on
    fade_frames = 15  # crossfade_seconds at the 30 fps display rate, counted in frames drawn
    for i in changes:  # every change is a crossfade of 0.5 s, not a cut
        run = next((k for k, f in enumerate(fading[i:]) if not f), len(fading) - i)
        assert fade_frames - 2 <= run <= fade_frames + 1 or i + run == len(fading), (i, run)


@pytest.mark.realtime  # a real process, signalled while it records
def test_sigterm_keeps_the_clip_being_recorded_and_exits_cleanly(tmp_path, fixture_clips):
    store = tmp_path / "library"
    config = tmp_path / "gallery.toml"
    config.write_text(f"""
[camera]
source = "replay:{fixture_clips['back_and_forth']}"
[library]
store = "{store}"
[recording]
seconds = 30
trigger = "motion"
motion_threshold = 0.005
[display]
output = "headless"
size = [160, 120]
[controller]
device = "none"
[status]
listen = "127.0.0.1:0"
[logging]
path = "{tmp_path / 'log.jsonl'}"
""")
    proc = start_cli("run", "--config", str(config))
    log = tmp_path / "log.jsonl"

    def recorded(frames: int) -> bool:  # synced to the recording's timestamps, once a second
        return any(len(t.read_text().splitlines()) >= frames
                   for t in store.glob(".recording-*/timestamps.txt"))
    wait_for(lambda: log.exists() and "frames from" in log.read_text(), seconds=60, every=0.2,
             what="a recording to start")
    wait_for(lambda: recorded(30), seconds=60, every=0.1, what="30 recorded frames")
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    clips = ClipLibrary(str(store), recover=False).clips()
    assert len(clips) == 1 and not clips[0].recovered  # finished, not rescued
    assert 30 <= clips[0].frames < 30 * 30  # what was recorded until the signal, whole
    frames = load_clip(clips[0].video).frames
    assert len(frames) == clips[0].frames and np.ptp(frames) > 0
    assert [e for e in os.listdir(store) if e.startswith(".")] == []
