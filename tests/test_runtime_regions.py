"""Live clips get regions: with ``texture.regions = "auto"`` a visitor's clip plays region by
region before its recording is finished (each region has its own incremental analyzer)."""
from __future__ import annotations

from installation.runtime.gallery import Gallery
from runtime_helpers import gallery_config


def test_a_live_clip_plays_region_by_region_while_recording(tmp_path, fixture_clips):
    cfg = gallery_config(
        tmp_path, f"replay:{fixture_clips['two_pendulums']}",
        recording='seconds = 8\ntrigger = "motion"\nmotion_threshold = 0.005\n'
                  'cooldown_seconds = 600',
        texture='regions = "auto"')
    seen = []

    def on_frame(g):
        show = g.show
        if show is not None and show.clip_id.startswith("live-") and show.region_ids:
            seen.append((g.camera.recording, show.region_ids, show.masks is not None))

    gallery = Gallery(cfg, seconds=9.0, on_frame=on_frame)
    assert gallery.run() == 0
    assert seen, "the live clip never played with regions"
    recording, ids, masked = seen[0]
    assert recording, "regions only came after the recording ended"
    assert ids == [1, 2] and masked
