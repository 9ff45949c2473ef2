"""``installation flow`` as a user runs it: the output video and sequence file, LINES.json
edited and given back (the river reversed), and bad input as one line with exit code 2."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

import flow_clip
from capture import load_clip
from helpers import run_cli
from installation.cli import build_parser
from installation.flow import measure

SPEC = flow_clip.RiverSpec(frames=60)


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    path = tmp_path_factory.mktemp("flow") / "river.mkv"
    truth = flow_clip.generate(path, SPEC)
    assert json.loads(path.with_suffix(".json").read_text()) == truth
    return path


@pytest.fixture(scope="module")
def run(clip):
    folder = clip.parent
    result = run_cli("flow", str(clip), "--frames", "45", "--seed", "4", "--out",
                     str(folder / "out.mkv"), "--sequence-out", str(folder / "seq.json"))
    assert result.returncode == 0, result.stderr
    return result, folder


def test_writes_the_video_and_what_reproduces_it(run):
    result, folder = run
    out = load_clip(str(folder / "out.mkv"))
    assert out.frames.shape == (45, SPEC.height, SPEC.width, 3)
    seq = json.loads((folder / "seq.json").read_text())
    assert seq["frames"] == 45 and seq["seed"] == 4 and seq["fps"] == SPEC.fps
    assert seq["period"] == 60 and seq["method"] == "flow-maps"
    starts = [p["start"] for p in seq["phases"]]
    assert starts[0] == -45 and all(b > a for a, b in zip(starts, starts[1:]))
    assert [p["phase"] for p in seq["phases"]] == [k % 4 for k in range(len(starts))]
    assert len(seq["field"]["vectors"]) == seq["field"]["rows"] * seq["field"]["cols"] * 2
    runs = np.array(seq["mask_runs"]).reshape(-1, 2)
    area = runs[:, 1].sum() / (SPEC.width * SPEC.height)
    assert area == pytest.approx(flow_clip.river_mask(SPEC).mean(), rel=0.05)
    assert seq["lines"] and all(len(line["points"]) >= 3 for line in seq["lines"])
    assert "speed:" in result.stdout and "detail:" in result.stdout
    assert "warning" not in result.stderr  # every acceptance number held


def test_edited_lines_reverse_the_river(run, clip):
    _, folder = run
    seq = json.loads((folder / "seq.json").read_text())
    reversed_lines = {"lines": [{"points": line["points"][::-1], "speed": line["speed"]}
                                for line in seq["lines"]]}
    lines_path = folder / "reversed.json"
    lines_path.write_text(json.dumps(reversed_lines))
    result = run_cli("flow", str(clip), "--frames", "40", "--lines", str(lines_path),
                     "--out", str(folder / "reversed.mkv"))
    assert result.returncode == 0, result.stderr
    inside = flow_clip.river_mask(SPEC)
    before = measure.motion(load_clip(str(clip)).frames, inside)
    after = measure.motion(load_clip(str(folder / "reversed.mkv")).frames, inside)
    assert measure.angle_between(after["direction_deg"], before["direction_deg"] + 180) < 20
    assert after["speed"] == pytest.approx(before["speed"], rel=0.25)


def _one_line_error(result, *words):
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    for word in words:
        assert word in lines[0], lines[0]


def test_lines_outside_the_picture(clip, tmp_path):
    path = tmp_path / "lines.json"
    path.write_text(json.dumps({"lines": [{"points": [[10, 60], [400, 60]]}]}))
    _one_line_error(run_cli("flow", str(clip), "--frames", "5", "--lines", str(path)),
                    "outside the 192x128 picture")
    path.write_text("{not json")
    _one_line_error(run_cli("flow", str(clip), "--frames", "5", "--lines", str(path)),
                    "not valid JSON")


def test_a_clip_with_no_motion(tmp_path):
    still = np.repeat(flow_clip.make_river(SPEC)[:1], 20, axis=0)
    path = tmp_path / "still.mkv"
    flow_clip.write_clip(still, path, SPEC.fps)
    _one_line_error(run_cli("flow", str(path), "--frames", "5"), "nothing moves")


def test_a_mask_of_the_wrong_size_or_empty(clip, tmp_path):
    path = tmp_path / "mask.png"
    cv2.imwrite(str(path), np.full((50, 70), 255, np.uint8))
    _one_line_error(run_cli("flow", str(clip), "--frames", "5", "--mask", str(path)),
                    "70x50", "192x128")
    cv2.imwrite(str(path), np.zeros((SPEC.height, SPEC.width), np.uint8))
    _one_line_error(run_cli("flow", str(clip), "--frames", "5", "--mask", str(path)),
                    "black everywhere")


def test_a_period_under_two_seconds(clip):
    _one_line_error(run_cli("flow", str(clip), "--frames", "5", "--period", "1.5"),
                    "--period", "at least 2")


@pytest.mark.parametrize("argv, words", [
    (("--frames", "0"), ("--frames", "out of range")),
    (("--frames", "5", "--speed", "nan"), ("--speed", "not a finite number")),
    (("--frames", "5", "--speed", "0"), ("--speed", "greater than 0")),
    (("--frames", "5", "--speed", "1e9"), ("--speed", "out of range")),
    (("--frames", "5", "--period", "inf"), ("--period", "not a finite number")),
    (("--frames", "5", "--seed", "-1"), ("--seed", "out of range")),
])
def test_numeric_options_are_refused_by_the_parser(capsys, argv, words):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["flow", "clip.mkv", *argv])
    assert exc.value.code == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1
    for word in words:
        assert word in lines[0], lines[0]
