"""Write failures are errors: a video that cannot be written whole is reported (exit 2, one
line) and removed, never announced as written; a gallery whose video output fails stops."""
from __future__ import annotations

import os
import resource
import subprocess
import sys

import numpy as np
import pytest

import render
from helpers import ROOT
from installation.runtime.gallery import Gallery
from runtime_helpers import gallery_config


def synth(clip, out, *, file_limit: int | None = None) -> subprocess.CompletedProcess:
    """``installation synth`` as a user runs it; ``file_limit`` caps the size of any file it
    writes (RLIMIT_FSIZE: a write past it fails like a write to a disk that is full)."""
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (file_limit, file_limit))
    return subprocess.run([sys.executable, "-m", "installation.cli", "synth", str(clip),
                           "--frames", "100", "--out", str(out)], capture_output=True,
                          text=True, timeout=300, cwd=ROOT,
                          preexec_fn=limit if file_limit else None)


def test_synth_onto_a_disk_that_fills_is_an_error_and_leaves_no_partial_video(
        tmp_path, fixture_clips):
    whole = synth(fixture_clips["pendulum"], tmp_path / "whole.avi")
    assert whole.returncode == 0 and "wrote 100 frames" in whole.stderr
    size = os.path.getsize(tmp_path / "whole.avi")

    out = tmp_path / "full.avi"
    result = synth(fixture_clips["pendulum"], out, file_limit=size // 3)
    last = result.stderr.strip().splitlines()[-1]
    assert result.returncode == 2, result.stderr
    assert last.startswith("installation synth: error: ") and str(out) in last
    assert "removed the partial file" in last and "Traceback" not in result.stderr
    assert "wrote 100 frames" not in result.stderr
    assert not out.exists()


def test_a_video_output_onto_a_device_that_takes_nothing_raises_and_removes_it(tmp_path):
    out = tmp_path / "out.avi"
    out.symlink_to("/dev/full")  # every write: ENOSPC
    video = render.VideoFileOutput(out, fps=30.0, size=(64, 48))
    with pytest.raises(render.OutputError, match="removed the partial file"):
        for i in range(10_000):  # FFmpeg's buffers take a few hundred kB before failing
            video.write(np.full((48, 64, 3), i % 256, np.uint8))
    assert not os.path.lexists(out)


def test_a_truncated_video_is_caught_when_closed(tmp_path):
    """A trailer that never reached the disk, which VideoWriter.release() does not report:
    the frame count read back is short."""
    out = tmp_path / "short.avi"

    class LosesItsTail:
        def __init__(self, writer):
            self.write, self._release = writer.write, writer.release

        def release(self):
            self._release()
            os.truncate(out, os.path.getsize(out) // 2)

    with pytest.raises(render.OutputError, match="holds 0 of the 5 frames"):
        with render.VideoFileOutput(out, fps=30.0, size=(64, 48)) as video:
            video._writer = LosesItsTail(video._writer)
            for i in range(5):
                video.write(np.full((48, 64, 3), 40 * i, np.uint8))
    assert not out.exists()


def test_a_gallery_whose_video_output_fails_stops_with_the_error(tmp_path, fixture_clips):
    out = tmp_path / "out.avi"
    out.symlink_to("/dev/full")
    cfg = gallery_config(tmp_path, f"replay:{fixture_clips['pendulum']}",
                         display=f'output = "video"\nsize = [160, 120]\npath = "{out}"')
    gallery = Gallery(cfg, seconds=60.0, pace=False)
    with pytest.raises(render.OutputError, match="out.avi: writing frame"):
        gallery.run()  # it ran silently to its end, with nothing written
    assert not os.path.lexists(out)
