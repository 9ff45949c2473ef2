"""Auto regions keep moving things whole (issue 23): a region's border never crosses anything
that moves, so a person walking across the picture is never cut into a floating piece, one side
playing them and the other the ground from another time. One connected moving area is one
region; only motions apart on still ground are split."""
from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

import scenes
from capture import load_clip
from helpers import run_cli
from installation.regions.detect import find_regions

W, H, FPS = 320, 240, 30.0
FEATHER = 6.0  # synth's default --feather: the mask is blurred with sigma FEATHER / 2
LANE = 215  # the walker's feet
SPEED = 2.0  # px a frame: it crosses the whole width once, start to end
START = 15


def _figure(img: np.ndarray, x: float, phase: float, color, line=cv2.LINE_AA) -> None:
    """A walker with its feet at (x, LANE): legs swinging with the gait, body, head."""
    hip = (x, LANE - 24)
    for sign in (1, -1):
        a = sign * 0.5 * math.sin(phase)
        foot = (hip[0] + 22 * math.sin(a), hip[1] + 22 * math.cos(a))
        cv2.line(img, (int(hip[0]), int(hip[1])), (int(foot[0]), int(foot[1])),
                 [c * 0.7 for c in color], 4, line)
    cv2.ellipse(img, (int(x), LANE - 38), (8, 16), 0, 0, 360, color, -1, line)
    cv2.circle(img, (int(x), LANE - 60), 7, (150, 160, 190), -1, line)


def _swinging_lamp(img: np.ndarray, f: int, color, line=cv2.LINE_AA) -> None:
    """A lamp swinging all the time, far above the walker's lane (still ground between)."""
    a = 0.7 * math.sin(2 * math.pi * f / 23)
    bob = (int(265 + 45 * math.sin(a)), int(45 * math.cos(a)))
    cv2.line(img, (265, 0), bob, color, 2, line)
    cv2.circle(img, bob, 11, color, -1, line)


