"""The incremental analyzer: equals the batch analysis, consistent snapshots, sparse vs dense."""
from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from capture import load_clip
from helpers import real_clip, run_cli
from installation.texture.analysis import TextureParams, analyze_features
from installation.texture.distance import filter_dynamics, pairwise_distances, transition_cost
from installation.texture.features import frame_features
from installation.texture.growing import GrowingCosts
from installation.texture.incremental import IncrementalAnalyzer
from installation.texture.incremental_batch import analyze_incrementally, feed

_FEATURES: dict[str, np.ndarray] = {}



def assert_same_rule(x, y, rel=1e-5):
    """The same jump rule with the same parameters: sigma (the paper's rule) or the selection
    rule's reference (the paper's sigma and rate) and the rate it aimed at."""
    assert (x.sigma is None) == (y.sigma is None)
    if x.sigma is not None:
        assert x.sigma == pytest.approx(y.sigma, rel=rel)
    assert (x.selection is None) == (y.selection is None)
    if x.selection is not None:
        sx, sy = x.selection, y.selection
        assert (sx.reference_sigma, sx.reference_rate, sx.target_rate) == pytest.approx(
            (sy.reference_sigma, sy.reference_rate, sy.target_rate), rel=rel)
        assert sx.reach == sy.reach

def features_of(path) -> np.ndarray:
    key = str(path)
    if key not in _FEATURES:
        _FEATURES[key] = frame_features(load_clip(key).frames)
    return _FEATURES[key]


def assert_same_analysis(a, b):
    """The issue's check: same pruned transitions, P within 1e-4, F within 1e-4 relative."""
    np.testing.assert_array_equal(a.graph.src, b.graph.src)
    np.testing.assert_array_equal(a.graph.dst, b.graph.dst)
    np.testing.assert_array_equal(a.graph.ptr, b.graph.ptr)
    np.testing.assert_allclose(b.graph.prob, a.graph.prob, atol=1e-4)
    np.testing.assert_array_equal(a.graph.recovery, b.graph.recovery)
    fa, fb = a.future.min_cost, b.future.min_cost
    np.testing.assert_array_equal(np.isfinite(fa), np.isfinite(fb))
    fin = np.isfinite(fa)
    np.testing.assert_allclose(fb[fin], fa[fin], rtol=1e-4)
    np.testing.assert_allclose(b.prob, a.prob, atol=1e-4)
    assert_same_rule(b, a)
    assert [(p.src, p.dst) for p in b.primitives] == [(p.src, p.dst) for p in a.primitives]


def assert_snapshot_equals_batch(a, s):
    """The final published snapshot ``s`` against the batch analysis ``a``: the same pruned
    transition set (and recovery), probabilities within 1e-6 (a few float32 ulps: the snapshot
    normalises its own rows), future costs equal to 1e-9 relative (measured: identical), the same
    sigma, the same backward transitions and loops. The issue allows 1e-4 for both."""
    assert s.frames == a.n and s.playable and not s.sparse and s.converged
    g, h = a.graph, s.graph
    np.testing.assert_array_equal(h.src, g.src)
    np.testing.assert_array_equal(h.dst, g.dst)
    np.testing.assert_array_equal(h.ptr, g.ptr)
    np.testing.assert_array_equal(h.recovery, g.recovery)
    np.testing.assert_allclose(h.prob, g.prob, rtol=0, atol=1e-6)
    fin = np.isfinite(a.future.min_cost)
    np.testing.assert_array_equal(np.isfinite(s.min_cost), fin)
    np.testing.assert_allclose(s.min_cost[fin], a.future.min_cost[fin], rtol=1e-9)
    assert s.future is not None and s.future.min_cost is s.min_cost
    assert_same_rule(s, a)
    assert [(p.src, p.dst) for p in s.primitives] == [(p.src, p.dst) for p in a.primitives]
    loops = {lp.length: lp for lp in s.loops}
    assert sorted(loops) == sorted(a.loops)
    for length, lp in a.loops.items():
        assert [(t.src, t.dst) for t in loops[length].transitions] == \
            [(t.src, t.dst) for t in lp.transitions]
        assert loops[length].cost == pytest.approx(lp.cost, rel=1e-4)


def check_incremental_path(x):
    batch = analyze_features(x)
    inc, snap = feed(x)  # background threads, 16 frames a batch, as analyze --incremental
    assert_snapshot_equals_batch(batch, snap)
    # what analyze_incrementally returns is that snapshot's result, not a batch rerun
    res = inc.snapshot_analysis(snap)
    assert res.graph is snap.graph and res.future is snap.future
    assert res.sigma == snap.sigma and res.primitives == list(snap.primitives)
    assert_same_analysis(batch, res)
    assert_same_analysis(batch, analyze_incrementally(x))


