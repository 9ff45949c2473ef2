"""An accelerated soak: 200,000 frames drawn at 4,000 frames/s while the replayed camera runs
flat out through the whole pipeline (motion detection, recordings, retention, live and library
analysis), with memory growth under 50 MB."""
from __future__ import annotations

import os

from capture import ClipLibrary
from installation.runtime.gallery import Gallery
from runtime_helpers import gallery_config

FRAMES = int(os.environ.get("SOAK_FRAMES", "200000"))
WARMUP = FRAMES // 8


def rss_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS")


def test_memory_stays_flat_over_200k_frames(tmp_path, fixture_clips):
    cfg = gallery_config(
        tmp_path, f"replay:{fixture_clips['pendulum']}",
        recording='seconds = 2\ntrigger = "motion"\ncooldown_seconds = 0',
        display='output = "headless"\nsize = [160, 120]\nfps = 4000.0',
        library=f'store = "{tmp_path / "library"}"\nmax_clips = 3',
        attract="clip_seconds = 0.5\ncrossfade_seconds = 0.1\nidle_seconds = 0.2",
        supervision="heartbeat_seconds = 30\nrestart_backoff_max = 1")
    marks = {}

    def on_frame(g):
        if g.frames_drawn == WARMUP:
            marks["warm"] = rss_mb()
            marks["clips_at_warmup"] = g.camera.clips_recorded
        if g.frames_drawn >= FRAMES:
            marks["end"] = rss_mb()
            g.stop_requested.set()

    gallery = Gallery(cfg, pace=True, camera_pace=False, on_frame=on_frame)
    assert gallery.run() == 0
    assert gallery.frames_drawn == FRAMES
    growth = marks["end"] - marks["warm"]
    print(f"RSS after {WARMUP} frames {marks['warm']:.0f} MB, after {FRAMES} "
          f"{marks['end']:.0f} MB: growth {growth:.1f} MB; "
          f"{gallery.camera.clips_recorded} clips recorded, {gallery.frames_drawn} drawn")
    assert growth < 50, f"memory grew by {growth:.0f} MB"
    assert gallery.camera.clips_recorded > marks["clips_at_warmup"]  # the pipeline kept working
    assert len(ClipLibrary(str(tmp_path / "library")).clips()) <= 3  # retention held
