"""The sprite core without GL: extraction and mirroring, centroid-aligned distances, the
candidate tables against the dense future cost, the blend of directions, walls, no skating."""
from __future__ import annotations

import math

import numpy as np
import pytest

import sprite_clip
from installation.errors import UserError
from installation.sprites.extract import extract_sprites
from installation.sprites.model import analyze_sprite
from installation.sprites.pilot import Pilot
from installation.sprites.sprite_distance import aligned_features, transition_costs
from installation.sprites.sprite_player import SpritePlayer
from installation.sprites.steer import bend_at_walls
from installation.sprites.tables import STILL_WEIGHT, SpriteTables
from installation.texture.analysis import TextureParams
from installation.texture.distance import pairwise_distances
from installation.texture.future_cost import solve_future_cost

SPEC = sprite_clip.SpriteClipSpec(frames=120, seed=4, body=(24, 9))


@pytest.fixture(scope="module")
def fish():
    frames, masks, truth = sprite_clip.make_sprite_clip(SPEC)
    return np.array(frames), masks, truth


@pytest.fixture(scope="module")
def model(fish):
    frames, masks, _ = fish
    return analyze_sprite(extract_sprites(frames, masks, 30.0, mirror=True), TextureParams())


def test_extraction_and_mirroring(fish):
    frames, masks, truth = fish
    clip = extract_sprites(frames, masks, 30.0, mirror=True)
    n = len(frames)
    assert clip.frames == 2 * n and clip.segments() == [(0, n), (n, 2 * n)]
    # the core centroid lies on the matte, and its velocity follows the body's true one
    assert all(masks[i][int(round(y)), int(round(x))] for i, (x, y) in enumerate(clip.centroid))
    v = clip.repertoire_velocity()
    assert np.allclose(v[n:, 0], -v[:n, 0]) and np.allclose(v[n:, 1], v[:n, 1])
    assert np.median(np.linalg.norm(v[:n] - np.array(truth["velocity"]), axis=1)) < 0.4
    for r in (3, 77):
        crop, flipped = clip.crop(r), clip.crop(n + r)
        assert (flipped == crop[:, ::-1]).all()
        assert math.isclose(clip.anchor(n + r)[0], crop.shape[1] - 1 - clip.anchor(r)[0])
        # premultiplied: no colour where alpha is 0, and no channel above alpha
        assert (crop[..., :3].max(axis=2) <= crop[..., 3].astype(int) + 1).all()
        m = masks[r]
        ox, oy = clip.origin[r]
        inside = m[oy:oy + crop.shape[0], ox:ox + crop.shape[1]]
        assert (crop[..., 3][inside] >= 127).mean() > 0.97


def test_no_sprite_found():
    frames = np.zeros((20, 30, 40, 3), np.uint8)
    with pytest.raises(UserError, match="no sprite found"):
        extract_sprites(frames, [np.zeros((30, 40), bool)] * 20, 30.0)


def test_distances_ignore_where_the_sprite_is(fish):
    """The same sprite pasted at two places is at distance 0; another pose is not."""
    frames, masks, _ = fish
    m0 = masks[10]
    ys, xs = np.nonzero(m0)
    shifted = np.zeros_like(frames[:3])
    shift_m = [np.zeros_like(m0) for _ in range(3)]
    for k, (dx, dy) in enumerate([(0, 0), (-30, 17), (0, 0)]):
        src = 10 if k < 2 else 60
        m = masks[src]
        ys, xs = np.nonzero(m)
        shifted[k][ys + dy, xs + dx] = frames[src][ys, xs]
        shift_m[k][ys + dy, xs + dx] = True
    clip = extract_sprites(shifted, shift_m, 30.0)
    d = pairwise_distances(aligned_features(clip, 32))
    assert d[0, 1] < 1e-3 * d[0, 2] and d[0, 2] > 0


def test_stretches_end_in_dead_ends(model):
    n = model.clip.n
    c = model.costs
    for last in (n - 1, 2 * n - 1):
        assert not np.isfinite(c.cost_p[last]).any()
    assert c.dst[n - 2, 0] == n - 1 and c.cost_p[n - 2, 0] == 0.0
    assert np.isfinite(model.tables.free.min_cost[:n - 20]).all()


def test_candidate_tables_equal_the_dense_future_cost(fish):
    """With every jump a candidate, the candidate sweep solves what the core's dense solver
    solves, table by table."""
    frames, masks, _ = fish
    clip = extract_sprites(frames[:60], masks[:60], 30.0, mirror=True)
    params = TextureParams(min_gap=8)
    feats = aligned_features(clip, params.feature_width)
    r = clip.frames
    costs = transition_costs(feats, clip.segments(), clip.repertoire_present(), params.taps,
                             params.min_gap, params.p, candidates=r - 1, jump_cost=0.0)
    tables = SpriteTables(costs, clip.repertoire_velocity(), clip.segments(), params.alpha, 4)
    dense = np.full((r, r), np.inf)
    rows = np.repeat(np.arange(r), costs.dst.shape[1])
    keep = np.isfinite(costs.cost_p.reshape(-1))
    dense[rows[keep], costs.dst.reshape(-1)[keep]] = costs.cost_p.reshape(-1)[keep]
    want = solve_future_cost(dense, params.alpha).min_cost
    got = tables.free.min_cost
    assert (np.isfinite(want) == np.isfinite(got)).all()
    ok = np.isfinite(want)
    assert np.allclose(got[ok], want[ok], rtol=1e-6)
    speed = np.linalg.norm(clip.repertoire_velocity(), axis=1)
    pen = STILL_WEIGHT * costs.unit * speed / np.median(speed[speed > 0])  # the still table's term
    want = solve_future_cost(dense + pen[None, :], params.alpha).min_cost
    assert np.allclose(tables.still.min_cost[ok], want[ok], rtol=1e-6)


