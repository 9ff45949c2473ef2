"""Texture quality: the jump rate asked for is the rate played where the clip's good jumps allow
it, its jumps are less visible than the paper's at the same rate, and closed groups of frames
get finite future costs in sparse mode."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from capture import load_clip
from installation.texture.analysis import TextureParams, analyze_features
from installation.texture.features import frame_features
from installation.texture.incremental import IncrementalAnalyzer
from installation.texture.paper import paper_graph
from installation.texture.player import RandomPlayer, synthesize
from installation.texture.rate import jump_rate_per_frame
from installation.texture.selection import GOOD_JUMP
from installation.texture.visibility import Visibility

ROOT = Path(__file__).resolve().parents[1]


def analysed(path, **params):
    clip = load_clip(str(path))
    return clip, analyze_features(frame_features(clip.frames),
                                  TextureParams(fps=clip.fps, **params))


def played_rate(a, frames=12000, seed=3):
    seq = synthesize(RandomPlayer(a.graph, seed=seed, min_cost=a.future.min_cost), frames, 0,
                     a.n)
    return len(seq.jumps) / frames * a.params.fps


@pytest.mark.parametrize("name,rate", [("pendulum", 0.5), ("back_and_forth", 1.0),
                                       ("two_pendulums", 0.25)])
def test_rate_is_honoured_on_fixtures(fixture_clips, name, rate):
    _, a = analysed(fixture_clips[name], jump_rate=rate)
    assert a.jump_rate == pytest.approx(rate, rel=0.25)
    assert played_rate(a) == pytest.approx(rate, rel=0.25)


def test_rate_is_honoured_on_the_real_tree_clip():
    _, a = analysed(ROOT / "fixtures" / "real" / "tree.avi", jump_rate=1.0)
    assert a.jump_rate == pytest.approx(1.0, rel=0.25)
    assert played_rate(a) == pytest.approx(1.0, rel=0.25)


def test_a_clip_whose_good_jumps_are_short_loops_jumps_more_rather_than_badly():
    """box: every jump under two frame steps lies in short loops of about 16 frames, so 0.5
    jumps/s is only to be had with cuts. The texture keeps its good jumps (and says what rate
    they give), where forcing the rate would show a cut every two seconds."""
    clip, a = analysed(ROOT / "fixtures" / "real" / "box.mp4", jump_rate=0.5)
    vis = Visibility(clip.frames)
    assert a.jump_rate > 1.0
    assert played_rate(a) == pytest.approx(a.jump_rate, rel=0.25)
    assert vis.expected(a.graph, int(np.argmin(a.future.min_cost))) < 0.6 * GOOD_JUMP


def expected_visibility_against_the_paper(path, rate):
    """The expected mean visibility of the jumps random play takes (exact, from the chain's
    stationary flows) for the texture and for the paper's P ~ exp(-F / sigma) with sigma
    searched to the texture's own rate (which the paper reaches within 10%)."""
    clip, a = analysed(path, jump_rate=rate)
    vis = Visibility(clip.frames)
    fallback = int(np.argmin(a.future.min_cost))
    paper = paper_graph(a, a.jump_rate / a.params.fps)
    assert jump_rate_per_frame(paper, fallback=fallback) * a.params.fps == \
        pytest.approx(a.jump_rate, rel=0.1)
    return vis.expected(a.graph, fallback), vis.expected(paper, fallback)


@pytest.mark.parametrize("name,rate,ratio", [("tree.avi", 1.0, 0.92), ("tree.avi", 0.599, 1.0),
                                            ("box.mp4", 0.5, 1.0)])
def test_jumps_are_less_visible_than_the_papers_on_real_clips(name, rate, ratio):
    """tree at 1 jump/s has a choice of jumps and the texture takes the better ones; at 0.6/s
    its one good loop (26 -> 2) jumps 0.1% more often than asked, which still reaches the
    rate: a worse jump is not taken for an exact figure. box's good jumps are one short loop,
    which both rules end up playing: never worse there."""
    ours, theirs = expected_visibility_against_the_paper(ROOT / "fixtures" / "real" / name, rate)
    assert ours <= ratio * theirs, f"{name}: {ours:.3f} against the paper's {theirs:.3f}"


@pytest.mark.parametrize("rate", [0.25, 1.0])
def test_with_many_good_jumps_the_texture_takes_the_best(fixture_clips, rate):
    """two pendulums of unrelated periods: jumps good for both are few among many that suit
    only one. Sampling exp(-F / sigma) at a rate takes the mediocre ones too."""
    ours, theirs = expected_visibility_against_the_paper(fixture_clips["two_pendulums"], rate)
    assert ours < 0.75 * theirs, f"{ours:.3f} against the paper's {theirs:.3f}"


def test_computed_rate_matches_simulated_play(fixture_clips):
    """The exact stationary rate against a long seeded simulation of the same graph."""
    _, a = analysed(fixture_clips["dead_end"], jump_rate=0, sigma_multiple=0.1)
    expected = jump_rate_per_frame(a.graph, fallback=int(np.argmin(a.future.min_cost)))
    assert played_rate(a, frames=40000) / a.params.fps == pytest.approx(expected, rel=0.05)


def two_scenes(n=600, dim=48, period=30, seed=0):
    """Two unlike scenes of n/2 frames each, each a noisy periodic motion: every frame has a
    finite loop inside its own scene and none towards the other. The cheapest backward jump
    lies in the first, so the initial policy plays the second into the dead end."""
    rng = np.random.default_rng(seed)
    t = np.arange(n // 2)
    basis = rng.normal(size=(2, 2, dim))
    out = []
    for s in range(2):
        phase = 2 * np.pi * t / period
        x = (np.cos(phase)[:, None] * basis[s, 0] + np.sin(phase)[:, None] * basis[s, 1]
             + 20.0 * s)
        out.append(x + (0.01, 0.05)[s] * rng.normal(size=x.shape))  # the first is cheaper
    return np.concatenate(out).astype(np.float32)


def test_a_closed_group_gets_finite_costs_in_sparse_mode():
    feats = two_scenes()
    inc = IncrementalAnalyzer(TextureParams(jump_rate=0), dense_limit=0, background=False)
    inc.append(feats)
    snap = inc.refresh()
    assert snap.sparse and snap.playable
    assert np.all(np.isfinite(snap.min_cost[:-20])), \
        f"{np.count_nonzero(~np.isfinite(snap.min_cost))} frames keep an infinite cost"
