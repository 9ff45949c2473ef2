"""Green under load (issue 25): a gallery whose analyses are slow, as on a weak or busy PC, still
plays, and a visitor's clip still becomes a texture, with no part restarted. The slow step is
injected: each preparation (the catalog's of a library clip, the live part's of the finished
visitor clip) first computes for three heartbeats without beating, as a long native call (a
HiGHS solve) does, then analyses as usual."""
from __future__ import annotations

import logging
import time

import numpy as np
import pytest

from installation.runtime.gallery import Gallery
from installation.runtime.parts import catalog, live_clip
from runtime_helpers import gallery_config
from web_helpers import seed_library

pytestmark = pytest.mark.realtime  # camera, analyses and display run on the wall clock

HEARTBEAT = 2.0  # as the other runtime tests; the camera beats once a second at least
SLOW = 3 * HEARTBEAT  # seconds each preparation computes before it starts, with no beat


def slowed(real, slow_calls: list[str]):
    def step(*args, **kwargs):
        slow_calls.append(real.__name__)
        x = np.random.default_rng(0).random((256, 256))
        end = time.monotonic() + SLOW
        while time.monotonic() < end:  # the slow machine: computing natively, not beating
            x = np.dot(x, x) / 256.0  # (as a HiGHS solve, it lets the other threads run)
        return real(*args, **kwargs)
    return step


def test_slow_analyses_finish_the_visitor_clip_with_no_restart(tmp_path, fixture_clips,
                                                               monkeypatch, caplog):
    caplog.set_level(logging.INFO, "installation")
    slow_calls: list[str] = []
    monkeypatch.setattr(catalog, "prepare_clip", slowed(catalog.prepare_clip, slow_calls))
    monkeypatch.setattr(live_clip, "analyze_small", slowed(live_clip.analyze_small, slow_calls))
    seed_library(tmp_path / "library", {"calm": fixture_clips["pendulum"]})
    cfg = gallery_config(
        tmp_path, f"replay:{fixture_clips['back_and_forth']}",
        recording='seconds = 2\ntrigger = "motion"\nmotion_threshold = 0.005\n'
                  'cooldown_seconds = 600',
        supervision=f"heartbeat_seconds = {HEARTBEAT}\nrestart_backoff_max = 1")
    shown: list[str | None] = []

    def watch(g: Gallery) -> None:
        shown.append(g.show and g.show.clip_id)
        ready = g.parts.catalog.ready_names()
        visitor = [n for n in ready if n != "calm"]
        if visitor and shown[-1] == visitor[0] and "calm" in ready:
            g.stop_requested.set()

    gallery = Gallery(cfg, seconds=120.0, on_frame=watch)
    assert gallery.run() == 0
    visitor = [n for n in gallery.parts.catalog.ready_names() if n != "calm"]
    assert visitor, "the visitor clip never became a texture"
    assert shown[-1] == visitor[0]  # and it played
    assert "calm" in gallery.parts.catalog.ready_names()  # the library's, slow too, is ready
    assert slow_calls.count("prepare_clip") >= 1 and slow_calls.count("analyze_small") == 1
    parts = gallery.board.snapshot()["parts"]
    assert {name: p["restarts"] for name, p in parts.items() if p["restarts"]} == {}
    assert not [m for m in caplog.messages if "restarting" in m]
    assert any("slow, not stuck" in m for m in caplog.messages)  # the judgement was needed
