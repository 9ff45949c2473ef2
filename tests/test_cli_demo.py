"""``installation demo``: its clip ships inside the package, it runs from any folder through the
installed entry point, it shows a moving picture from its first frame (the bundled clip as the
attract texture while the first recording is made), and it never reports success on a clip that
did not open or a run that never showed a recording."""
from __future__ import annotations

import json
import re
import subprocess
import sys
import tomllib
from fnmatch import fnmatch
from importlib import resources
from pathlib import Path

import cv2
import numpy as np
import pytest

from capture import ClipLibrary, load_clip
from helpers import ROOT, real_clip
from installation.commands import demo

ENTRY_POINT = Path(sys.executable).parent / "installation"  # the console script pip made
# Runs the demo with bundled_clip() pointing at argv[1]: what an install with a lost or damaged
# data file would see, through the same command line.
DEMO_WITH_CLIP = ("import sys; from contextlib import nullcontext; from pathlib import Path; "
                  "from installation.commands import demo; from installation.cli import main; "
                  "demo.bundled_clip = lambda: nullcontext(Path(sys.argv[1])); "
                  "sys.exit(main(sys.argv[2:]))")


def test_the_bundled_clip_is_package_data():
    data = resources.files("installation") / "data"
    assert (data / demo.CLIP).is_file()
    with demo.bundled_clip() as path:
        clip = load_clip(str(path))
    assert clip.frames.shape == (68, 240, 320, 3) and clip.fps == 15.0
    assert (data / demo.CLIP).read_bytes() == real_clip("tree.avi").read_bytes()
    # every file of the data folder is in the wheel: a package-data glob of pyproject.toml
    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]["installation"]
    for entry in data.iterdir():
        assert any(fnmatch(f"data/{entry.name}", g) for g in globs), entry.name


def run_demo_on(clip: Path, out: Path, seconds: str = "3") -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", DEMO_WITH_CLIP, str(clip), "demo", "--seconds",
                           seconds, "--out", str(out), "--headless"], capture_output=True,
                          text=True, timeout=120, cwd=out.parent)


def one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert "Traceback" not in stderr
    return lines[-1]


@pytest.mark.parametrize("content", [None, b"RIFF\x00\x00\x00\x00AVI garbage" * 100])
def test_a_missing_or_corrupt_clip_fails_before_anything_runs(tmp_path, content):
    clip = tmp_path / "tree.avi"
    if content is not None:
        clip.write_bytes(content)
    res = run_demo_on(clip, tmp_path / "out")
    assert res.returncode == 2
    line = one_line(res.stderr)
    assert line.startswith("installation demo: error: the demo's bundled clip cannot be read")
    assert str(clip) in line and "reinstall" in line
    assert not (tmp_path / "out").exists()  # nothing was started, no empty output left


def test_a_run_that_shows_only_black_is_an_error(tmp_path):
    """A clip that opens but never moves starts no recording: the screen stays black, and the
    demo says so instead of claiming it ran the installation."""
    clip = tmp_path / "still.avi"
    writer = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*"MJPG"), 15.0, (160, 120))
    still = np.random.default_rng(0).integers(0, 255, (120, 160, 3), np.uint8)
    for _ in range(30):
        writer.write(still)
    writer.release()
    res = run_demo_on(clip, tmp_path / "out")
    assert res.returncode == 2, res.stderr
    line = one_line(res.stderr)
    assert "showed no recorded clip" in line and "demo.log" in line
    assert "ran the installation" not in res.stderr


@pytest.fixture(scope="module")
def entry_point_run(tmp_path_factory):
    """One 12 s demo, run from another folder through the entry point (its default --out)."""
    where = tmp_path_factory.mktemp("demo-run")
    res = subprocess.run([str(ENTRY_POINT), "demo", "--seconds", "12", "--headless"],
                         cwd=where, capture_output=True, text=True, timeout=180)
    return res, where / "out"


@pytest.mark.realtime  # the camera replays and records on the wall clock
def test_the_demo_from_another_folder_through_the_entry_point(entry_point_run):
    res, out = entry_point_run
    assert res.returncode == 0, res.stderr
    closing = res.stderr.strip().splitlines()[-1]
    m = re.fullmatch(r"demo: ran the installation for \d+ s on the bundled clip tree\.avi; "
                     r"(\d+) frames showed (.+); output: (.+); clips recorded into (.+); "
                     r"log: (.+)", closing)
    assert m, closing
    assert int(m[1]) > 0 and (m[3], m[4], m[5]) == (
        str(out / "demo.avi"), str(out / "demo-library"), str(out / "demo.log"))
    # the library: whole clips of the tree recorded from the replayed camera
    clips = ClipLibrary(str(out / "demo-library"), recover=False).clips()
    assert clips and all(c.source.startswith("replay:") and c.source.endswith("tree.avi")
                         for c in clips)
    assert all((c.width, c.height, c.fps) == (320, 240, 15.0) and not c.recovered for c in clips)
    assert clips[0].frames == 60  # recording.seconds = 4 at the clip's 15 fps
    # the log: motion started the recording, its clip played with its regions found
    log = [json.loads(line)["message"] for line in (out / "demo.log").read_text().splitlines()]
    assert "recording requested (motion)" in log
    assert any(re.fullmatch(r"live clip live-1: \d+ regions", x) for x in log), log
    assert f"playing {clips[0].name}" in log or "playing live-1" in log
    shown = m[2].split(", ")
    assert all(f"playing {name}" in log for name in shown)
    # the output: every drawn frame, a moving picture
    drawn = int(next(x for x in log if x.startswith("stopping after")).split()[2])
    frames = load_clip(str(out / "demo.avi")).frames
    assert len(frames) == drawn >= int(m[1]) and np.ptp(frames[-30:]) > 0


def moving_steps(frames: np.ndarray) -> np.ndarray:
    """Per step (pair of consecutive frames): whether the picture moved (a mean absolute change
    above one grey level; an unchanged frame is written as the same bytes, so still is 0)."""
    f = frames.astype(np.int16)
    return np.abs(np.diff(f, axis=0)).reshape(len(f) - 1, -1).mean(axis=1) > 1.0


@pytest.mark.realtime  # the camera replays and records on the wall clock
def test_the_demo_moves_from_its_first_frame(entry_point_run):
    """No black start (issue 24): while the first recording is made and analysed (seconds), the
    bundled clip plays as the attract texture, prepared before the first frame; the visitor's
    clip then takes over as before. Measured on the written video."""
    res, out = entry_point_run
    assert res.returncode == 0, res.stderr
    clip = load_clip(str(out / "demo.avi"))
    frames = clip.frames
    assert frames[0].mean() > 40, frames[0].mean()  # a picture, not black (the tree: ~160)
    assert (frames.reshape(len(frames), -1).mean(axis=1) > 40).all()  # and never black later
    first = frames[: int(round(6 * clip.fps)) + 1]  # the first 6 s: 90 steps at 15 fps
    assert len(first) == int(round(6 * clip.fps)) + 1
    moving = moving_steps(first)
    assert moving.mean() >= 0.5, moving.mean()
    log = [json.loads(line)["message"] for line in (out / "demo.log").read_text().splitlines()]
    played = [x for x in log if x.startswith("playing ")]
    assert played[0] == "playing opening" and "playing live-1" in played, played
