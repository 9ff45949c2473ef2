"""Texture quality: the jump rate asked for is the rate played, and closed groups of frames get
finite future costs in sparse mode."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from capture import load_clip
from installation.texture.analysis import TextureParams, analyze_features
from installation.texture.features import frame_features
from installation.texture.incremental import IncrementalAnalyzer
from installation.texture.player import RandomPlayer, synthesize
from installation.texture.rate import jump_rate_per_frame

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


@pytest.mark.parametrize("rate", [0.5, 1.0])
def test_rate_is_honoured_on_the_real_box_clip(rate):
    _, a = analysed(ROOT / "fixtures" / "real" / "box.mp4", jump_rate=rate)
    assert a.jump_rate == pytest.approx(rate, rel=0.25)
    assert played_rate(a) == pytest.approx(rate, rel=0.25)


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
