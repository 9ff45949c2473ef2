"""Gallery hours: outside the schedule the screen shows black (or the configured still) and the
camera is released; inside, the installation plays."""
from __future__ import annotations

from datetime import datetime

import cv2
import numpy as np
import pytest

from capture import load_clip
from installation.runtime.gallery import Gallery
from runtime_helpers import HANG, gallery_config, until

HOURS = '[[schedule.hours]]\ndays = "daily"\nopen = "10:00"\nclose = "18:00"\n'


def run_at(tmp_path, fixture_clips, when: datetime, closed: str = "black", *,
           counted: bool = False, done=None):
    """The gallery at ``when``: with ``counted`` three seconds on a clock that counts frames
    drawn (30 a second, unpaced), for what does not need the camera's real time; otherwise on
    the wall clock until ``done(gallery)`` holds."""
    cfg = gallery_config(tmp_path, f"replay:{fixture_clips['pendulum']}",
                         schedule=f'closed = "{closed}"\n' + HOURS)
    if counted:
        holder = []
        gallery = Gallery(cfg, seconds=3.0, now=lambda: when, pace=False,
                          clock=lambda: holder[0].frames_drawn / 30.0 if holder else 0.0)
        holder.append(gallery)
    else:
        gallery = Gallery(cfg, seconds=HANG, now=lambda: when, on_frame=until(done))
    assert gallery.run() == 0
    return gallery, load_clip(str(tmp_path / "out.avi")).frames


def test_closed_means_black_and_no_camera(tmp_path, fixture_clips):
    gallery, frames = run_at(tmp_path, fixture_clips, datetime(2026, 12, 14, 3, 0), counted=True)
    assert len(frames) == 90
    assert max(float(f.mean()) for f in frames[5:]) < 1.0
    assert not gallery.parts.camera.alive and gallery.parts.camera.frames_read < 10
    assert gallery.board.snapshot()["state"] == "closed"


def test_closed_can_show_a_still(tmp_path, fixture_clips):
    still = np.zeros((120, 160, 3), np.uint8)
    still[:, :80] = (0, 0, 255)
    cv2.imwrite(str(tmp_path / "closed.png"), still)
    _, frames = run_at(tmp_path, fixture_clips, datetime(2026, 12, 14, 22, 0),
                       closed=str(tmp_path / "closed.png"), counted=True)
    assert len(frames) == 90
    last = frames[-1].astype(int)
    assert last[:, :70, 2].mean() > 200 and last[:, 90:].mean() < 10


@pytest.mark.realtime  # the camera and the library analysis run in their own threads
def test_open_plays_and_records(tmp_path, fixture_clips):
    playing = []  # frames drawn with a clip on screen: a second's worth, past its fade in

    def done(g):
        playing.append(g.show is not None)
        return g.parts.camera.frames_read > 30 and sum(playing) >= 30

    gallery, frames = run_at(tmp_path, fixture_clips, datetime(2026, 12, 14, 12, 0), done=done)
    assert gallery.board.snapshot()["state"] != "closed"
    assert gallery.parts.camera.frames_read > 30
    assert max(float(f.mean()) for f in frames) > 30
