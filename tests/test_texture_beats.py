"""Jumps on the beat: a replayed 120 bpm beat stream (a little jitter, heard as it happens, so
the first beats are caught late and later ones from the predicted period) drives random play.
Of the beats where a good jump lies within 3 frames, at least 80% carry a jump within 1 frame;
no jump falls between beats unless the graph forced it (a row without its successor)."""
from __future__ import annotations

import numpy as np
import pytest

from capture import load_clip
from installation.texture.analysis import TextureParams, analyze_features
from installation.texture.beat_play import GOOD_JUMP, REACH, BeatClock, BeatGate
from installation.texture.features import frame_features
from installation.texture.player import RandomPlayer, SteeredPlayer, synthesize
from installation.texture.steering import SteeringTables

FPS = 30.0
FRAMES = 1200  # 40 s


def beat_stream(bpm: float = 120.0, first: float = 0.37, count: int = 200) -> list[float]:
    """Beat times in seconds, each off its grid by up to 8 ms (a drummer, a lagging network)."""
    return [first + k * 60.0 / bpm + 0.004 * ((k * 7) % 5 - 2) for k in range(count)]


def play_to_beats(player, gate: BeatGate, n: int, beats: list[float]):
    pending = list(beats)

    def before(t: int) -> None:  # output frame t is chosen next; beats heard by then are marked
        gate.clock.frame = t
        while pending and pending[0] <= t / FPS:
            gate.clock.mark(pending.pop(0) * FPS)

    return synthesize(player, FRAMES, 0, n, before_step=before)


def beat_report(seq, analysis, gate: BeatGate, beats: list[float]):
    """(beats with a good jump in reach, of those carrying a jump within 1 frame, jumps off the
    beats, of those forced by the graph)."""
    g = analysis.graph
    has_next = np.zeros(g.n, bool)
    has_next[g.src[g.dst == g.src + 1]] = True
    rows = gate.jumps().rows
    shown = [s.a for s in seq.steps]  # crossfade 0: a is what each output frame shows
    landings = [t for t, _, _ in seq.jumps]
    frames = [round(b * FPS) for b in beats if round(b * FPS) + REACH < FRAMES]
    reachable = [b for b in frames
                 if any(rows[shown[land - 1]] for land in range(max(1, b - REACH), b + REACH + 1))]
    hit = [b for b in reachable if any(abs(land - b) <= 1 for land in landings)]
    off = [(t, a) for t, a, _ in seq.jumps if min(abs(t - b) for b in frames) > REACH]
    forced = [(t, a) for t, a in off if not has_next[a]]
    return reachable, hit, off, forced


@pytest.fixture(scope="module")
def analyses(fixture_clips):
    out = {}
    for name in ("back_and_forth", "dead_end"):
        clip = load_clip(str(fixture_clips[name]))
        out[name] = analyze_features(frame_features(clip.frames), TextureParams())
    return out


@pytest.mark.parametrize("name", ["back_and_forth", "dead_end"])
def test_random_play_jumps_on_the_beat(analyses, name):
    a = analyses[name]
    beats = beat_stream()
    gate = BeatGate(BeatClock(), a)
    player = RandomPlayer(a.graph, seed=5, min_cost=a.future.min_cost)
    player.beat = gate
    seq = play_to_beats(player, gate, a.n, beats)
    reachable, hit, off, forced = beat_report(seq, a, gate, beats)
    assert len(reachable) >= 40  # most beats of 40 s at 120 bpm: the test measures something
    assert len(hit) >= 0.8 * len(reachable), (len(hit), len(reachable))
    assert off == forced  # between beats only the jumps the dead ends force
    step = float(np.mean(np.diagonal(a.distance, 1)))
    on_beat = [(f, to) for t, f, to in seq.jumps if (t, f) not in off]
    assert on_beat and all(a.cost[f, to] <= GOOD_JUMP * step for f, to in on_beat)


def test_good_rows_are_cheap_jumps_that_keep_the_future(analyses):
    """The rows beat mode may jump from hold a jump under the visibility limit, measured here
    on C and the future cost directly, and none lands past the dead end of dead_end."""
    a = analyses["dead_end"]
    jumps = BeatGate(BeatClock(), a).jumps()
    step = float(np.mean(np.diagonal(a.distance, 1)))
    for i in np.flatnonzero(jumps.rows):
        dst, chance = jumps.of(int(i))
        assert dst.size and np.all(dst != i + 1) and chance.max() == 1.0
        assert np.all(a.cost[i, dst] <= GOOD_JUMP * step)
    doomed = np.flatnonzero(a.future.min_cost > 100 * np.median(a.future.min_cost))
    assert doomed.size  # the clip does have a stretch that only runs into its end
    assert not jumps.good[:, doomed][~np.isin(np.arange(a.n), doomed)].any()


def test_no_beats_no_jumps_but_the_forced(analyses):
    a = analyses["back_and_forth"]
    gate = BeatGate(BeatClock(), a)
    player = RandomPlayer(a.graph, seed=5, min_cost=a.future.min_cost)
    player.beat = gate
    seq = play_to_beats(player, gate, a.n, [])
    g = a.graph
    has_next = np.zeros(g.n, bool)
    has_next[g.src[g.dst == g.src + 1]] = True
    assert seq.jumps and all(not has_next[f] for _, f, _ in seq.jumps)


def test_a_steered_player_jumps_on_the_beat_in_its_range(analyses):
    """Range control with beats: the beat jumps follow the range's table (its future cost)."""
    a = analyses["back_and_forth"]
    tables = SteeringTables(a, ranges=[(0, a.n // 2 - 1), (a.n // 2, a.n - 1)])
    player = SteeredPlayer(tables, seed=2)
    gate = BeatGate(BeatClock(), a)
    player.inner.beat = gate
    player.steer("range", (0.9, 0.0))  # the right half of the clip
    beats = beat_stream()
    seq = play_to_beats(player, gate, a.n, beats)
    late = [s.a for s in seq.steps[300:]]
    assert np.mean(np.array(late) >= a.n // 2) > 0.8
    frames = [round(b * FPS) for b in beats if round(b * FPS) < FRAMES]
    near = [t for t, _, _ in seq.jumps if min(abs(t - b) for b in frames) <= 1]
    assert len(near) >= 0.6 * len(seq.jumps) and len(seq.jumps) > 30


def test_the_clock_predicts_a_steady_beat_and_stops_when_it_does():
    clock = BeatClock()
    for b in (10.2, 25.1, 40.0, 55.1):
        clock.mark(b)
    assert clock.period() == pytest.approx(15.0, abs=0.2)
    assert clock.near(70, 1) == [70]  # predicted
    assert clock.near(62, 3) == []
    assert clock.near(55 + 15 * 6, 2) == []  # music that stopped stops the predictions
    clock.mark(55.1)  # a repeat is no new beat
    assert clock.period() == pytest.approx(15.0, abs=0.2)
    uneven = BeatClock()
    for b in (0, 5, 30, 33):
        uneven.mark(b)
    assert uneven.period() is None and uneven.near(50, 3) == []
