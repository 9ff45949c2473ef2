"""A held stick keeps the texture's variety (issue 23, clause 6) where the clip has few good
jumps: on a generated clip with a second, unrelated motion and on the real box.mp4; and the two
pieces that make it work, on hand-made data with a known answer."""
from __future__ import annotations

import numpy as np
import pytest

from capture import load_clip
from helpers import ROOT, run_cli
from installation.texture.analysis import TextureParams, analyze_features
from installation.texture.features import frame_features
from installation.texture.player import RandomPlayer, held_play
from installation.texture.probabilities import TransitionGraph
from installation.texture.steered_selection import (
    cannot_follow,
    merge_rows,
    run_entries,
    spread_sources,
)
from installation.texture.steering import SteeringTables, moving_along
from installation.texture.variety import shortest_period
from installation.texture.velocity import frame_velocities
from scenes import shuttle, two_shuttles


def graph_of(n: int, rows: dict[int, list[tuple[int, float]]], dwell: int = 0):
    """A graph where frame i goes as ``rows[i]`` says and plays on elsewhere (the last frame
    recovers to 0)."""
    src, dst, prob = [], [], []
    for i in range(n):
        for j, p in rows.get(i, [(i + 1, 1.0)] if i + 1 < n else []):
            src.append(i)
            dst.append(j)
            prob.append(p)
    ptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=ptr[1:])
    recovery = np.full(n, -1, np.int32)
    recovery[ptr[1:] == ptr[:-1]] = 0
    return TransitionGraph(n=n, src=np.array(src, np.int32), dst=np.array(dst, np.int32),
                           prob=np.array(prob, np.float32), ptr=ptr, recovery=recovery,
                           dwell=dwell)


def test_sources_are_kept_a_dwell_apart_and_run_ends_always():
    # sources 10..19, each jumping back 14 frames, best (lowest weight) at 15; 19 ends a run
    s = np.arange(10, 20)
    d = s - 14 + 20
    w = np.abs(s - 15).astype(float)
    ks, _, _ = spread_sources(s, d, w, 4, np.isin(np.arange(40), [19]))
    assert ks.tolist() == [11, 15, 19]  # 19 (a run end), then 15 (the best), then 11


def test_run_entries_land_at_the_start_of_each_run():
    """Two runs asked for, 10..29 and 50..69, on a visibility that is flat (every jump 2
    steps) but for frame 13, a little cheaper, and 52, a hair dearer than the best: each
    source enters each run at its first frame within a tenth of a step of the best, at least
    a dwell (5) before the run ends; nothing over the limit."""
    n, dwell = 80, 5
    score = np.full((n, n), 2.0)
    score[:, 13] = 1.5
    score[:, 50] = 2.05
    inside = ((np.arange(n) >= 10) & (np.arange(n) < 30)) | ((np.arange(n) >= 50)
                                                             & (np.arange(n) < 70))
    end = np.where(inside, np.where(np.arange(n) < 40, 29, 69), -1)
    s, d, w = run_entries(score, inside, end, 1.0, dwell, 3.0)
    assert set(np.unique(d).tolist()) == {13, 50}
    assert np.all((d == 13) == (w == 1.5))
    assert s.size == 2 * inside.sum() - 1  # every source into both runs but 12 -> 13 (a step)
    assert run_entries(score, inside, end, 1.0, dwell, 1.0)[0].size == 0


def test_a_clip_follows_where_two_runs_outlast_the_dwell():
    runs = np.zeros(40, bool)
    runs[2:7] = runs[20:24] = True  # 5 and 4 frames, dwell 4: one run longer than the dwell
    assert cannot_follow(runs, 4)
    runs[30:36] = True
    assert not cannot_follow(runs, 4)
    assert cannot_follow(np.zeros(40, bool), 4)


def test_play_outside_the_shown_frames_is_led_in_not_held_by_the_tables_own_loop():
    """The control table loops 0..10 for good (10 -> 0) and only frame 12 jumps into the
    shown frames 20..35 (which loop among themselves): merged, play from 0 reaches them and
    stays, even with a dwell after each landing."""
    n, dwell = 40, 3
    table = graph_of(n, {10: [(0, 1.0)], 12: [(22, 1.0)], 39: [(0, 1.0)]}, dwell)
    lp = graph_of(n, {35: [(20, 0.5), (24, 0.5)]}, dwell)
    shown = (np.arange(n) >= 20) & (np.arange(n) <= 35)
    score = np.ones((n, n))
    player = RandomPlayer(merge_rows(lp, table, shown, score), seed=0)
    seq = [player.step()[0] for _ in range(300)]
    assert all(shown[f] for f in seq[100:])
    trapped = RandomPlayer(table, seed=0)
    assert not any(shown[trapped.step()[0]] for _ in range(300))  # the table alone never gets
    # there: the test would fail without the lead-in


def top_share(jumps) -> float:
    _, counts = np.unique(np.array(jumps), axis=0, return_counts=True)
    return float(counts.max() / counts.sum())


