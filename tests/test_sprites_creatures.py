"""The sprite measures of docs/sprites.md on creatures unlike the fish (issue 24, clauses 2 and
3): straight runs joined by turns, periodic gaits (``fixtures/sprite_runs.py``), steered by
the Python API the way tests/test_sprites_control.py steers the command; and the fish left
to wander: no double exposures, no hopping or flip-flops at the walls, and jumps that turn the
sprite no faster than the subject turns (heading continuity)."""
from __future__ import annotations

import numpy as np
import pytest

import sprite_clip
import sprite_runs
from installation.sprites.extract import extract_sprites
from installation.sprites.measures import play_figures, steering_figures
from installation.sprites.model import TURN_SLACK, analyze_sprite
from installation.sprites.pilot import SETTLE_RADIUS, Pilot
from installation.sprites.sprite_player import SpritePlayer
from installation.texture.analysis import TextureParams

PARAMS = TextureParams(feature_width=32)
# all seven: about 25 to 70 px long, 0.5 to 3 px/frame, turns of 45 to 90 degrees both ways, two
# grazing the edge and two leaving the picture (big-fast is out of it for half its frames)
STEERED = list(sprite_runs.CREATURES)


@pytest.mark.parametrize("name", STEERED)
def test_sprite_measures_hold_on_a_straight_run_creature(name):
    frames, masks, truth = sprite_runs.make_runs_clip(sprite_runs.CREATURES[name])
    clip = extract_sprites(np.array(frames), masks, 30.0, mirror=True)
    model = analyze_sprite(clip, PARAMS)
    f = steering_figures(model, truth["velocity"])
    for direction, share in f.within_45.items():
        assert share >= 0.8, f"{name} {direction}: {share:.0%} within 45 degrees"
    assert f.skating_median <= 0.6
    assert f.wall_overshoot <= 1.0 and f.wall_right_share >= 0.95
    assert f.target_ratio <= 0.25 + 1e-3, f"{name}: target kept within {f.target_ratio:.2f}"
    # it settles within SETTLE_RADIUS and swims again once twice that away
    assert f.target_final <= 2 * SETTLE_RADIUS, f"{name}: {f.target_final:.2f} radii off"
    play = f.stick_play  # the stick run: turns per jump against the clip's turn rate
    assert play.ghost_frames_per_minute <= 2.0, name
    assert play.jump_turn_median_deg <= TURN_SLACK * play.turn_rate_deg, name
    assert play.over_turn_rate_share <= 0.1, f"{name}: {play.over_turn_rate_share:.0%}"


@pytest.fixture(scope="module")
def fish():
    frames, masks, _ = sprite_clip.make_sprite_clip(sprite_clip.SMALL)
    return analyze_sprite(extract_sprites(np.array(frames), masks, 30.0), PARAMS)


def wander(model, size, seed=0, look_ahead=True, **player):
    p = SpritePlayer(model, size, seed=seed, **player)
    pilot = Pilot(p, seed=seed, follow_bend="dwell" not in player, look_ahead=look_ahead)
    return [p.current()] + [p.advance(pilot.want(None)) for _ in range(1799)], p


