"""Outputs: frame pacing on an absolute clock, video files and PNG frames."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from fake_clock import FakeClock
from render import FramePacer, PngOutput, RegionLayer, VideoFileOutput
from render_helpers import make_renderer, smooth_noise


def test_pacer_schedules_from_t0_without_drift():
    clock = FakeClock()
    pacer = FramePacer(30, clock, clock.sleep)
    for _ in range(3000):
        pacer.wait()
        clock.now += 0.004 + 1e-6  # each frame's work, with a little jitter-free overshoot
    assert pacer.dropped == 0
    assert pacer.frame == 3000
    assert clock.now - 100.0 == pytest.approx(2999 / 30 + 0.004, abs=1e-3)  # no drift


def test_pacer_counts_the_slots_a_late_frame_missed():
    clock = FakeClock()
    pacer = FramePacer(10, clock, clock.sleep)
    pacer.wait()                     # frame 0 at t0
    clock.now += 0.35                # work overran by 2.5 frame periods
    assert pacer.wait() == 2         # slots 1 and 2 passed; this frame lands in slot 3
    assert pacer.dropped == 2 and pacer.frame == 4
    assert clock.now == pytest.approx(100.35)  # no sleep: slot 3 was already open
    pacer.wait()
    assert clock.now == pytest.approx(100.4)   # slot 4, on the original schedule


def frames_rendered(gl, n=5, size=(64, 48)):
    frames = {("c", i): smooth_noise(size[1], size[0], seed=i) for i in range(n)}
    renderer = make_renderer(gl, frames, size)
    for i in range(n):
        renderer.draw([RegionLayer(0, ("c", i))])
        yield renderer, frames["c", i]
    renderer.release()


@pytest.mark.parametrize("suffix", [".avi", ".mp4", ".mkv"])
def test_video_file_holds_the_rendered_frames(gl, tmp_path, suffix):
    path = tmp_path / f"out{suffix}"
    expected = []
    with VideoFileOutput(path, fps=25, size=(64, 48)) as out:
        for renderer, image in frames_rendered(gl):
            out.write(renderer)
            expected.append(image)
    assert out.dropped == 0 and out.frames == 5
    capture = cv2.VideoCapture(str(path))
    got = []
    while (frame := capture.read())[0]:
        got.append(frame[1])
    capture.release()
    assert len(got) == 5
    for image, decoded in zip(expected, got):
        assert np.abs(decoded.astype(int) - image).mean() < 12  # lossy codecs


def test_video_file_refuses_a_frame_of_another_size(tmp_path):
    with VideoFileOutput(tmp_path / "out.avi", fps=25, size=(64, 48)) as out:
        with pytest.raises(ValueError, match="this output takes"):
            out.write(np.zeros((48, 32, 3), np.uint8))
    with pytest.raises(ValueError, match="no codec"):
        VideoFileOutput(tmp_path / "out.gif", fps=25, size=(64, 48))


def test_png_frames_are_exact(gl, tmp_path):
    with PngOutput(tmp_path / "png") as out:
        for renderer, image in frames_rendered(gl, n=3):
            out.write(renderer)
            last = tmp_path / "png" / f"frame_{out.frames - 1:06d}.png"
            assert np.array_equal(cv2.imread(str(last)), image)
    assert sorted(p.name for p in (tmp_path / "png").iterdir()) == [
        "frame_000000.png", "frame_000001.png", "frame_000002.png"]


def test_pacer_wakes_early_by_its_lead_for_vsync():
    clock = FakeClock()
    pacer = FramePacer(25, clock, clock.sleep, lead=1 / 120)  # half a 60 Hz refresh
    pacer.wait()
    pacer.wait()
    assert clock.now == pytest.approx(100.0 + 1 / 25 - 1 / 120)
    for _ in range(500):
        pacer.wait()
    assert pacer.dropped == 0 and clock.now == pytest.approx(100.0 + 501 / 25 - 1 / 120)
