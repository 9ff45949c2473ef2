"""An accelerated soak: 200,000 frames drawn at 4,000 frames/s while the replayed camera runs
flat out through the whole pipeline (motion detection, recordings, retention, live and library
analysis), with memory growth under 50 MB and the library bounded all along.

Growth is measured after a warm-up of 25,000 frames (GL caches, the first clips prepared, the
allocator's arenas), as the median RSS of the last quarter of the samples against the first:
RSS swings by tens of MB with what the live analysis holds at the instant it is read, and a
leak shows as a trend, not as one sample."""
from __future__ import annotations

import os
import statistics

import pytest

from capture import ClipLibrary
from installation.runtime.gallery import Gallery
from runtime_helpers import gallery_config

FRAMES = int(os.environ.get("SOAK_FRAMES", "200000"))
WARMUP = FRAMES // 8
SAMPLE_EVERY = FRAMES // 200

pytestmark = pytest.mark.soak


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
    library = ClipLibrary(str(tmp_path / "library"))
    rss, library_sizes = [], []
    marks = {}

    def on_frame(g):
        if g.frames_drawn == WARMUP:
            marks["clips_at_warmup"] = g.parts.camera.clips_recorded
        if g.frames_drawn > WARMUP and g.frames_drawn % SAMPLE_EVERY == 0:
            rss.append(rss_mb())
            library_sizes.append(len(library.names()))
        if g.frames_drawn >= FRAMES:
            g.stop_requested.set()

    gallery = Gallery(cfg, pace=True, camera_pace=False, on_frame=on_frame)
    assert gallery.run() == 0
    assert gallery.frames_drawn == FRAMES
    # RSS swings by tens of MB with what the live analysis holds at the moment it is read, so
    # the growth is the median of the last quarter of the samples against the first quarter
    quarter = len(rss) // 4
    early, late = statistics.median(rss[:quarter]), statistics.median(rss[-quarter:])
    print(f"RSS median {early:.0f} MB early, {late:.0f} MB late (min {min(rss):.0f}, max "
          f"{max(rss):.0f}) over {len(rss)} samples; {gallery.parts.camera.clips_recorded} clips "
          f"recorded, at most {max(library_sizes)} in the library, {gallery.frames_drawn} drawn")
    assert late - early < 50, f"memory grew by {late - early:.0f} MB"
    # the pipeline kept on
    assert gallery.parts.camera.clips_recorded > marks["clips_at_warmup"] + 10
    # retention holds all along: 3 clips, and for a moment a 4th (a recording just finished,
    # before retention runs on it)
    assert max(library_sizes) <= 4
    assert len(library.clips()) <= 3
