"""The video-texture method on clips with a known answer: these fail if the method is wrong."""
from __future__ import annotations

import numpy as np

from capture import load_clip
from installation.texture.analysis import TextureParams, analyze_features, with_penalty
from installation.texture.control import mean_cost, range_penalty
from installation.texture.features import frame_features
from installation.texture.loops import schedule
from installation.texture.player import LoopPlayer, RandomPlayer, synthesize


def analyse(path, **params):
    feats = frame_features(load_clip(str(path)).frames)
    return analyze_features(feats, TextureParams(**params))


def play(a, frames, seed=0):
    return synthesize(RandomPlayer(a.graph, seed=seed, min_cost=a.future.min_cost), frames, 0,
                      a.n)


def test_pendulum_loops_are_multiples_of_the_period(fixture_clips, truth):
    period = truth["pendulum"]["period"]
    a = analyse(fixture_clips["pendulum"])
    best = a.best_loops(5)
    assert best, "no loop found"
    for lp in best:
        assert lp.length % period == 0, f"loop of {lp.length} frames, period {period}"
    for prim in a.best_backward(10):
        assert prim.length % period == 0


def test_pendulum_jumps_land_on_the_same_phase(fixture_clips, truth):
    period = truth["pendulum"]["period"]
    seq = play(analyse(fixture_clips["pendulum"]), 2000)
    assert len(seq.jumps) > 20
    for _, i, j in seq.jumps:
        offset = (i + 1 - j) % period
        assert min(offset, period - offset) <= 1, f"jump {i}->{j} changes phase"


def direction_flips(a, direction, seed=0):
    seq = play(a, 3000, seed)
    jumps = np.array([(i, j) for _, i, j in seq.jumps])
    expected = direction[np.minimum(jumps[:, 0] + 1, len(direction) - 1)]
    return np.count_nonzero(expected != direction[jumps[:, 1]]), len(jumps)


def test_dynamics_filter_keeps_the_direction_of_motion(fixture_clips, truth):
    direction = np.array(truth["back_and_forth"]["direction"])
    flips, jumps = direction_flips(analyse(fixture_clips["back_and_forth"], jump_rate=1.0),
                                   direction)
    assert jumps > 50
    assert flips <= 0.01 * jumps, f"{flips} of {jumps} jumps reverse the motion"
    # Without the filter the same clip reverses all the time: the filter is what matters.
    flips0, jumps0 = direction_flips(analyse(fixture_clips["back_and_forth"], taps=0,
                                             jump_rate=1.0), direction)
    assert flips0 >= 0.2 * jumps0, f"only {flips0} of {jumps0} reversals with --taps 0"


def test_dead_end_is_avoided(fixture_clips, truth):
    a = analyse(fixture_clips["dead_end"])
    start = truth["dead_end"]["irreversible_from"]
    assert np.isinf(a.future.min_cost[-1]), "the last frame must be a dead end"
    frames = np.array(play(a, 100_000, seed=5).frames)
    assert np.count_nonzero(frames[1:] == frames[:-1]) == 0, "picture froze"
    assert len(np.unique(frames)) > 50, "stuck in a few frames"
    assert np.mean(frames >= start) < 0.002, "too much time in the irreversible part"


def test_target_range_is_reached_and_kept(fixture_clips):
    base = analyse(fixture_clips["pendulum"])
    lo, hi = 150, 200
    ctrl = with_penalty(base, range_penalty(base.n, lo, hi, 4.0, mean_cost(base.cost_p)))
    frames = np.array(play(ctrl, 3000, seed=2).frames)
    inside = (frames >= lo) & (frames <= hi)
    assert not inside[:1].all()  # it starts outside, at frame 0
    assert inside[200:].mean() > 0.97, inside[200:].mean()
    free = np.array(play(base, 3000, seed=2).frames)
    assert ((free >= lo) & (free <= hi))[200:].mean() < 0.5  # the term is what does it


def test_a_fade_out_of_the_target_range_stays_inside_it(fixture_clips):
    """With crossfades, the old sequence runs on past each jump: from the range's end that
    would show frames after it. ``within`` holds the fade at the range's last frame."""
    base = analyse(fixture_clips["pendulum"])
    lo, hi = 150, 185
    ctrl = with_penalty(base, range_penalty(base.n, lo, hi, 4.0, mean_cost(base.cost_p)))

    def drawn(within):
        steps = synthesize(RandomPlayer(ctrl.graph, seed=2, min_cost=ctrl.future.min_cost),
                           3000, 4, ctrl.n, within=within).steps[400:]
        return np.array([(s.a, s.b) for s in steps])

    assert drawn(None).max() > hi  # the defect: fades leave the range
    held = drawn((lo, hi))
    assert held.max() <= hi and held.min() >= lo


def test_no_frozen_frames_or_tiny_loops_by_default(fixture_clips):
    a = analyse(fixture_clips["back_and_forth"])
    jumps = a.graph.dst != a.graph.src + 1
    gap = np.abs(a.graph.dst[jumps].astype(int) - (a.graph.src[jumps] + 1))
    assert gap.min() >= a.params.min_gap


def test_probabilities_are_normalised_and_successor_kept(fixture_clips):
    a = analyse(fixture_clips["pendulum"])
    g = a.graph
    sums = np.add.reduceat(g.prob, g.ptr[:-1][np.diff(g.ptr) > 0])
    np.testing.assert_allclose(sums, 1.0, atol=1e-5)
    for i in range(a.n - 1):
        dst, prob = g.row(i)
        if a.prob[i, i + 1] > 0:
            assert i + 1 in dst


def test_compound_loop_schedule_plays_continuously(fixture_clips):
    a = analyse(fixture_clips["two_pendulums"], max_loop_length=300)
    jumps_used = 0
    for lp in a.best_loops(6):
        frames = schedule(lp)
        assert len(frames) == lp.length
        taken = []
        cyc = frames + frames[:1]
        for x, y in zip(cyc[:-1], cyc[1:]):
            if y != x + 1:
                taken.append((x, y))
        assert sorted(taken) == sorted((t.src, t.dst) for t in lp.transitions)
        jumps_used += len(taken)
    assert jumps_used > 6, "no compound loop with several transitions was tested"


def test_loop_player_repeats_the_schedule():
    player = LoopPlayer([5, 6, 7, 2, 3, 4])
    out = [player.step() for _ in range(12)]
    assert [f for f, _ in out] == [6, 7, 2, 3, 4, 5] * 2
    assert [j for _, j in out][:4] == [False, False, True, False]  # 7 -> 2 is the jump