@pytest.mark.parametrize("name", ["pendulum", "back_and_forth", "dead_end", "two_pendulums"])
def test_incremental_equals_batch_on_fixtures(fixture_clips, name):
    check_incremental_path(features_of(fixture_clips[name]))


@pytest.mark.parametrize("name", ["tree.avi", "box.mp4"])
def test_incremental_equals_batch_on_real_clips(name):
    check_incremental_path(features_of(real_clip(name)))


def test_an_earlier_snapshot_is_the_analysis_of_its_own_frames_while_more_arrive(fixture_clips):
    """A recording in progress: the live part analyses the snapshot it has while the analyzer
    already holds more frames; that analysis is the batch's of the snapshot's frames."""
    x = features_of(fixture_clips["two_pendulums"])
    k = 150
    with IncrementalAnalyzer(TextureParams(), dense_limit=x.shape[0], max_batch=16) as inc:
        inc.append(x[:k])
        snap = inc.wait()
        inc.append(x[k:])
        inc.wait()
        assert inc.snapshot.frames == x.shape[0] > snap.frames == k
        res = inc.snapshot_analysis(snap)
    assert res.graph is snap.graph and res.distance.shape == (k, k)
    assert_same_analysis(analyze_features(x[:k]), res)


def test_snapshot_analysis_raises_the_batch_errors(fixture_clips):
    x = features_of(fixture_clips["pendulum"])
    inc, snap = feed(x[:15])  # too short for a loop: the snapshot is plain playback
    assert not snap.playable and snap.future is None
    with pytest.raises(ValueError, match="at least"):
        inc.snapshot_analysis(snap)
    with pytest.raises(ValueError, match="sparse mode"):
        feed(x, dense_limit=64)[0].snapshot_analysis()


@pytest.mark.parametrize("taps,gap", [(2, 15), (0, 1), (1, 3), (3, 20)])
def test_costs_grown_in_uneven_batches_equal_the_batch_matrices(fixture_clips, taps, gap):
    x = features_of(fixture_clips["pendulum"])[:150]
    params = TextureParams(taps=taps, min_gap=gap)
    g = GrowingCosts(params, dense_limit=10_000, k=6)
    rng = np.random.default_rng(taps)
    pos = 0
    while pos < len(x):
        b = int(rng.integers(1, 12))
        g.append(x[pos:pos + b])
        pos += b
    n = g.n
    # Both accumulate the Gram in float64 and round D once to float32, so batches of 1..11 rows
    # give the batch's D; the filtered costs may differ in their last float32 bits (sum order).
    tol = 1e-5
    d = pairwise_distances(x)
    c = transition_cost(filter_dynamics(d, taps), gap)
    np.testing.assert_allclose(g.D[:n, :n], d, atol=tol)
    np.testing.assert_array_equal(np.isfinite(g.C[:n, :n]), np.isfinite(c))
    fin = np.isfinite(c)
    np.testing.assert_allclose(g.C[:n, :n][fin], c[fin], atol=tol)
    vals = c[fin & (c > 0)]
    assert g.mean_cost() == pytest.approx(float(vals.mean()), rel=1e-4)
    assert g.mean_step() == pytest.approx(float(np.mean(np.diagonal(d, 1))), rel=1e-4)
    # The sparse tables: each row's k cheapest jumps (successor apart), with true neighbours.
    jumps = c.copy()
    jumps[np.arange(n - 1), np.arange(1, n)] = np.inf
    for i in range(n):
        want = np.sort(jumps[i][np.isfinite(jumps[i])])[:6]
        got = np.sort(g.cand.val[i][np.isfinite(g.cand.val[i])])
        np.testing.assert_allclose(got, want, atol=tol)
        for s, j in enumerate(g.cand.dst[i]):
            if j < 0:
                continue
            left = c[i, j - 1] if j > 0 else np.inf
            right = c[i, j + 1] if j + 1 < n else np.inf
            for want_v, got_v in ((left, g.cand.extra[0][i, s]), (right, g.cand.extra[1][i, s])):
                assert np.isinf(want_v) == np.isinf(got_v), (i, j)
                if np.isfinite(want_v):
                    assert abs(want_v - got_v) < tol


