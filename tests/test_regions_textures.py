"""Region textures: parts of the picture loop on their own periods and meet without a seam."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from capture import load_clip
from helpers import run_cli
from installation.regions.detect import find_regions
from installation.regions.mask_files import regions_from_config
from installation.regions.textures import analyze_regions
from installation.texture.analysis import TextureParams, analyze_features
from installation.texture.features import frame_features


@pytest.fixture(scope="module")
def two(fixture_clips, truth):
    clip = load_clip(str(fixture_clips["two_pendulums"]))
    return clip, truth["two_pendulums"]


def test_each_region_locks_to_its_own_period(two):
    clip, t = two
    regions = find_regions(clip.frames)
    assert len(regions) == 2
    params = TextureParams()
    textures = analyze_regions(clip.frames, regions, params)
    region_costs = []
    for tex in textures:
        x, _, w, _ = tex.region.bbox
        left = x + w <= t["split_x"]
        assert left or x >= t["split_x"], "a region straddles both pendulums"
        period = t["periods"][0 if left else 1]
        loops = tex.analysis.best_loops(3)
        for lp in loops:
            assert lp.length % period == 0, f"loop {lp.length} in a region of period {period}"
        region_costs.append(loops[0].cost)
    # One global texture cannot loop both: the picture only repeats after 29 x 41 frames.
    whole = analyze_features(frame_features(clip.frames), params)
    assert whole.best_loops(1)[0].cost > 3 * max(region_costs)


def gradient_across(img: np.ndarray, band: np.ndarray) -> float:
    g = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(np.float32)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1)
    return float(np.mean(np.hypot(gx, gy)[band]))


def test_synth_regions_render_without_a_seam(fixture_clips, two, tmp_path):
    clip, t = two
    seq_path, video = tmp_path / "seq.json", tmp_path / "out.avi"
    res = run_cli("synth", str(fixture_clips["two_pendulums"]), "--frames", "90",
                  "--regions", "auto", "--sequence-out", str(seq_path), "--out", str(video))
    assert res.returncode == 0, res.stderr
    doc = json.loads(seq_path.read_text())
    assert {"fps", "frames", "jumps", "regions"} <= set(doc)
    assert [r["id"] for r in doc["regions"]] == [1, 2]
    for r in doc["regions"]:
        assert len(r["frames"]) == 90 and len(r["bbox"]) == 4
    regions = find_regions(clip.frames)
    edge = np.zeros(clip.frames.shape[1:3], bool)
    inside = np.zeros_like(edge)
    kernel = np.ones((5, 5), np.uint8)
    for r in regions:
        m = r.mask.astype(np.uint8)
        edge |= (cv2.dilate(m, kernel) - cv2.erode(m, kernel)).astype(bool)
        inside |= cv2.erode(m, kernel, iterations=3).astype(bool)
    cap = cv2.VideoCapture(str(video))
    rendered = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        rendered.append(img)
    assert len(rendered) == 90
    seam = np.mean([gradient_across(img, edge) for img in rendered])
    source = np.mean([gradient_across(img, edge) for img in clip.frames[:90]])
    within = np.mean([gradient_across(img, inside) for img in rendered])
    print(f"boundary gradient: rendered {seam:.2f}, source {source:.2f}, inside {within:.2f}")
    assert seam < 1.25 * source, (seam, source)  # the boundary looks as it does in the clip
    assert seam < within, (seam, within)  # and calmer than the moving picture inside


def test_masks_from_a_config_are_honoured_exactly(tmp_path, fixture_clips):
    w, h = 160, 120
    png = np.zeros((h, w), np.uint8)
    png[10:60, 5:70] = 255
    cv2.imwrite(str(tmp_path / "left.png"), png)
    poly = [[90, 10], [150, 10], [150, 100], [90, 100]]
    cfg = tmp_path / "regions.json"
    cfg.write_text(json.dumps({"regions": [{"mask": "left.png"}, {"polygon": poly}]}))
    regions = regions_from_config(str(cfg), (w, h))
    np.testing.assert_array_equal(regions[0].mask, png > 127)
    expected = np.zeros((h, w), np.uint8)
    cv2.fillPoly(expected, [np.array(poly, np.int32)], 1)
    np.testing.assert_array_equal(regions[1].mask, expected.astype(bool))
    seq = tmp_path / "seq.json"
    res = run_cli("synth", str(fixture_clips["two_pendulums"]), "--frames", "20",
                  "--regions", str(cfg), "--sequence-out", str(seq))
    assert res.returncode == 0, res.stderr
    bboxes = [r["bbox"] for r in json.loads(seq.read_text())["regions"]]
    assert bboxes == [[5, 10, 65, 50], [90, 10, 61, 91]]


def test_toml_and_png_list_region_files_give_the_same_masks(tmp_path):
    w, h = 160, 120
    left, right = np.zeros((h, w), np.uint8), np.zeros((h, w), np.uint8)
    left[10:60, 5:70], right[20:90, 100:150] = 255, 255
    cv2.imwrite(str(tmp_path / "left.png"), left)
    cv2.imwrite(str(tmp_path / "right.png"), right)
    toml = tmp_path / "regions.toml"
    toml.write_text('[[regions]]\nmask = "left.png"\n[[regions]]\n'
                    'polygon = [[100, 20], [149, 20], [149, 89], [100, 89]]\n')
    from_toml = regions_from_config(str(toml), (w, h))
    from_pngs = regions_from_config(f"{tmp_path / 'left.png'},{tmp_path / 'right.png'}", (w, h))
    np.testing.assert_array_equal(from_toml[0].mask, from_pngs[0].mask)
    np.testing.assert_array_equal(from_toml[1].mask, from_pngs[1].mask)  # polygon = the PNG
    assert [r.id for r in from_toml] == [r.id for r in from_pngs] == [1, 2]


def test_bad_region_config_is_one_clear_error(tmp_path, fixture_clips):
    cfg = tmp_path / "regions.json"
    cfg.write_text(json.dumps({"regions": [{"polygon": [[1, 2]]}]}))
    res = run_cli("synth", str(fixture_clips["two_pendulums"]), "--frames", "5",
                  "--regions", str(cfg))
    assert res.returncode == 2 and "three" in res.stderr and "Traceback" not in res.stderr


def test_regions_command_plots(fixture_clips, tmp_path):
    res = run_cli("regions", str(fixture_clips["two_pendulums"]), "--plot",
                  str(tmp_path / "r.png"))
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("region ") == 2
    assert cv2.imread(str(tmp_path / "r.png")) is not None