def test_a_stick_asks_for_the_frames_that_slow_down_to_turn():
    """Two shuttles: the frames asked for held right (left) are the frames that truly move
    that way, but for the turning frame itself. Before, a frame under a quarter of the median
    speed counted as moving neither way unless both its moving neighbours went the held way,
    so the last and first frames of every run were lost: 234 of 283 right, 234 of 293 left."""
    frames, direction = two_shuttles()
    velocity = frame_velocities(frames)
    for side in (1, -1):
        asked = moving_along(velocity, (float(side), 0.0))
        members = direction == side
        assert (asked & members).sum() >= 0.93 * members.sum()
        assert (asked & ~members).sum() <= 0.02 * members.sum()


def test_a_held_stick_shows_most_of_a_clip_with_two_unrelated_motions():
    """A disc going left and right and another up and down on an unrelated period: held
    either way for 6,000 frames, at least 0.9 of the steps move that way (the true
    direction), at least 0.9 of the frames moving that way are shown (before: 0.73 right,
    0.80 left, of free play's 0.94 and 1.00: the tables did not ask for the frames slowing
    down to turn), and no jump takes more than 0.3 of the jumps."""
    frames, direction = two_shuttles()
    analysis = analyze_features(frame_features(frames))
    tables = SteeringTables(analysis, velocity=frame_velocities(frames))
    for side in (1, -1):
        shown, jumps = held_play(tables, (float(side), 0.0), 6000)
        members = direction == side
        assert (direction[shown] == side).mean() >= 0.9
        assert np.unique(shown[members[shown]]).size >= 0.9 * members.sum()
        assert top_share(jumps) <= 0.3
        assert shortest_period(shown) == 0


@pytest.fixture(scope="module")
def box():
    clip = load_clip(str(ROOT / "fixtures" / "real" / "box.mp4"))
    analysis = analyze_features(frame_features(clip.frames), TextureParams(fps=clip.fps))
    velocity = frame_velocities(clip.frames)
    return SteeringTables(analysis, velocity=velocity), velocity


@pytest.mark.parametrize("seed", [0, 1])
def test_box_held_right_is_no_loop(box, seed):
    """box.mp4 held right for 1,200 frames (issue 23: before, the second half was one
    17-frame loop, 217 -> 201 every time): it follows the stick and never repeats."""
    tables, velocity = box
    shown, jumps = held_play(tables, (1.0, 0.0), 1200, seed)
    assert moving_along(velocity, (1.0, 0.0))[shown].mean() >= 0.9
    assert shortest_period(shown) == 0
    assert np.unique(shown).size >= 30
    assert len({tuple(j) for j in jumps}) >= 4


def test_a_held_stick_shows_the_whole_of_each_run_of_a_shuttle():
    """The shuttling disc (generated, true directions), held either way for 6,000 frames:
    before, play looped near where the runs end (coverage of the frames moving that way 0.23
    right, 0.30 left; free play 0.94, 0.88; then 0.88 and 0.82, the frames slowing down to
    turn not asked for). Now it follows on 0.9 of the steps, shows at least 0.85 of them and
    never repeats."""
    frames, direction = shuttle()
    analysis = analyze_features(frame_features(frames))
    tables = SteeringTables(analysis, velocity=frame_velocities(frames))
    for side in (1, -1):
        shown, jumps = held_play(tables, (float(side), 0.0), 6000)
        members = direction == side
        assert (direction[shown] == side).mean() >= 0.9
        assert np.unique(shown[members[shown]]).size >= 0.85 * members.sum()
        assert shortest_period(shown) == 0
        assert top_share(jumps) <= 0.3


def test_tree_cannot_follow_says_so_and_does_not_loop():
    """tree.avi's frames moving right come in runs of at most 4 frames (the dwell), its
    left-moving ones with one longer run: a held stick cannot be followed either way.
    Before, the control table played a 10- or 11-frame loop for good; now the tables say so
    (one line, naming the directions) and play freely: never periodic."""
    clip = load_clip(str(ROOT / "fixtures" / "real" / "tree.avi"))
    analysis = analyze_features(frame_features(clip.frames), TextureParams(fps=clip.fps))
    tables = SteeringTables(analysis, velocity=frame_velocities(clip.frames))
    assert len(tables.notes) == 1  # one line for every way it cannot follow
    ways = tables.notes[0].split("held at ")[1].split(" degrees")[0].split(", ")
    assert {"0", "180"} <= set(ways)
    for side in (1, -1):
        shown, _ = held_play(tables, (float(side), 0.0), 1200)
        assert shortest_period(shown) == 0
        assert np.unique(shown).size >= 20


def test_synth_steered_by_direction_says_once_which_ways_tree_cannot_follow(tmp_path):
    """synth with a stick on tree.avi: one warning line naming the ways, then the run."""
    stream = ROOT / "fixtures" / "controllers" / "ds4_right_left.jsonl"
    res = run_cli("synth", str(ROOT / "fixtures" / "real" / "tree.avi"), "--frames", "120",
                  "--controller", f"replay:{stream}", "--control", "direction",
                  "--sequence-out", str(tmp_path / "s.json"))
    assert res.returncode == 0, res.stderr
    lines = [line for line in res.stderr.splitlines() if "cannot follow a stick" in line]
    assert len(lines) == 1 and lines[0].startswith("warning: ") and "0, " in lines[0]
    assert (tmp_path / "s.json").exists()
