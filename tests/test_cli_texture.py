"""The analyze and synth commands as a person runs them, on real clips and on bad input."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from helpers import ROOT, real_clip, run_cli


@pytest.mark.parametrize("name", ["tree.avi", "box.mp4"])
def test_real_clips_analyze_and_synthesize(name, tmp_path):
    clip = real_clip(name)
    res = run_cli("analyze", str(clip), "--json", "--out", str(tmp_path / "g.npz"),
                  "--plot", str(tmp_path / "p.png"))
    assert res.returncode == 0, res.stderr
    s = json.loads(res.stdout)
    assert s["frames"] > 60 and s["sweeps"] >= 1 and s["kept_jumps"] > 0
    assert s["best_loops"] and s["best_backward"]
    g = np.load(tmp_path / "g.npz")
    assert g["src"].dtype == np.int32 and g["dst"].dtype == np.int32
    assert g["prob"].dtype == np.float32 and g["future_cost"].shape == (s["frames"],)
    assert float(g["param_alpha"]) == pytest.approx(0.995)
    plot = cv2.imread(str(tmp_path / "p.png"))
    assert plot is not None and plot.shape[1] > 3 * plot.shape[0] // 2
    res = run_cli("synth", str(clip), "--frames", "120", "--seed", "3",
                  "--sequence-out", str(tmp_path / "s.json"), "--out", str(tmp_path / "o.avi"))
    assert res.returncode == 0, res.stderr
    seq = json.loads((tmp_path / "s.json").read_text())
    assert len(seq["frames"]) == 120 and seq["fps"] > 0
    frames = np.array(seq["frames"])
    assert np.all(frames[1:] != frames[:-1]), "a frame was shown twice in a row"
    assert all(0 < t < 120 for t, _, _ in seq["jumps"])
    cap = cv2.VideoCapture(str(tmp_path / "o.avi"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 120


def test_truncated_clip_uses_what_decodes(tmp_path):
    clip = real_clip("tree_truncated.avi")
    res = run_cli("analyze", str(clip), "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["frames"] == 68
    assert "444" in res.stderr and "68 decode" in res.stderr


def test_loop_mode_plays_one_loop_forever(fixture_clips, tmp_path, truth):
    out = tmp_path / "s.json"
    res = run_cli("synth", str(fixture_clips["pendulum"]), "--frames", "400", "--mode", "loop",
                  "--loop-range", "20:70", "--sequence-out", str(out), "--crossfade", "0")
    assert res.returncode == 0, res.stderr
    frames = json.loads(out.read_text())["frames"]
    period = next(L for L in range(20, 71) if frames[L:2 * L] == frames[:L])
    assert period % truth["pendulum"]["period"] == 0
    assert frames == (frames[:period] * (400 // period + 1))[:400]


def one_line_error(res):
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    return lines[0]


def test_bad_input_gets_one_clear_line(tmp_path, fixture_clips):
    assert "no such file" in one_line_error(run_cli("analyze", str(tmp_path / "missing.avi")))
    text = tmp_path / "notes.avi"
    text.write_text("this is not a video\n")
    assert "not a video" in one_line_error(run_cli("analyze", str(text)))
    short = tmp_path / "short.avi"
    w = cv2.VideoWriter(str(short), cv2.VideoWriter_fourcc(*"MJPG"), 30, (64, 48))
    for k in range(10):
        w.write(np.full((48, 64, 3), k * 20, np.uint8))
    w.release()
    assert "at least" in one_line_error(run_cli("analyze", str(short)))
    assert "alpha" in one_line_error(run_cli("analyze", str(fixture_clips["pendulum"]),
                                             "--alpha", "1.5"))
    assert "target range" in one_line_error(run_cli("synth", str(fixture_clips["pendulum"]),
                                                    "--frames", "5", "--target", "5:9999"))
    assert "--target-weight: -5 is out of range" in one_line_error(run_cli(
        "analyze", str(fixture_clips["pendulum"]), "--target", "5:20", "--target-weight", "-5"))
    steering = ROOT / "fixtures" / "controllers" / "ds4_right_left.jsonl"
    assert "has regions [1, 2]" in one_line_error(run_cli(
        "synth", str(fixture_clips["two_pendulums"]), "--frames", "5", "--regions", "auto",
        "--controller", f"replay:{steering}", "--steer-region", "7"))


def test_clip_without_backward_transition_is_refused(tmp_path):
    path = tmp_path / "ramp.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30, (64, 48))
    for k in range(60):  # brightness ramps up: no two moments alike
        w.write(np.full((48, 64, 3), 4 * k, np.uint8))
    w.release()
    err = one_line_error(run_cli("analyze", str(path), "--min-gap", "15"))
    assert "no usable backward transition" in err


def test_play_shows_a_texture_in_a_window(display, fixture_clips, tmp_path):
    res = run_cli("play", str(fixture_clips["pendulum"]), "--seconds", "2", "--controller",
                  "none")
    assert res.returncode == 0, res.stderr
    assert "frames dropped" in res.stderr
    config = tmp_path / "gallery.toml"  # a gallery's texture settings and mapping
    config.write_text('[texture]\nregions = "auto"\n[controller.mapping]\nmode = "range"\n')
    steering = ROOT / "fixtures" / "controllers" / "ds4_right_left.jsonl"
    # regions, each with its steering tables, analysed first: 300 s only catches a hang
    res = run_cli("play", str(fixture_clips["two_pendulums"]), "--seconds", "2",
                  "--controller", f"replay:{steering}", "--config", str(config), timeout=300)
    assert res.returncode == 0, res.stderr
    config.write_text('[texture]\nregions = "nowhere.json"\n')
    assert "nowhere.json" in one_line_error(run_cli(
        "play", str(fixture_clips["pendulum"]), "--seconds", "1", "--config", str(config)))


@pytest.mark.parametrize("config, words", [("missing.toml", "no such file"),
                                            ("bad.toml", "TOML syntax error")])
def test_synth_refuses_a_bad_config_even_with_nothing_steering(fixture_clips, tmp_path,
                                                                config, words):
    """--config was read only with a --controller: without one, a path to nothing or a file
    that is no config went by unsaid."""
    (tmp_path / "bad.toml").write_text("[controller\n")
    err = one_line_error(run_cli("synth", str(fixture_clips["pendulum"]), "--frames", "5",
                                 "--config", str(tmp_path / config)))
    assert f"{tmp_path / config}" in err and words in err, err


def test_play_without_a_display_says_what_to_do(fixture_clips, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    res = run_cli("play", str(fixture_clips["pendulum"]), "--seconds", "1")
    assert "no display" in one_line_error(res)
