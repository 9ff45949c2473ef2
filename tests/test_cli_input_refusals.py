"""Inputs that ended in a traceback (issue 25), each one line and exit code 2 now: a picture
too wide for the clip reader or the GPU, too small for optical flow, a BVH hierarchy 1,000
deep (read and written back, not refused), a --path JSON 100,000 deep, a corpus or BVH that
cannot be read, clip names with control characters or too long for a file name, a store that
is a file or cannot be made; and negative values in the natural spelling (--view -12,0)."""
from __future__ import annotations

import math
import os
import shutil
import sys

import cv2
import numpy as np
import pytest

import render
from capture.library import ClipLibrary
from helpers import ROOT, run_cli
from installation.cli import build_parser
from installation.errors import UserError
from installation.flow.field import pair_flows
from installation.motion.bvh import format_bvh, parse_bvh
from render.errors import RenderInputError
from render.frame_cache import FrameCache

CLIP = str(ROOT / "fixtures" / "clips" / "pendulum.avi")


def one_line(result, *words: str) -> str:
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert result.returncode == 2 and len(lines) == 1, result.stderr[-3000:]
    assert "Traceback" not in result.stderr
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def write_clip(path, size: tuple[int, int], frames: int = 20) -> str:
    w, h = size
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (w, h))
    rng = np.random.default_rng(1)
    for _ in range(frames):
        writer.write(rng.integers(0, 255, (h, w, 3), dtype=np.uint8))
    writer.release()
    return str(path)


def test_a_clip_17000_pixels_wide_is_refused_before_any_frame(tmp_path):
    clip = write_clip(tmp_path / "wide.avi", (17000, 16), frames=3)
    one_line(run_cli("synth", clip, "--frames", "5", "--out", str(tmp_path / "o.avi")),
             "17000x16 pixels; a side may be at most 8192")
    assert not (tmp_path / "o.avi").exists()


def test_play_refuses_it_too(tmp_path, display):
    clip = write_clip(tmp_path / "wide.avi", (17000, 16), frames=3)
    one_line(run_cli("play", clip, "--seconds", "1"), "17000x16 pixels")
    # a clip folder, as analyze says it (play said only "not a video OpenCV can read")
    folder = tmp_path / "clip"
    folder.mkdir()
    shutil.copy(CLIP, folder / "video.avi")
    one_line(run_cli("play", str(folder), "--seconds", "1"),
             f"is a folder, not a video file; give its video, {folder / 'video.avi'}")


def test_frames_larger_than_the_gpu_draws_are_refused_before_gl():
    with render.create_context(headless=True, size=(64, 48)) as context:
        side = context.ctx.info["GL_MAX_TEXTURE_SIZE"]
        with pytest.raises(RenderInputError, match=rf"a {side + 1}x16 picture is larger than "
                                                   rf"this GPU draws \({side} pixels"):
            FrameCache(context.ctx, (side + 1, 16), 1 << 30)
        assert context.ctx.error == "GL_NO_ERROR"  # refused before GL was asked
        FrameCache(context.ctx, (side, 16), side * 16 * 4).release()  # the limit itself fits


def test_flow_needs_16_pixels_a_side(tmp_path):
    with pytest.raises(UserError, match="8x8 pixels; flow is measured on at least 16"):
        pair_flows(np.zeros((4, 8, 8, 3), np.uint8))
    with pytest.raises(UserError, match=r"4000x40 pixels \(shrunk to 320 px wide\)"):
        pair_flows(np.zeros((2, 40, 4000, 3), np.uint8))  # 320x3 after shrinking
    assert pair_flows(np.zeros((2, 16, 16, 3), np.uint8)).shape == (1, 16, 16, 2)
    clip = write_clip(tmp_path / "tiny.avi", (8, 8), frames=40)
    one_line(run_cli("flow", clip, "--frames", "5", "--out", str(tmp_path / "o.avi")),
             "8x8 pixels")