def test_every_snapshot_equals_the_batch_of_its_frames(fixture_clips):
    """The N-dependent parts (the dead end, filter windows near the end, sigma, the backward
    check) follow the clip's length: each snapshot is the batch analysis of its frames."""
    x = features_of(fixture_clips["pendulum"])
    inc = IncrementalAnalyzer(TextureParams(), background=False)
    prev = 0
    for n in (60, 61, 62, 80, 81, 120, 121, 180):
        inc.append(x[prev:n])
        prev = n
        s = inc.refresh()
        a = analyze_features(x[:n])
        assert s.frames == n and s.playable
        assert s.graph.row(n - 1)[0].size == 0 and np.isinf(s.min_cost[n - 1])  # the dead end
        np.testing.assert_array_equal(s.graph.src, a.graph.src)
        np.testing.assert_array_equal(s.graph.dst, a.graph.dst)
        np.testing.assert_allclose(s.graph.prob, a.graph.prob, atol=1e-4)
        fin = np.isfinite(a.future.min_cost)
        np.testing.assert_array_equal(np.isfinite(s.min_cost), fin)
        np.testing.assert_allclose(s.min_cost[fin], a.future.min_cost[fin], rtol=1e-4)
        assert_same_rule(s, a)
    assert inc.refresh().graph.row(120)[0].size > 0  # once the last frame, no more a dead end


def snapshot_is_consistent(s):
    g = s.graph
    assert g.n == s.frames == s.min_cost.size == g.recovery.size
    assert g.ptr.size == g.n + 1 and g.ptr[0] == 0 and g.ptr[-1] == g.src.size == g.dst.size
    assert np.all(np.diff(g.ptr) >= 0)
    np.testing.assert_array_equal(g.src, np.repeat(np.arange(g.n), np.diff(g.ptr)))
    assert np.all((g.dst >= 0) & (g.dst < s.frames))
    assert np.all(g.recovery < s.frames)
    rows = np.diff(g.ptr) > 0
    sums = np.add.reduceat(g.prob.astype(np.float64), g.ptr[:-1][rows]) if rows.any() else []
    np.testing.assert_allclose(sums, 1.0, atol=1e-5)
    assert not g.dst.flags.writeable and not g.prob.flags.writeable


@pytest.mark.parametrize("dense_limit", [10_000, 120])
def test_snapshots_are_consistent_under_a_concurrent_player(fixture_clips, dense_limit):
    from installation.texture.player import RandomPlayer
    x = features_of(fixture_clips["two_pendulums"])
    seen, errors = [], []
    done = threading.Event()

    def player(inc):
        rp = None
        try:
            while not done.is_set() or (rp is None):
                time.sleep(0.001)  # a player steps at its frame rate: it must not hog the GIL
                s = inc.snapshot
                if s is None:
                    continue
                if not seen or seen[-1] is not s:
                    snapshot_is_consistent(s)
                    seen.append(s)
                    rp = rp or RandomPlayer(s.graph, seed=1)
                    rp.graph = s.graph  # the swap a player does between frames
                for _ in range(20):
                    f, _ = rp.step()
                    assert 0 <= f < s.frames
        except BaseException as exc:  # noqa: BLE001  (reported below)
            errors.append(exc)

    with IncrementalAnalyzer(TextureParams(), dense_limit=dense_limit, max_batch=8) as inc:
        t = threading.Thread(target=player, args=(inc,), daemon=True)
        t.start()
        try:
            for k in range(len(x)):
                inc.append(x[k])  # one frame at a time, as from a camera
            last = inc.wait(timeout=300)  # a hang guard: at load 20 this took over 60 s
        finally:  # a failure here must not leave the player running through later tests
            done.set()
            t.join(timeout=30)
    assert not errors, errors[0]
    assert last.frames == len(x) and last.playable
    frames = [s.frames for s in seen]
    assert frames == sorted(frames) and len(seen) >= 2
    assert inc.time_to_playable is not None and inc.time_to_playable >= 0
    delays = inc.delays()
    assert delays.size == len(x) and np.all(delays >= 0)
    assert last.sparse == (dense_limit < len(x))


