"""What the commands put out, through the real ``installation`` console script (run from
another folder, as a user would): the recorded clip is the camera's frames, ``clips`` lists it
exactly, ``analyze`` finds the pendulum's period in its text, its graph file and its plot, and
``play`` puts the clip itself in the window, not a black one."""
from __future__ import annotations

import glob
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from capture import load_clip
from helpers import ROOT, real_clip

INSTALLATION = Path(sys.executable).parent / "installation"
PENDULUM = ROOT / "fixtures" / "clips" / "pendulum.avi"  # period 30 frames (pendulum.json)
PERIOD = 30


def installation(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """The console script pip installed, run in ``cwd`` (not the repository)."""
    assert INSTALLATION.is_file(), f"{INSTALLATION} is missing: run .ci/setup"
    return subprocess.run([str(INSTALLATION), *args], capture_output=True, text=True,
                          timeout=120, cwd=cwd)


def _no_entries(pattern: str) -> bool:
    return not glob.glob(pattern)


def test_devices_says_exactly_what_it_found(tmp_path):
    res = installation("devices", "--timeout", "1", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    if _no_entries("/sys/class/video4linux/*"):
        none = "no cameras found (no /sys/class/video4linux entries, no OAK device)"
        assert lines == [none] or (lines and all(x.startswith("depthai:") for x in lines))
    else:  # a machine with cameras: one row per V4L2 node, by its spec
        nodes = sorted(os.listdir("/sys/class/video4linux"))
        assert [x.split()[0] for x in lines if x.startswith("v4l2:")] == [
            f"v4l2:/dev/{n}" for n in sorted(nodes, key=lambda e: (len(e), e))]


def test_controllers_says_exactly_what_it_found(tmp_path):
    res = installation("controllers", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    if _no_entries("/dev/hidraw*"):
        assert res.stdout == "no game controllers found (backend hidraw)\n"
    else:  # whatever is listed is a hidraw node
        assert all("/dev/hidraw" in x for x in res.stdout.splitlines()[1:])


def test_record_keeps_the_cameras_frames_and_clips_lists_them(tmp_path):
    store = tmp_path / "store"
    res = installation("record", "--source", f"replay:{PENDULUM}", "--frames", "45",
                       "--store", str(store), "--name", "swing", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "recorded clip 'swing': 45 frames, 1.5 s" in res.stdout
    recorded = load_clip(str(store / "swing" / "video.avi")).frames
    original = load_clip(str(PENDULUM)).frames[:45]
    assert recorded.shape == original.shape == (45, 120, 160, 3)
    # MJPEG re-encoding changes a few levels, never the picture
    error = np.abs(recorded.astype(np.int16) - original.astype(np.int16)).mean(axis=(1, 2, 3))
    assert error.max() < 3.0, error
    assert np.ptp(recorded) > 100  # a moving picture, not a blank one

    res = installation("clips", "--store", str(store), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    header, *rows = res.stdout.splitlines()
    assert header.split() == ["name", "frames", "seconds", "size", "MB", "source"]
    assert len(rows) == 1
    name, frames, seconds, size, megabytes, source = rows[0].split()
    assert (name, frames, seconds, size, source) == (
        "swing", "45", "1.5", "160x120", f"replay:{PENDULUM}")
    on_disk = sum(f.stat().st_size for f in (store / "swing").iterdir())
    assert float(megabytes) == pytest.approx(on_disk / 1e6, abs=0.05)


def test_analyze_text_finds_the_pendulum_period(tmp_path):
    res = installation("analyze", str(PENDULUM), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    text = res.stdout.splitlines()
    assert text[0].split() == ["frames:", "240"]
    assert "warning" not in res.stdout.lower()  # the future cost converged
    jumps_at = text.index("best backward transitions (from -> to, cost):")
    loops_at = text.index("best loops (length, cost):")
    jumps = [line.split() for line in text[jumps_at + 1:loops_at]]
    loops = [line.split() for line in text[loops_at + 1:]]
    assert len(jumps) == 10 and len(loops) == 10
    # every best backward jump goes back a whole number of swings: from i to j, the loop
    # j..i is a multiple of the 30-frame period
    for frm, arrow, to, _cost in jumps:
        assert arrow == "->" and (int(frm) - int(to) + 1) % PERIOD == 0, (frm, to)
    costs = [float(c) for *_, c in jumps]
    assert costs == sorted(costs)
    assert all(int(length) % PERIOD == 0 for length, _ in loops), loops


def test_analyze_out_and_plot_hold_the_graph(tmp_path):
    graph, plot = tmp_path / "graph.npz", tmp_path / "plot.png"
    res = installation("analyze", str(PENDULUM), "--out", str(graph), "--plot", str(plot),
                       cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    kept = next(int(x.split()[2]) for x in res.stdout.splitlines()
                if x.startswith("kept transitions:"))

    with np.load(graph) as z:
        src, dst, prob, future = z["src"], z["dst"], z["prob"], z["future_cost"]
        params = {k for k in z.files if k.startswith("param_")}
    assert (src.dtype, dst.dtype, prob.dtype, future.dtype) == (
        np.int32, np.int32, np.float32, np.float32)
    assert len(src) == len(dst) == len(prob) == kept and future.shape == (240,)
    assert {"param_alpha", "param_p", "param_taps", "param_min_gap"} <= params
    assert np.all(np.diff(src) >= 0) and src.min() == 0 and dst.max() < 240
    rows = np.bincount(src, weights=prob, minlength=240)
    assert np.allclose(rows[src], 1.0, atol=1e-4)  # each frame's jumps are a distribution
    jumps = (dst != src + 1)
    # no jump lands within --min-gap (15) frames of the natural successor
    assert jumps.any() and np.all(np.abs(dst[jumps] - (src[jumps] + 1)) >= 15)
    # every kept jump lands a whole period away from the natural successor (only good jumps
    # are kept)
    assert np.all((dst[jumps] - src[jumps] - 1) % PERIOD == 0)

    image = cv2.imread(str(plot))
    panel, margin = 420, 48
    assert image is not None and image.shape == (panel + 2 * margin, 3 * (panel + margin), 3)
    d = image[margin:margin + panel, margin:panel + margin, 1].astype(float)  # viridis green
    scale = panel / 240
    same = [d[int((i + 0.5) * scale), int((i + 0.5) * scale)] for i in range(5, 230, 7)]
    half = [d[int((i + 0.5) * scale), int((i + PERIOD // 2 + 0.5) * scale)]
            for i in range(5, 200, 7)]
    # D is dark on the diagonal (a frame is like itself) and bright half a swing away
    assert np.mean(same) < 60 and np.mean(half) > 150, (np.mean(same), np.mean(half))


def test_play_shows_the_clip_in_the_window(display, monkeypatch):
    """``play`` under Xvfb: every picture it presents is read back from the window just
    before the swap and must be a frame of the clip (the real tree clip), not black."""
    import render.context.window
    from installation import cli

    shown = []
    swap = render.context.window.WindowContext.swap

    def reading_swap(self):
        screen = self.screen()
        w, h = screen.size
        rgb = np.frombuffer(screen.read(components=3), np.uint8).reshape(h, w, 3)
        shown.append(np.ascontiguousarray(rgb[::-1, :, ::-1]))
        swap(self)

    monkeypatch.setattr(render.context.window.WindowContext, "swap", reading_swap)
    clip = real_clip("tree.avi")
    assert cli.main(["play", str(clip), "--seconds", "1.5", "--controller", "none"]) == 0
    frames = load_clip(str(clip)).frames.astype(np.int16)
    assert len(shown) >= 10
    assert shown[0].shape == frames.shape[1:]
    errors = []
    for image in shown[:: max(1, len(shown) // 10)]:
        errors.append(np.abs(frames - image.astype(np.int16)).mean(axis=(1, 2, 3)).min())
        assert image.mean() > 20  # not black
    # one of the clip's frames, but for the few steps of a crossfade (a blend of two frames:
    # about one step in five at one jump a second with 3-frame fades)
    assert np.mean(np.array(errors) < 3.0) >= 0.6, errors
    assert max(errors) < 12.0, errors
