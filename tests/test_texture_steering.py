"""Steering the texture with a recorded controller stream, through the same decoding path as a
device: stick right makes the motion go right, left goes left; the range control brings the
played frames into the chosen part of the clip and keeps them there."""
from __future__ import annotations

import json

import numpy as np
import pytest

from capture import load_clip
from helpers import ROOT, run_cli
from installation.offline.synth import SynthOptions, synthesize_steered
from installation.texture.analysis import TextureParams, analyze_features
from installation.texture.features import frame_features
from installation.texture.steering import (
    SteeringTables,
    even_ranges,
    nearest_compass,
    target_ranges,
)
from installation.texture.velocity import frame_velocities
from scenes import shuttle

RIGHT_LEFT = ROOT / "fixtures" / "controllers" / "ds4_right_left.jsonl"
FPS = 30.0
# the recording: centred 0-0.5 s, right 0.5-3.5 s, left 3.5-6.5 s, centred after
RIGHT = slice(int(0.5 * FPS) + 10, int(3.5 * FPS))
LEFT = slice(int(3.5 * FPS) + 10, int(6.5 * FPS))


@pytest.fixture(scope="module")
def block(fixture_clips):
    clip = load_clip(str(fixture_clips["back_and_forth"]))
    return clip, analyze_features(frame_features(clip.frames), TextureParams())


def test_velocities_follow_the_block(block, truth):
    clip, _ = block
    vel = frame_velocities(clip.frames)
    direction = np.array(truth["back_and_forth"]["direction"])
    half = truth["back_and_forth"]["half_period"]
    inner = [j for j in range(len(direction) - 1) if 1 < j % half < half - 2]
    assert np.all(np.sign(vel[inner, 0]) == direction[inner])
    assert np.all(np.abs(vel[inner, 1]) < 0.25 * np.abs(vel[inner, 0]))  # it moves sideways


def test_stick_right_moves_right_and_left_moves_left(block, truth):
    clip, analysis = block
    direction = np.array(truth["back_and_forth"]["direction"])
    seq = synthesize_steered(clip.frames, analysis, SynthOptions(frames=240, seed=1,
                                                                 crossfade=0),
                             f"replay:{RIGHT_LEFT}", "direction", FPS)
    frames = np.array(seq.frames)
    assert (direction[frames[RIGHT]] == 1).mean() > 0.95
    assert (direction[frames[LEFT]] == -1).mean() > 0.95


def test_range_control_enters_and_keeps_the_range(block):
    clip, analysis = block
    ranges = even_ranges(analysis.n, 4)
    seq = synthesize_steered(clip.frames, analysis, SynthOptions(frames=240, seed=2,
                                                                 crossfade=0),
                             f"replay:{RIGHT_LEFT}", "range", FPS)
    frames = np.array(seq.frames)
    last, first = ranges[-1], ranges[0]
    assert ((frames[RIGHT] >= last[0]) & (frames[RIGHT] <= last[1])).mean() > 0.95
    assert ((frames[LEFT] >= first[0]) & (frames[LEFT] <= first[1])).mean() > 0.95


def test_tables_switch_at_once_and_neutral_is_free(block):
    clip, analysis = block
    tables = SteeringTables(analysis, velocity=frame_velocities(clip.frames))
    assert tables.select("direction", None)[0] == "free"
    assert tables.select("direction", (1.0, 0.05))[0] == "dir0"
    assert tables.select("direction", (0.0, -1.0))[0] == f"dir{nearest_compass((0, -1))}"
    assert tables.select("range", (-1.0, 0.0))[0] == "range0"
    assert tables.select("range", (1.0, 0.0))[0] == "range3"