def chain_bvh(depth: int, frames: int = 30) -> str:
    """A root and a chain of ``depth`` joints, each bending a little every frame."""
    lines = ["HIERARCHY", "ROOT hips", "{", "\tOFFSET 0 0 0",
             "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    for k in range(depth):
        lines += [f"JOINT j{k}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * (depth + 1)
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.0333333"]
    for f in range(frames):
        lines.append(" ".join([f"{3 * f:.3f} 90 0 0 0 0"] +
                              [f"{math.sin(f / 5 + k):.3f} 0 0" for k in range(depth)]))
    return "\n".join(lines) + "\n"


def test_a_hierarchy_1000_deep_is_read_and_written_back(tmp_path):
    motion = parse_bvh(chain_bvh(1000), "chain")
    joints = motion.skeleton.joints
    assert len(joints) == 1002 and joints[-1].end_site and joints[-1].parent == 1000
    assert all(j.parent == k for k, j in enumerate(joints[1:]))  # each the child of the last
    again = parse_bvh(format_bvh(motion), "again")
    assert [j.parent for j in again.skeleton.joints] == [j.parent for j in joints]
    assert np.allclose(again.channels, motion.channels, atol=1e-6)
    path = tmp_path / "chain.bvh"
    path.write_text(chain_bvh(1000))
    done = run_cli("motion", str(path), "--frames", "5", "--bvh-out", str(tmp_path / "o.bvh"))
    assert done.returncode == 0, done.stderr[-3000:]
    assert len(parse_bvh((tmp_path / "o.bvh").read_text()).skeleton.joints) == 1002


def test_a_path_json_100000_deep_is_one_line(tmp_path, walker_bvh):
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    one_line(run_cli("motion", walker_bvh, "--frames", "5", "--path", str(path)),
             f"{path}: nested too deep to read")


@pytest.fixture(scope="module")
def walker_bvh(tmp_path_factory):
    from fixtures.mocap.walker import walker
    path = tmp_path_factory.mktemp("walker") / "w.bvh"
    path.write_text(walker()[0])
    return str(path)


def as_nobody() -> list[str]:
    """A prefix that runs the command as a user who cannot read a mode-000 file (root can)."""
    if os.geteuid() != 0:
        return []
    if shutil.which("setpriv") is None:
        pytest.skip("running as root without setpriv: no user here is refused a mode-000 file")
    return ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"]


@pytest.mark.parametrize("command, argv, what", [
    ("text", ["--order", "2", "--words", "3"], "give a UTF-8 text corpus"),
    ("motion", ["--frames", "3"], "give a BVH file"),
])
def test_an_unreadable_input_is_one_line(tmp_path, walker_bvh, command, argv, what):
    import subprocess
    folder = tmp_path / "readable-folder"
    folder.mkdir()
    path = folder / "locked"
    shutil.copy(walker_bvh, path)
    path.chmod(0)
    done = subprocess.run([*as_nobody(), sys.executable, "-m", "installation.cli", command,
                           str(path), *argv], capture_output=True, text=True, cwd=ROOT,
                          timeout=120)
    one_line(done, f"{path}: cannot read it (no permission to read it); {what}")
    path.write_bytes(b"\xff\xfe\x00 not text")
    path.chmod(0o644)
    one_line(run_cli(command, str(path), *argv), "(it is not UTF-8 text)")
    one_line(run_cli(command, str(folder), *argv), "(it is a folder)")


@pytest.mark.parametrize("name, words", [
    ("a\nb", "no control characters"),
    ("tab\there", "no control characters"),
    ("x" * 300, "a clip name of 300 bytes is too long (at most 244)"),
])
def test_record_refuses_a_name_no_table_or_folder_can_hold(tmp_path, name, words):
    store = tmp_path / "store"
    one_line(run_cli("record", "--source", f"replay:{CLIP}", "--frames", "3", "--store",
                     str(store), "--name", name), words)
    assert not store.exists() or os.listdir(store) == []


def test_the_longest_name_records(tmp_path):
    done = run_cli("record", "--source", f"replay:{CLIP}", "--frames", "3", "--store",
                   str(tmp_path), "--name", "y" * 244)
    assert done.returncode == 0, done.stderr
    assert os.listdir(tmp_path) == ["y" * 244]


def test_a_store_that_is_a_file_or_cannot_be_made_is_one_line(tmp_path):
    blocker = tmp_path / "store"
    blocker.write_text("x")
    for command in (["record", "--source", f"replay:{CLIP}", "--frames", "3", "--name", "ok"],
                    ["clips"]):
        one_line(run_cli(*command, "--store", str(blocker)), f"{blocker}", "a file")
    one_line(run_cli("record", "--source", f"replay:{CLIP}", "--frames", "3", "--name", "ok",
                     "--store", "/proc/vt-no-store"),
             "/proc/vt-no-store: cannot be the clip store (a folder cannot be made there)")


def test_a_missing_depth_frame_is_counted_and_named(tmp_path):
    from capture import depth_frames
    from depth_clip import generate_depth_clip  # fixtures/, on the path from conftest.py
    folder = generate_depth_clip(tmp_path, frames=12, size=(64, 48), seed=2)
    os.remove(depth_frames.frame_path(folder, 5))
    clips, problems = ClipLibrary(str(tmp_path)).scan()
    assert clips == [] and len(problems) == 1
    assert "12 depth frames declared, 11 found (000005.png is missing)" in str(problems[0])
    shutil.copy(depth_frames.frame_path(folder, 4), depth_frames.frame_path(folder, 5))
    shutil.copy(depth_frames.frame_path(folder, 4), depth_frames.frame_path(folder, 12))
    _, problems = ClipLibrary(str(tmp_path)).scan()
    assert "13 found (000012.png is past the last video frame)" in str(problems[0])


@pytest.mark.parametrize("argv, dest, value", [
    (["portrait", "c", "--view", "-12,0"], "view", "-12,0"),
    (["portrait", "c", "--view", "-12.5,-3"], "view", "-12.5,-3"),
    (["portrait", "c", "--view", "-.5,2"], "view", "-.5,2"),
    (["sprite", "c", "--frames", "5", "--start", "-4,10"], "start", "-4,10"),
])
def test_negative_values_in_the_natural_spelling(argv, dest, value):
    assert getattr(build_parser().parse_args(argv), dest) == value


def test_an_unknown_option_is_still_one(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["portrait", "c", "--view", "-x"])
    assert "expected one argument" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [
    ["text", "{big}", "--order", "2", "--words", "3"],
    ["text", "/dev/zero", "--order", "2", "--words", "3"],
    ["motion", "{big}", "--frames", "3"],
    ["synth", CLIP, "--frames", "3", "--controller", "replay:/dev/zero"],
    ["synth", CLIP, "--frames", "3", "--controller", "midi:replay:{big}"],
    ["synth", CLIP, "--frames", "3", "--regions", "{big}"],
    ["flow", CLIP, "--frames", "3", "--lines", "{big}"],
    ["run", "--config", "/dev/zero"],
])
def test_a_text_input_is_read_up_to_its_limit(tmp_path, monkeypatch, capsys, argv):
    """A text input (corpus, BVH, recording, region or lines file, config) over the limit, or a
    device (which may never end), is one line before it can take the memory: /dev/zero was read
    until a MemoryError's traceback. The limit is lowered to 1 MB here to keep the test small."""
    from installation import files
    from installation.cli import main
    monkeypatch.setattr(files, "MAX_INPUT_BYTES", 2**20)
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", os.environ.get("OPENBLAS_NUM_THREADS", "2"))
    big = tmp_path / "big.json"
    big.write_text("word " * (2**20 // 5 + 10))
    assert main([a.replace("{big}", str(big)) for a in argv]) == 2
    err = capsys.readouterr().err
    device = any("/dev/zero" in a for a in argv)
    why = "it is a device, not a file" if device else "more than 1 MB of text"
    assert err.count("\n") == 1 and why in err, err


def test_a_clip_folder_given_for_a_video_names_its_video(tmp_path, capsys):
    """analyze, synth, regions, loop and flow take a video file; a library clip's folder was
    only refused, without the path that would have done."""
    from installation.cli import main
    folder = tmp_path / "clip"
    folder.mkdir()
    shutil.copy(CLIP, folder / "video.avi")
    assert main(["analyze", str(folder)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith(f"{folder}: is a folder, not a video file; give its video, "
                        f"{folder / 'video.avi'}"), err