def walker_scene(frames: int = 220, seed: int = 0):
    """(frames, walker masks, lamp masks): one figure walking across the whole frame once,
    and a lamp swinging on its own far away; camera noise as scenes.py makes it. A figure
    that passes once varies far less, pixel by pixel, than the lamp that never stops."""
    rng = np.random.default_rng(seed)
    base = cv2.resize(rng.normal(0, 1, (H // 4, W // 4, 3)).astype(np.float32), (W, H),
                      interpolation=cv2.INTER_CUBIC)
    plate = np.clip(110 + 18 * base, 0, 255).astype(np.float32)
    out, walker, lamp = [], [], []
    grow = np.ones((3, 3), np.uint8)  # the anti-aliased rim drawn beyond the hard shapes
    for f in range(frames):
        img = plate.copy()
        x = -25 + SPEED * (f - START)
        fig = np.zeros((H, W), np.uint8)
        if f >= START:
            _figure(img, x, (f - START) * SPEED / 8, (70, 95, 150))
            _figure(fig, x, (f - START) * SPEED / 8, (1, 1, 1), cv2.LINE_8)
        osc = np.zeros((H, W), np.uint8)
        _swinging_lamp(img, f, (60, 230, 240))
        _swinging_lamp(osc, f, 1, cv2.LINE_8)
        out.append(np.clip(img + rng.normal(0, 2.0, img.shape), 0, 255).astype(np.uint8))
        walker.append(cv2.dilate(fig, grow).astype(bool))
        lamp.append(cv2.dilate(osc, grow).astype(bool))
    assert SPEED * (frames - START) - 25 > W + 25, "the walker must cross the whole frame"
    return out, walker, lamp


@pytest.fixture(scope="module")
def walker_clip(tmp_path_factory):
    """The walker scene as a clip file (MJPG, as a webcam clip), its frames as read back, and
    where the walker and the lamp are in each frame."""
    frames, walker, lamp = walker_scene()
    path = tmp_path_factory.mktemp("walker") / "walker.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (W, H))
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path, load_clip(str(path)).frames, walker, lamp


def _region_holding(regions, pixels: np.ndarray):
    """The one region whose mask holds every pixel of ``pixels``, or None."""
    holding = [r for r in regions if r.mask[pixels].all()]
    return holding[0] if len(holding) == 1 else None


def test_a_walker_crossing_the_frame_is_one_region_whole_on_every_frame(walker_clip):
    _, frames, walker, lamp = walker_clip
    regions = find_regions(frames)
    print("regions:", [(r.id, r.bbox, int(r.mask.sum())) for r in regions])
    assert [r.id for r in regions] == list(range(1, len(regions) + 1))
    assert all(regions[i].mask.sum() >= regions[i + 1].mask.sum()
               for i in range(len(regions) - 1)), "regions are largest first"
    path = np.any(walker, axis=0)
    home = _region_holding(regions, path)
    assert home is not None, "the walker's whole path is not inside one region"
    # inside by more than the feather's sigma: the feathered edge never fades the figure
    depth = cv2.distanceTransform(home.mask.astype(np.uint8), cv2.DIST_L2, 5)
    assert depth[path].min() >= FEATHER / 2, depth[path].min()
    for r in regions:
        if r is not home:
            assert not (r.mask & path).any(), f"region {r.id} reaches into the walker's path"
    # the lamp, on still ground far away: its own region or the walker's, never cut either
    for f, osc in enumerate(lamp):
        assert _region_holding(regions, osc) is not None, f"the lamp is cut in frame {f}"
    assert len(regions) <= 2


def test_no_output_frame_shows_the_walker_cut(walker_clip, tmp_path):
    """Rendered with regions: wherever the walker's region plays a frame with the figure in it,
    the whole figure shows as it does in that frame, not part figure and part still ground.
    (A random texture would keep a one-off crossing out of play; the loop mode plays it.)"""
    path, frames, walker, _ = walker_clip
    seq_path, video = tmp_path / "seq.json", tmp_path / "out.avi"
    n = 150
    res = run_cli("synth", str(path), "--frames", str(n), "--regions", "auto", "--crossfade", "0",
                  "--mode", "loop", "--loop-range", "20:200", "--sequence-out", str(seq_path),
                  "--out", str(video), timeout=300)
    assert res.returncode == 0, res.stderr
    doc = json.loads(seq_path.read_text())
    regions = find_regions(frames)
    home = _region_holding(regions, np.any(walker, axis=0))
    assert home is not None
    played = next(r["frames"] for r in doc["regions"] if r["id"] == home.id)
    cap = cv2.VideoCapture(str(video))
    checked = 0
    for t in range(n):
        ok, img = cap.read()
        assert ok, f"the video has only {t} frames"
        fig = walker[played[t]]
        if fig.sum() < 200:  # the figure is off the picture (or only its edge on it)
            continue
        diff = np.abs(img.astype(np.int16) - frames[played[t]].astype(np.int16)).max(axis=2)
        wrong = float(np.mean(diff[fig] > 40))
        assert wrong < 0.03, f"output frame {t}: {wrong:.1%} of the figure is not shown"
        checked += 1
    assert checked > n // 3, checked


@pytest.fixture(scope="module")
def street():
    return np.stack(scenes.street(300, seed=3))


def moving_blobs(frames: np.ndarray, level: int = 50, least: int = 15):
    """Per frame, the blobs that differ strongly from the temporal median (people, leaves)."""
    median = np.median(frames[::5], axis=0).astype(np.int16)
    for f, frame in enumerate(frames):
        moving = (np.abs(frame.astype(np.int16) - median).max(axis=2) > level).astype(np.uint8)
        count, labels, stats, _ = cv2.connectedComponentsWithStats(moving, connectivity=8)
        for k in range(1, count):
            if stats[k, cv2.CC_STAT_AREA] >= least:
                yield f, labels == k


def test_street_walkers_are_never_split_between_regions(street):
    regions = find_regions(street)
    print("street regions:", [(r.id, r.bbox, int(r.mask.sum())) for r in regions])
    assert regions
    depth = {r.id: cv2.distanceTransform(r.mask.astype(np.uint8), cv2.DIST_L2, 5)
             for r in regions}
    homes = set()
    blobs = 0
    for f, blob in moving_blobs(street):
        home = _region_holding(regions, blob)
        box = cv2.boundingRect(blob.astype(np.uint8))
        assert home is not None, f"frame {f}: the moving blob at {box} is cut by a border"
        assert depth[home.id][blob].min() >= FEATHER / 2, f"frame {f}: {box} is feathered"
        homes.add(home.id)
        blobs += 1
    assert blobs > 300
    # walkers cross the whole frame in overlapping lanes, through the bush: one moving area
    assert homes == {1} and len(regions) == 1, (homes, len(regions))


def test_two_pendulums_apart_on_still_ground_stay_two_regions(fixture_clips, truth):
    frames = load_clip(str(fixture_clips["two_pendulums"])).frames
    split = truth["two_pendulums"]["split_x"]
    regions = find_regions(frames)
    assert len(regions) == 2
    sides = sorted("left" if r.bbox[0] + r.bbox[2] <= split else
                   "right" if r.bbox[0] >= split else "both" for r in regions)
    assert sides == ["left", "right"], sides
    for f, blob in moving_blobs(frames, least=5):
        assert _region_holding(regions, blob) is not None, f"a pendulum is cut in frame {f}"


def test_regions_are_the_same_each_time_and_at_the_clips_size(street):
    """Regions come from the clip as it is (a read-only array will do), the same each time,
    each a bool mask at the clip's size."""
    frames = street.copy()
    frames.setflags(write=False)
    a, b = find_regions(frames), find_regions(frames)
    assert len(a) == len(b) and all(np.array_equal(x.mask, y.mask) for x, y in zip(a, b))
    assert all(r.mask.shape == frames.shape[1:3] and r.mask.dtype == bool for r in a)