def test_synth_cli_takes_a_controller_recording(fixture_clips, tmp_path, truth):
    out = tmp_path / "seq.json"
    res = run_cli("synth", str(fixture_clips["back_and_forth"]), "--frames", "240",
                  "--controller", f"replay:{RIGHT_LEFT}", "--control", "direction",
                  "--crossfade", "0", "--sequence-out", str(out))
    assert res.returncode == 0, res.stderr
    frames = np.array(json.loads(out.read_text())["frames"])
    direction = np.array(truth["back_and_forth"]["direction"])
    assert (direction[frames[RIGHT]] == 1).mean() > 0.95


def test_configured_ranges_are_entered_and_held(fixture_clips, tmp_path):
    """Ranges given by hand (not even parts): the stick's right half picks the second."""
    out = tmp_path / "seq.json"
    res = run_cli("synth", str(fixture_clips["back_and_forth"]), "--frames", "240",
                  "--controller", f"replay:{RIGHT_LEFT}", "--control", "range",
                  "--ranges", "30:70,150:200", "--crossfade", "0", "--sequence-out", str(out))
    assert res.returncode == 0, res.stderr
    frames = np.array(json.loads(out.read_text())["frames"])
    assert ((frames[RIGHT] >= 150) & (frames[RIGHT] <= 200)).mean() > 0.95
    assert ((frames[LEFT] >= 30) & (frames[LEFT] <= 70)).mean() > 0.95
    bad = run_cli("synth", str(fixture_clips["back_and_forth"]), "--frames", "5",
                  "--controller", f"replay:{RIGHT_LEFT}", "--control", "range",
                  "--ranges", "30:70,150:9000")
    assert bad.returncode == 2 and "outside frames" in bad.stderr


def test_target_ranges_from_seconds():
    assert target_ranges(300, 30.0, 3, ((0.0, 2.0), (5.0, 20.0), (12.0, 14.0))) == [
        (0, 59), (150, 299)]  # clipped to the clip; a span after its end is dropped
    assert target_ranges(300, 30.0, 3, ((12.0, 14.0),)) == even_ranges(300, 3)
    assert target_ranges(300, 30.0, 2) == [(0, 149), (150, 299)]


def test_synth_takes_the_mapping_and_ranges_from_a_gallery_config(fixture_clips, tmp_path):
    config = tmp_path / "gallery.toml"
    config.write_text('[controller]\nranges = [{name = "calm", start = 1.0, end = 2.34}, '
                      '{name = "busy", start = 5.0, end = 6.7}]\n'
                      '[controller.mapping]\nmode = "range"\n')
    out = tmp_path / "seq.json"
    res = run_cli("synth", str(fixture_clips["back_and_forth"]), "--frames", "240",
                  "--controller", f"replay:{RIGHT_LEFT}", "--config", str(config),
                  "--crossfade", "0", "--sequence-out", str(out))
    assert res.returncode == 0, res.stderr
    frames = np.array(json.loads(out.read_text())["frames"])  # 30 fps: 30..69 and 150..200
    assert ((frames[RIGHT] >= 150) & (frames[RIGHT] <= 200)).mean() > 0.95
    assert ((frames[LEFT] >= 30) & (frames[LEFT] <= 69)).mean() > 0.95


@pytest.mark.parametrize("crossfade", [0, 3])
def test_a_held_stick_is_followed_on_a_clip_it_has_never_seen(crossfade):
    """At the default jump rate and dwell (0.3 s): the steered tables' future cost plans
    around the dwell, so at least 0.9 of the steps move the held way, both ways, and the
    texture does not jump every frame to get there."""
    frames, direction = shuttle()
    analysis = analyze_features(frame_features(frames), TextureParams(crossfade=crossfade))
    seq = synthesize_steered(frames, analysis, SynthOptions(frames=240, seed=1,
                                                            crossfade=crossfade),
                             f"replay:{RIGHT_LEFT}", "direction", FPS)
    shown = np.array(seq.frames)
    assert (direction[shown[RIGHT]] == 1).mean() >= 0.9
    assert (direction[shown[LEFT]] == -1).mean() >= 0.9
    times = np.array([t for t, _, _ in seq.jumps])
    assert np.diff(times).min() > analysis.graph.dwell  # no bursts while steering either