@pytest.mark.parametrize("name", ["pendulum", "back_and_forth", "two_pendulums"])
def test_sparse_agrees_with_dense_on_the_pruned_set(fixture_clips, name):
    x = features_of(fixture_clips[name])
    snaps = {}
    for limit in (10_000, 0):
        inc = IncrementalAnalyzer(TextureParams(), dense_limit=limit, background=False)
        for lo in range(0, len(x), 16):
            inc.append(x[lo:lo + 16])
        snaps[limit] = inc.wait()
    dense, sparse = snaps[10_000], snaps[0]
    assert sparse.sparse and not dense.sparse
    assert sparse.playable and dense.playable
    pairs = lambda s: set(zip(s.graph.src.tolist(), s.graph.dst.tolist()))  # noqa: E731
    pd, ps = pairs(dense), pairs(sparse)
    assert len(pd ^ ps) <= 0.01 * len(pd), (len(pd), len(pd - ps), len(ps - pd))
    # where both keep a row alike, its probabilities agree
    same_rows = [i for i in range(dense.frames)
                 if np.array_equal(dense.graph.row(i)[0], sparse.graph.row(i)[0])]
    assert len(same_rows) >= 0.98 * dense.frames
    for i in same_rows:
        np.testing.assert_allclose(sparse.graph.row(i)[1], dense.graph.row(i)[1], atol=1e-4)
    fin = np.isfinite(dense.min_cost)
    np.testing.assert_array_equal(np.isfinite(sparse.min_cost), fin)
    assert np.all(sparse.min_cost[fin] >= dense.min_cost[fin] * (1 - 1e-9))
    np.testing.assert_allclose(sparse.min_cost[fin], dense.min_cost[fin], rtol=1e-4)
    assert_same_rule(sparse, dense, rel=1e-6)  # sparse keeps C^p: its C is (C^p)^(1/p)


def test_sparse_memory_grows_linearly():
    rng = np.random.default_rng(0)
    sizes = {}
    inc = IncrementalAnalyzer(TextureParams(), dense_limit=64, background=False)
    for n in (400, 800):
        while inc.frames < n:
            inc.append(rng.random((50, 64), dtype=np.float32))
        sizes[n] = inc.nbytes
    assert inc.sparse
    assert sizes[800] < 2.2 * sizes[400]


def test_not_playable_before_a_loop_exists(fixture_clips):
    x = features_of(fixture_clips["pendulum"])
    inc = IncrementalAnalyzer(TextureParams(), background=False)
    inc.append(x[:10])
    s = inc.refresh()
    assert not s.playable and s.frames == 10
    np.testing.assert_array_equal(s.graph.dst, np.arange(1, 10))  # plain playback
    assert s.graph.recovery[9] == 0
    assert inc.time_to_playable is None


def test_a_refresh_still_solving_ends_when_the_analyzer_closes(fixture_clips, monkeypatch):
    """close() does not wait for the selection of a refresh in flight (on a loaded PC a
    shutdown had waited seconds for it): the refresh ends at its next stage, unpublished."""
    import installation.texture.snapshot as snapshot_module
    real = snapshot_module.transition_graph
    solving, released = threading.Event(), threading.Event()

    def endless(*args):  # a selection that takes as long as it is let, ticking between stages
        solving.set()
        tick = args[6] if len(args) > 6 else (lambda: None)
        while not released.wait(0.01):
            tick()
        return real(*args)

    monkeypatch.setattr(snapshot_module, "transition_graph", endless)
    inc = IncrementalAnalyzer(TextureParams())
    inc.append(features_of(fixture_clips["pendulum"]))
    assert solving.wait(300)
    closer = threading.Thread(target=inc.close, daemon=True)
    closer.start()
    closer.join(60)
    ended = not closer.is_alive()
    released.set()  # the old code's close returns only now
    closer.join()
    assert ended, "close() waited for the refresh in flight"
    assert inc._error is None  # noqa: SLF001 - ending early is not a failure


def test_cli_incremental_prints_the_batch_output(fixture_clips):
    clip = str(fixture_clips["pendulum"])
    outs = []
    for extra in ((), ("--incremental",)):
        res = run_cli("analyze", clip, "--json", *extra)
        assert res.returncode == 0, res.stderr
        outs.append(json.loads(res.stdout))
    batch, inc = outs
    for key in ("frames", "feature_size", "kept_transitions", "kept_jumps", "tolerance"):
        assert inc[key] == batch[key], key
    assert inc["sigma"] == batch["sigma"] is None  # the selection rule chose both graphs
    numbers = ("reference_sigma", "reference_rate", "target_rate", "variety_missed")
    assert [inc["selection"][k] for k in numbers] == pytest.approx(
        [batch["selection"][k] for k in numbers], rel=1e-5, abs=1e-9)
    assert inc["selection"]["reach"] == batch["selection"]["reach"]
    assert [(t["from"], t["to"]) for t in inc["best_backward"]] == \
        [(t["from"], t["to"]) for t in batch["best_backward"]]
    assert ([lp["length"] for lp in inc["best_loops"]]
            == [lp["length"] for lp in batch["best_loops"]])
    for a, b in zip(inc["best_loops"], batch["best_loops"]):
        assert a["cost"] == pytest.approx(b["cost"], rel=1e-4)