def test_blend_interpolates_the_two_nearest_directions(model):
    t = model.tables
    k = t.directions
    a = 2 * math.pi * (3.25 / k)
    blend = t.blend((math.cos(a), math.sin(a)), 1.0)
    assert [w for w, _ in blend] == pytest.approx([0.75, 0.25])
    assert blend[0][1] is t.by_direction[3] and blend[1][1] is t.by_direction[4]
    half = t.blend((1.0, 0.0), 0.4)  # the magnitude shares between full pace and gentle
    assert [w for w, _ in half] == pytest.approx([0.4, 0.6])
    assert half[0][1] is t.by_direction[0] and half[1][1] is t.gentle[0]
    assert t.blend(None) == [(1.0, t.free)]


def test_walls_bend_the_direction_and_corners_let_go():
    reach = np.array([-20.0, -10.0, 20.0, 10.0])
    size = (400, 300)
    along = np.array([0.0, 1.0])
    at_right = bend_at_walls(np.array([1.0, 0.0]), np.array([379.0, 150.0]), reach, size,
                             40.0, along)
    assert at_right[0] < 0 and at_right[1] > 0.5  # along the wall the way it swims, pushed in
    free = bend_at_walls(np.array([1.0, 0.0]), np.array([200.0, 150.0]), reach, size, 40.0,
                         along)
    assert np.allclose(free, [1.0, 0.0])
    corner = bend_at_walls(np.array([1.0, 1.0]) / math.sqrt(2), np.array([378.0, 288.0]),
                           reach, size, 40.0, along)
    assert corner[0] < 0 and corner[1] < 0  # out of the corner, whatever it swam


def test_positions_follow_the_shown_frames_velocity(model):
    """A stick turning round and round, through the walls' bend: every step is the shown
    frame's velocity, and the picture stays on the canvas."""
    player = SpritePlayer(model, (500, 400), seed=2)
    pilot = Pilot(player, seed=2)
    pos, frames = [np.array(player.pos)], [player.frame]
    for t in range(600):
        step = player.advance(pilot.want((math.cos(t / 40), math.sin(t / 40))))
        pos.append(np.array(step.pos))
        frames.append(step.frame)
    steps = np.diff(np.array(pos), axis=0)
    assert np.allclose(steps, model.velocity[frames[:-1]], atol=1e-9)
    e = model.extents[frames]
    p = np.array(pos)
    assert (p[:, 0] + e[:, 0] >= 0).all() and (p[:, 0] + e[:, 2] <= 500).all()
    assert (p[:, 1] + e[:, 1] >= 0).all() and (p[:, 1] + e[:, 3] <= 400).all()


def test_stick_magnitude_gates_speed(model):
    """A gently pushed stick plays slower frames than a fully pushed one, the same way: asked
    the way the clip's slow frames head, it slows down and keeps the direction."""
    v = model.velocity[model.present]
    speed = np.linalg.norm(v, axis=1)
    slow = v[(speed > 0.1 * np.median(speed)) & (speed < 0.6 * np.median(speed))]
    assert len(slow) > 10, "the fixture has slow stretches"
    mean = slow.mean(axis=0)
    u = mean / np.linalg.norm(mean)
    speeds, heading = {}, {}
    for mag in (1.0, 0.3):
        player = SpritePlayer(model, (2400, 2400), seed=1)
        pilot = Pilot(player, seed=1)
        pos = [player.pos.copy()]
        for _ in range(240):
            pos.append(np.array(player.advance(pilot.want(mag * u)).pos))
        steps = np.diff(np.array(pos[45:]), axis=0)
        speeds[mag] = np.linalg.norm(steps, axis=1).mean()
        total = steps.sum(axis=0)
        heading[mag] = float(total @ u / np.linalg.norm(total))
    assert speeds[0.3] < 0.75 * speeds[1.0], speeds
    assert heading[0.3] > 0.8 and heading[1.0] > 0.8, heading


def test_frames_cut_by_the_picture_edge_are_never_shown(fish):
    frames, masks, _ = fish
    cut = [m.copy() for m in masks]
    for i in (30, 31, 32):  # the subject reaches the right edge in these frames
        cut[i][60, -3:] = True
    clip = extract_sprites(frames, cut, 30.0)
    assert not clip.present[[30, 31, 32]].any() and clip.present[[29, 33]].all()