@pytest.mark.parametrize("seed", [0, 1])
def test_the_wandering_fish_shows_no_double_exposure_and_no_flip_flop(fish, seed):
    """The project's fish left to wander for 60 s on its own 320x240 (where it used to be
    pinned at a wall, jumping every frame or two and flipping 180 degrees back and forth,
    every jump a 3-frame double exposure): now a dwell after every jump, crossfades only
    between poses that match, and heading continuity held hard: the wander turns from a wall
    early enough for the fish's own turns, and a jump turns it no more than the fish turns in
    a frame, more only at a dead end the player counts (none, or a few a minute)."""
    plain = analyze_sprite(fish.clip, PARAMS, turn_slack=None)  # no turn price: as before
    before = play_figures(plain, wander(plain, (320, 240), seed, look_ahead=False, dwell=0,
                                        fade_strictness=None, hold_heading=False)[0], 30.0)
    steps, player = wander(fish, (320, 240), seed)
    now = play_figures(fish, steps, 30.0)
    assert before.ghost_frames_per_minute > 300  # what the issue saw
    assert now.ghost_frames_per_minute <= 0.01 * before.ghost_frames_per_minute
    assert now.jumps_per_second <= 4.0
    assert now.flips_per_minute <= 1.0 < before.flips_per_minute
    assert now.over_turn_limit <= player.dead_ends <= 10, (now.over_turn_limit, player.dead_ends)
    assert now.over_turn_rate_share <= 0.02 < before.over_turn_rate_share
    # a jump turns it no more than the fish turns in a frame (before: 43 to 58% of jumps)
    assert now.over_own_rate_share <= 0.02 < before.over_own_rate_share
    assert now.skates_per_minute <= 3.0
    assert player.pinned is None  # never forced to jump on half the frames of a second


def test_a_hard_heading_limit_without_the_look_ahead_pins_the_fish(fish):
    """What the look-ahead is for: the same hard limit on a wander that sees the walls only
    at its reach comes to them head on, and is pinned there, at a dead end every few frames."""
    steps, blind = wander(fish, (320, 240), 0, look_ahead=False)
    _, seeing = wander(fish, (320, 240), 0)
    assert blind.dead_ends >= 20 > seeing.dead_ends


@pytest.mark.parametrize("name", ["issue", "big-fast", "leaves"])
def test_a_wandering_creature_turns_from_the_walls_its_clip_can_turn_from(name):
    """Creatures whose clip turns them only some ways (the issue's never turns down again once
    it heads up: those turns were cut by the picture's edge; big-fast and leaves swing their
    pictures past a wall turning along it) left to wander 60 s on their own canvas. They used
    to hop along a wall, a jump every frame or two (12.6, 5.0 and 19.8 a second), 21 to 54
    dead ends and 12 to 22 skates a minute, big-fast and leaves pinned there; now each plans
    from the room its own ways on need from each wall, and snaps once, early, where the clip
    has no turn away."""
    frames, masks, _ = sprite_runs.make_runs_clip(sprite_runs.CREATURES[name])
    model = analyze_sprite(extract_sprites(np.array(frames), masks, 30.0, mirror=True), PARAMS)
    size = sprite_runs.CREATURES[name].size
    steps, player = wander(model, size)
    f = play_figures(model, steps, 30.0)
    assert f.jumps_per_second <= 2.5, f"{name}: {f.jumps_per_second:.2f} jumps a second"
    assert player.dead_ends <= 15, f"{name}: {player.dead_ends} dead ends"
    assert player.pinned is None, player.pinned
    assert f.skates_per_minute == 0 and f.ghost_frames_per_minute <= 2.0
    pos = np.array([s.pos for s in steps])
    e = model.extents[[s.frame for s in steps]]
    assert (pos + e[:, :2] >= -1e-6).all() and (pos + e[:, 2:] <= np.array(size) + 1e-6).all()


@pytest.mark.parametrize("every, says", [(3, False), (2, True), (1, True)])
def test_a_sprite_pinned_at_a_wall_says_so_once(fish, every, says):
    """A wandering sprite whose own next frame crosses a wall, so that it is forced to jump on
    half the frames of a second or more, is one its clip cannot turn from that wall: the
    player says so in one line, once, with the wall, the canvas and the counts; forced on a
    third of the frames it says nothing."""
    said = []
    p = SpritePlayer(fish, (320, 240), say=said.append)
    pos = np.array([160.0, 1.0 - fish.reach[1]])  # its reach a pixel under the top wall
    for t in range(90):
        p._clock += 1
        if t % every == 0:
            p._watch_pinned(pos)
    assert len(said) == int(says) and p.pinned == (said[0] if says else None)
    if says:
        assert "top wall of its 320x240 canvas" in said[0] and "of 30 frames" in said[0]
