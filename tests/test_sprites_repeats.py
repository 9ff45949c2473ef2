"""Sprites whose poses repeat at other places (issue 24, clause 2): creatures swimming straight
runs joined by turns with a periodic tail (``fixtures/sprite_runs.py``), some grazing or
leaving the picture's edge. Frames where the creature is cut by the edge, or gone, must not
split or poison the repertoire: the future cost routes around them and every frame seen whole
can play on; the distances between centroid-aligned crops find the repeats at another place."""
from __future__ import annotations

import math

import numpy as np
import pytest

import sprite_runs
from installation.errors import UserError
from installation.sprites.extract import extract_sprites
from installation.sprites.model import analyze_sprite, no_return
from installation.sprites.pilot import Pilot
from installation.sprites.sprite_player import SpritePlayer
from installation.texture.analysis import TextureParams

PARAMS = TextureParams(feature_width=32)  # the sprite command's default


@pytest.fixture(scope="module")
def clips():
    out = {}
    for name, spec in sprite_runs.CREATURES.items():
        frames, masks, truth = sprite_runs.make_runs_clip(spec)
        out[name] = (spec, np.array(frames), masks, truth)
    return out


def touches_edge(mask: np.ndarray) -> bool:
    return bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())


def test_the_issue_creature_plays_on_every_option(clips):
    """The issue's creature (1.6 px/frame, 45-frame runs, 15-frame turns, 360x300, noise 2.5)
    grazes the top edge on a few frames; it used to be refused on every option."""
    spec, frames, masks, _ = clips["issue"]
    assert spec.size == (360, 300) and spec.speed == 1.6 and spec.noise == 2.5
    assert 2 <= sum(touches_edge(m) for m in masks) <= 40
    for mirror, params in ((False, PARAMS), (True, PARAMS),
                           (False, TextureParams(feature_width=32, taps=1)),
                           (False, TextureParams(feature_width=32, min_gap=2))):
        clip = extract_sprites(frames, masks, 30.0, mirror=mirror)
        assert not clip.present[[i for i, m in enumerate(masks) if touches_edge(m)]].any()
        model = analyze_sprite(clip, params)
        seen = model.present
        assert np.isfinite(model.tables.free.min_cost[seen]).all()
        for table in model.tables.by_direction:
            assert np.isfinite(table.min_cost[seen]).mean() > 0.99


def test_loops_are_found_wherever_a_pose_repeats_at_another_place(clips):
    """For every frame whose pose (heading and tail phase) comes again at least 5 px away,
    its cheapest jumps include such a repeat; no frame seen whole is a dead end."""
    for name, (spec, frames, masks, truth) in clips.items():
        clip = extract_sprites(frames, masks, 30.0)
        model = analyze_sprite(clip, PARAMS)
        c = model.costs
        pos = np.array([p for p, _ in sprite_runs.path(spec)])
        heading = np.array(truth["heading"])
        period = spec.tail_period
        found = total = 0
        for i in range(clip.n - 1):
            if not (clip.present[i] and clip.present[i + 1]):
                continue
            nxt = i + 1
            turn = np.abs(np.angle(np.exp(1j * (heading - heading[nxt]))))
            far = np.hypot(*(pos - pos[nxt]).T) > 5
            phase = (np.arange(clip.n) - nxt) % period == 0
            repeats = np.flatnonzero((turn < 1e-6) & far & phase & clip.present)
            repeats = repeats[np.abs(repeats - nxt) >= PARAMS.min_gap]
            if not len(repeats):
                continue
            total += 1
            jumps = c.dst[i, 1:][np.isfinite(c.cost[i, 1:])]
            found += bool(np.isin(jumps, repeats).any())
        assert total > 150, name
        assert found >= 0.98 * total, (name, found, total)
        assert np.isfinite(model.tables.free.min_cost[model.present]).mean() > 0.99, name


def test_a_creature_that_leaves_the_picture_plays_on(clips):
    """It swims out of the picture and back: the frames it is gone or cut are a dead stretch
    the player routes around, never shown, and it keeps swimming (no stall, no recovery
    jumps into frames that are not there)."""
    spec, frames, masks, _ = clips["leaves"]
    gone = sum(not m.any() for m in masks)
    assert gone >= 30
    clip = extract_sprites(frames, masks, 30.0, mirror=True)
    model = analyze_sprite(clip, PARAMS)
    assert np.isfinite(model.tables.free.min_cost[model.present]).mean() > 0.99
    player = SpritePlayer(model, (640, 480), seed=3)
    pilot = Pilot(player, seed=3)
    shown = [player.advance(pilot.want(None)) for _ in range(600)]
    assert all(model.present[s.frame] for s in shown)
    speed = [math.hypot(*model.velocity[s.frame]) for s in shown]
    assert np.median(speed) > 0.8 * spec.speed


def test_no_return_names_the_numbers(clips):
    """The refusal of a sprite that never comes back is one line with its closest return
    and what the camera's noise alone makes of one pose."""
    spec, frames, masks, _ = clips["mid"]
    clip = extract_sprites(frames, masks, 30.0)
    assert abs(clip.noise - spec.noise) < 0.8  # measured on the background
    model = analyze_sprite(clip, PARAMS)
    assert model.costs.noise > 0
    line = no_return(clip, model.costs)
    assert "\n" not in line and "closest return" in line and "noise" in line
    assert "grey levels" in line


def test_a_creature_that_never_comes_back_is_refused_with_its_numbers():
    """A creature that turns slowly one way all through the clip, its tail still: no pose
    comes back, every return is a visible pop (over the core's usable jump of 3 frame
    steps). The refusal is one line with the closest return in frame steps and against the
    camera's noise."""
    spec = sprite_runs.RunsSpec(body=(15, 6), speed=1.0, run=1, turn=400, turn_angle=math.pi,
                                tail_period=100000, frames=150, seed=9)
    frames, masks, _ = sprite_runs.make_runs_clip(spec)
    clip = extract_sprites(np.array(frames), masks, 30.0)
    with pytest.raises(UserError) as refused:
        analyze_sprite(clip, PARAMS)
    line = str(refused.value)
    assert "\n" not in line and "never comes back" in line and "closest return" in line
    steps = float(line.split(" frame steps")[0].rsplit(" ", 1)[1])
    noise = float(line.split(" times what the camera's noise")[0].rsplit(" ", 1)[1])
    assert steps > PARAMS.max_jump_factor and noise > 10
    assert f"at most {PARAMS.max_jump_factor:g}" in line
