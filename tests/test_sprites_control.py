"""Steering a sprite through the command line, measured on its sequence file: the stick's
direction is followed, turns are quick, nothing skates, the walls hold it, a target draws it
in. The controller is a recorded DualShock 4 report stream made here the way the controller
fixtures are, replayed by output frame (t / fps); the mattes are the fixture's true ones."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

import make_controller_fixtures as controller_fixtures
import sprite_clip
from helpers import run_cli

FPS = 30.0
STICK = {"right": {"X": 252}, "down": {"Y": 252}, "left": {"X": 3}, "up": {"Y": 3}}
UNIT = {"right": (1, 0), "down": (0, 1), "left": (-1, 0), "up": (0, -1)}
HOLD = 8.0  # seconds per command


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """A fish clip with a seed and body the tuning never saw."""
    spec = sprite_clip.SpriteClipSpec(seed=21, body=(30, 11))
    folder = tmp_path_factory.mktemp("sprite")
    path = sprite_clip.write_sprite_clip(folder, spec)
    return path, folder / "masks", json.loads((folder / "truth.json").read_text())


def stick_recording(path, commands: list[str], hold: float):
    """A DS4 recording: each command's stick held for ``hold`` seconds, in turn."""
    def values(t: float) -> dict:
        k = min(int(t // hold), len(commands) - 1)
        return dict(STICK[commands[k]])
    controller_fixtures._recording(hold * len(commands), values, seed=5).save(path)
    return f"replay:{path}"


def play(clip, tmp_path, *extra: str) -> dict:
    path, masks, _ = clip
    seq = tmp_path / "seq.json"
    result = run_cli("sprite", str(path), "--matte", str(masks), "--mirror",
                     "--sequence-out", str(seq), *extra)
    assert result.returncode == 0, result.stderr
    return json.loads(seq.read_text())


def angle_between(d: np.ndarray, u) -> np.ndarray:
    cos = (d @ np.asarray(u, float)) / np.maximum(np.linalg.norm(d, axis=1), 1e-9)
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def test_stick_directions_turns_and_no_skating(clip, tmp_path):
    commands = ["right", "down", "left", "up"]
    spec = stick_recording(tmp_path / "stick.jsonl", commands, HOLD)
    frames = int(HOLD * FPS) * len(commands)
    doc = play(clip, tmp_path, "--frames", str(frames), "--size", "1600x1200",
               "--controller", spec)
    pos = np.array(doc["positions"])
    third, hold = int(FPS / 3), int(HOLD * FPS)
    for k, name in enumerate(commands):
        t0 = k * hold
        ts = np.arange(t0 + int(1.5 * FPS), min(t0 + hold, len(pos) - third))
        off = angle_between(pos[ts + third] - pos[ts], UNIT[name])
        assert np.mean(off <= 45) >= 0.8, f"{name}: {np.mean(off <= 45):.0%} within 45 degrees"
        ts = np.arange(t0, t0 + hold - third)
        turned = np.flatnonzero(angle_between(pos[ts + third] - pos[ts], UNIT[name]) <= 45)
        assert turned.size and turned[0] <= 1.5 * FPS, f"{name}: no turn within 1.5 s"
    # skating: each step against the TRUE velocity of the frame shown (flipped: x negated)
    shown = np.array(clip[2]["velocity"])[doc["frames"]]
    shown[:, 0] *= np.where(doc["mirrored"], -1.0, 1.0)
    skate = np.linalg.norm(np.diff(pos, axis=0) - shown[:-1], axis=1)
    assert np.median(skate) <= 0.6
    assert doc["size"] == [1600, 1200] and doc["fps"] == FPS
    assert any(doc["mirrored"]) and doc["jumps"]


def test_pushed_right_stays_inside_near_the_right_wall(clip, tmp_path):
    seconds = 20.0
    spec = stick_recording(tmp_path / "right.jsonl", ["right"], seconds)
    doc = play(clip, tmp_path, "--frames", str(int(seconds * FPS)), "--size", "640x480",
               "--controller", spec)
    pos = np.array(doc["positions"])
    import cv2

    from installation.sprites.extract import core_centroid
    sizes = {}
    for f in set(doc["frames"]):  # how far each played frame's matte reaches from its centroid
        m = cv2.imread(str(clip[1] / f"{f:06d}.png"), cv2.IMREAD_GRAYSCALE) > 127
        ys, xs = np.nonzero(m)
        cx, cy = core_centroid(m)
        sizes[f] = (cx - xs.min(), cy - ys.min(), xs.max() - cx, ys.max() - cy)
    reach = np.array([sizes[f] for f in doc["frames"]])
    flip = np.array(doc["mirrored"])
    left = np.where(flip, reach[:, 2], reach[:, 0])
    right = np.where(flip, reach[:, 0], reach[:, 2])
    assert (pos[:, 0] - left >= -1).all() and (pos[:, 0] + right <= 641).all()
    assert (pos[:, 1] - reach[:, 1] >= -1).all() and (pos[:, 1] + reach[:, 3] <= 481).all()
    late = pos[int(5 * FPS):]
    assert np.median(late[:, 0]) >= 640 * 0.8
    assert (late[:, 0] >= 640 * 0.6).mean() >= 0.95
    # it does not stick: it keeps moving along the wall
    assert np.ptp(late[:, 1]) > 60


def test_target_draws_the_sprite_in_and_keeps_it(clip, tmp_path):
    target = np.array([1300.0, 300.0])
    doc = play(clip, tmp_path, "--frames", str(int(25 * FPS)), "--size", "1600x1200",
               "--target", f"{target[0]:g},{target[1]:g}")
    pos = np.array(doc["positions"])
    dist = np.linalg.norm(pos - target, axis=1)
    near = np.flatnonzero(dist <= dist[0] / 4)
    assert near.size, "never came within a quarter of the starting distance"
    assert (dist[near[0]:] <= dist[0] / 4).all()


def test_wander_stays_on_the_canvas_and_moves(clip, tmp_path):
    doc = play(clip, tmp_path, "--frames", "600", "--size", "400x300", "--seed", "3")
    pos = np.array(doc["positions"])
    assert (pos[:, 0] > 0).all() and (pos[:, 0] < 400).all()
    assert (pos[:, 1] > 0).all() and (pos[:, 1] < 300).all()
    assert np.linalg.norm(np.ptp(pos, axis=0)) > 100
    assert math.isclose(doc["fps"], FPS)
