"""Per-pixel loops (issue 30) on three independent periodic motions (23, 37 and 50 frames) over
a still background: each motion keeps its own period (and its phase at the wrap), the
background stays still, and the wrap step is no larger than 1.2x the median step; the min cut
is exact, and bad input is one line."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

import flow_clip
import periodic_clip
from installation.cli import main
from installation.loops.graphcut import binary_cut, grid_edges
from installation.loops.play import StepMeter, loop_frames
from installation.loops.solve import NothingMoves, solve_loop


@pytest.fixture(scope="module")
def clip():
    return periodic_clip.three_motions()


@pytest.fixture(scope="module")
def looped(clip):
    plan = solve_loop(clip)
    return plan, np.stack(list(loop_frames(clip, plan)))


def test_binary_cut_is_the_least_energy():
    rng = np.random.default_rng(1)
    edges = grid_edges((3, 3))
    for _ in range(10):
        u0, u1 = rng.random(9), rng.random(9)
        w = rng.random(len(edges))
        pair = (np.zeros(len(edges)), w, 0.5 * w, np.zeros(len(edges)))

        def energy(x, u0=u0, u1=u1, w=w):
            xi, xj = x[edges[:, 0]], x[edges[:, 1]]
            return np.where(x, u1, u0).sum() + (w * (~xi & xj) + 0.5 * w * (xi & ~xj)).sum()
        best = min(energy(np.array(b, bool)) for b in itertools.product([0, 1], repeat=9))
        assert energy(binary_cut(u0, u1, edges, pair)) == pytest.approx(best, abs=1e-5)


def test_each_motion_keeps_its_own_period(clip, looped):
    plan, out = looped
    labels = plan.full(clip.shape[1:3])
    assert sorted(plan.candidates) == list(periodic_clip.PERIODS)
    for mask, period in zip(periodic_clip.motion_masks(), periodic_clip.PERIODS):
        core = mask & np.roll(mask, 3, 0) & np.roll(mask, -3, 1)
        assert (plan.labels.period[labels[core]] == period).mean() > 0.95
        # its phase goes on across the wrap: the frames a period apart stay alike there too
        wrapped = np.concatenate([out[-period:], out[:period]]).astype(np.float32)
        across = np.abs(wrapped[period:] - wrapped[:period])[:, mask].mean()
        moving = np.abs(wrapped[period // 2:period // 2 + period] - wrapped[:period])[:, mask]
        assert across < 0.25 * moving.mean()


def test_background_stays_still(clip, looped):
    plan, out = looped
    reached = np.logical_or.reduce(periodic_clip.motion_masks())
    far = ~np.logical_or.reduce([np.roll(np.roll(reached, dy, 0), dx, 1)
                                 for dy in (-6, 0, 6) for dx in (-6, 0, 6)])
    labels = plan.full(clip.shape[1:3])
    assert (plan.labels.period[labels[far]] == 1).mean() > 0.95
    change = np.abs(np.diff(out.astype(np.int16), axis=0))[:, far & (plan.labels.period[labels]
                                                                     == 1)]
    assert change.max() == 0


def test_the_wrap_step_is_an_ordinary_step(looped):
    _, out = looped
    meter = StepMeter()
    for frame in out:
        meter(frame)
    assert meter.wrap() <= 1.2 * meter.median()


def test_dynamism_nests_and_zero_is_still(clip, looped):
    full, _ = looped
    half = solve_loop(clip, dynamism=0.5)
    still = solve_loop(clip, dynamism=0.0)
    assert still.moving_share() == 0
    assert 0 < half.moving_share() < full.moving_share()
    moving = half.labels.period[half.cells] > 1
    assert (half.cells[moving] == full.cells[moving]).all()


def test_a_still_clip_is_refused_with_its_still_frame(clip):
    with pytest.raises(NothingMoves) as caught:
        solve_loop(np.repeat(clip[:1], 40, axis=0))
    assert (caught.value.still == clip[0]).all()


def write_clip(path: str, frames: np.ndarray) -> str:
    """``frames`` written losslessly at 25 fps to ``path``; the path."""
    flow_clip.write_clip(frames, path, 25)
    return path


def test_a_given_period_is_every_loop_and_the_loop_length(tmp_path, clip, capsys):
    import cv2
    path = write_clip(str(tmp_path / "clip.mkv"), clip)
    out, plot = str(tmp_path / "loop.avi"), str(tmp_path / "maps.png")
    assert main(["loop", path, "--period", "23", "--out", out, "--plot", plot]) == 0
    printed = capsys.readouterr().out
    assert "periods used: 23;" in printed and "the loop: 23 frames" in printed
    video = cv2.VideoCapture(out)
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 23
    video.release()
    assert cv2.imread(plot) is not None


@pytest.mark.parametrize("args, words", [(["--period", "500"], "longer than the clip"),
                                         (["--dynamism", "1.5"], "out of range")])
def test_bad_options_are_one_line(tmp_path, capsys, args, words):
    path = write_clip(str(tmp_path / "clip.mkv"), periodic_clip.three_motions(frames=30))
    try:
        rc = main(["loop", path, *args])
    except SystemExit as exc:
        rc = exc.code
    err = capsys.readouterr().err.strip()
    assert rc == 2 and words in err and "\n" not in err


@pytest.mark.parametrize("frames, args", [(1, []), (2, []), (3, ["--period", "2"])])
def test_a_clip_too_short_for_any_loop_is_one_line(tmp_path, clip, capsys, frames, args):
    """One frame was an IndexError's traceback; two or three asked for a --period that none of
    them can hold (at least 2, at most the frames less 2)."""
    path = write_clip(str(tmp_path / "short.mkv"), clip[:frames])
    assert main(["loop", path, *args]) == 2
    err = capsys.readouterr().err.strip()
    assert f"the clip has {frames} frame(s); a loop needs at least 4" in err and "\n" not in err


def test_a_still_clip_writes_its_still_frame_and_says_so(tmp_path, clip, capsys):
    import cv2
    path = write_clip(str(tmp_path / "still.mkv"), np.repeat(clip[:1], 20, axis=0))
    assert main(["loop", path, "--out", str(tmp_path / "loop.avi")]) == 2
    err = capsys.readouterr().err.strip()
    assert "nothing in the clip moves" in err and "loop.still.png" in err and "\n" not in err
    assert cv2.imread(str(tmp_path / "loop.still.png")).shape == clip[0].shape
    assert not (tmp_path / "loop.avi").exists()


def test_dynamism_zero_writes_a_still_frame(tmp_path, clip, capsys):
    import cv2
    path = write_clip(str(tmp_path / "clip.mkv"), clip)
    out = str(tmp_path / "still.avi")
    assert main(["loop", path, "--dynamism", "0", "--out", out]) == 0
    assert "moving: 0% of the picture" in capsys.readouterr().out
    video = cv2.VideoCapture(out)
    frames = []
    while (got := video.read())[0]:
        frames.append(got[1])
    video.release()
    assert len(frames) > 20 and all((f == frames[0]).all() for f in frames)
