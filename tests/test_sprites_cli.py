"""``installation sprite`` as a user runs it: the background matte against the true one, masks
in and out, the rendered video, and bad input as one line with exit code 2."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

import sprite_clip
from helpers import run_cli

SPEC = sprite_clip.SpriteClipSpec(frames=150, seed=33, body=(26, 10))


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sprite")
    return sprite_clip.write_sprite_clip(folder, SPEC), folder / "masks"


def read_video(path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    return frames


def one_line_error(result, *words: str) -> None:
    assert result.returncode == 2, result.stderr
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_background_matte_masks_out_and_video(clip, tmp_path):
    path, truth = clip
    out, seq, masks = tmp_path / "out.avi", tmp_path / "seq.json", tmp_path / "masks"
    result = run_cli("sprite", str(path), "--frames", "40", "--masks-out", str(masks),
                     "--sequence-out", str(seq), "--out", str(out))
    assert result.returncode == 0, result.stderr
    ious = []
    for i in range(SPEC.frames):
        got = cv2.imread(str(masks / f"{i:06d}.png"), cv2.IMREAD_UNCHANGED)
        assert got.dtype == np.uint8 and set(np.unique(got)) <= {0, 255}
        want = cv2.imread(str(truth / f"{i:06d}.png"), cv2.IMREAD_GRAYSCALE) > 127
        ious.append(((got > 0) & want).sum() / ((got > 0) | want).sum())
    assert np.mean(ious) >= 0.92, np.mean(ious)
    doc = json.loads(seq.read_text())
    video = read_video(out)
    assert len(video) == 40 == len(doc["frames"])
    frames = read_video(path)
    plate = np.median(np.array(frames[::5]), axis=0)
    for t in (0, 39):  # the sprite is drawn where the sequence says, the plate elsewhere
        x, y = np.round(doc["positions"][t]).astype(int)
        diff = np.abs(video[t].astype(float) - plate).max(axis=2)
        assert diff[y - 3:y + 4, x - 3:x + 4].mean() > 40
        far = diff.copy()
        far[max(0, y - 60):y + 60, max(0, x - 60):x + 60] = 0
        assert np.median(far) < 12


def test_masks_folder_is_honoured_exactly(clip, tmp_path):
    path, truth = clip
    seq = tmp_path / "seq.json"
    result = run_cli("sprite", str(path), "--frames", "2", "--matte", str(truth),
                     "--masks-out", str(tmp_path / "again"), "--sequence-out", str(seq))
    assert result.returncode == 0, result.stderr
    for i in range(0, SPEC.frames, 7):
        a = cv2.imread(str(truth / f"{i:06d}.png"), cv2.IMREAD_GRAYSCALE) > 127
        b = cv2.imread(str(tmp_path / "again" / f"{i:06d}.png"), cv2.IMREAD_GRAYSCALE) > 127
        assert (a == b).all()
    doc = json.loads(seq.read_text())
    assert doc["positions"][0] == [SPEC.size[0] / 2, SPEC.size[1] / 2]  # the canvas centre


def test_nothing_moves(tmp_path):
    still = tmp_path / "still.avi"
    frames, _, _ = sprite_clip.make_sprite_clip(sprite_clip.SpriteClipSpec(frames=2))
    writer = cv2.VideoWriter(str(still), cv2.VideoWriter_fourcc(*"MJPG"), 30, SPEC.size)
    for _ in range(40):
        writer.write(frames[0])
    writer.release()
    one_line_error(run_cli("sprite", str(still), "--frames", "10"), "no sprite found")


def test_depth_matte_of_a_clip_with_depth(tmp_path):
    """A library clip recorded with depth: its sprite's matte is the depth matte."""
    import depth_clip
    from capture.depth_frames import read_depth
    from installation.depth.matte import depth_mattes
    folder = depth_clip.generate_depth_clip(tmp_path, frames=24)
    out = tmp_path / "masks"
    result = run_cli("sprite", str(folder), "--matte", "depth", "--frames", "5",
                     "--masks-out", str(out))
    assert result.returncode == 0, result.stderr
    frames = [f for f in read_video(folder / "video.avi")]
    want = depth_mattes(frames, [read_depth(folder, i) for i in range(len(frames))])
    for i in (0, 11, 23):
        got = cv2.imread(str(out / f"{i:06d}.png"), cv2.IMREAD_GRAYSCALE)
        assert ((got > 127) == (want[i] > 127)).all()
        assert (want[i] > 127).any()


def test_depth_matte_without_depth(clip):
    one_line_error(run_cli("sprite", str(clip[0]), "--frames", "10", "--matte", "depth"),
                   "depth", "or give --matte background or a folder of NNNNNN.png masks")


def test_a_matte_that_is_a_file_is_named_so(clip):
    """It was told "no such folder", of a path that exists."""
    one_line_error(run_cli("sprite", str(clip[0]), "--frames", "5", "--matte", str(clip[0])),
                   f"--matte {clip[0]}: a file, not a folder; give background, depth or a folder")


def test_masks_of_the_wrong_size_or_count(clip, tmp_path):
    path, truth = clip
    small = tmp_path / "small"
    small.mkdir()
    for i in range(SPEC.frames):
        cv2.imwrite(str(small / f"{i:06d}.png"), np.zeros((10, 12), np.uint8))
    one_line_error(run_cli("sprite", str(path), "--frames", "5", "--matte", str(small)),
                   "12x10")
    few = tmp_path / "few"
    few.mkdir()
    for i in range(SPEC.frames - 3):
        (few / f"{i:06d}.png").write_bytes((truth / f"{i:06d}.png").read_bytes())
    one_line_error(run_cli("sprite", str(path), "--frames", "5", "--matte", str(few)),
                   f"{SPEC.frames - 3} masks for {SPEC.frames} frames")


@pytest.mark.parametrize("args, words", [
    (("--target", "900,10", "--size", "640x480"), ["--target", "off the 640x480 canvas"]),
    (("--target=-1,5",), ["--target", "off the"]),
    (("--start", "5,nan"), ["--start"]),
    (("--size", "0x20"), ["--size"]),
    (("--out", "x.gif"), ["--out", "suffix"]),
])
def test_bad_options(clip, args, words):
    one_line_error(run_cli("sprite", str(clip[0]), "--frames", "5", *args), *words)
