"""Flow synthesis held steady (issue 29) on the river fixture: the detail neither breathes with
the restarts nor is over-sharpened, no source frame comes back within the clip's length or at
an offset in time already shown, and the inflow edge shows water that came in, not a mirror.
On the smoke fixture (a swirling curl flow the measured field misses by a sixth), each phase's
detail drifts a third over its life unless the blend's per-age gains hold it."""
from __future__ import annotations

import numpy as np
import pytest

import flow_clip
import render
import smoke_clip
from installation.flow import measure
from installation.flow.phases import OFFSET_GAP, PhaseClock
from installation.flow.plan import prepare
from installation.flow.playback import FlowRegion, render_frames

SPEC = flow_clip.RiverSpec(frames=90)
PERIOD = 60
LENGTH = 300   # output frames: over three times the clip


@pytest.fixture(scope="module")
def river():
    return flow_clip.make_river(SPEC)


@pytest.fixture(scope="module")
def played(river):
    prepared = prepare(river, PERIOD)
    with render.create_context(headless=True, size=(SPEC.width, SPEC.height)) as context:
        with FlowRegion(context.ctx, river, prepared.plan, seed=1, fps=SPEC.fps) as region:
            frames = np.stack(list(render_frames(region, LENGTH)))
            return prepared.plan, frames, list(region.clock.restarts)


def test_detail_does_not_breathe(river, played):
    plan, frames, _ = played
    series = measure.contrast_series(frames, plan.mask)
    assert np.ptp(series) <= 0.1 * series.mean(), (series.min(), series.max())
    for period in (PERIOD / 4, PERIOD / 2):  # the restarts, and the old two-phase rhythm
        assert measure.modulation_peak(series, period) < 6.0, period


def test_detail_is_within_ten_percent_of_the_input(river, played):
    plan, frames, _ = played
    level = measure.contrast_series(river, plan.mask).mean()
    series = measure.contrast_series(frames, plan.mask)
    assert (np.abs(series / level - 1) <= 0.10).all(), (series.min(), series.max(), level)


def test_modulation_peak_finds_a_rhythm():
    t = np.arange(300)
    noise = np.random.default_rng(0).normal(0, 0.1, 300)
    assert measure.modulation_peak(10 + noise, 30) < 6.0
    assert measure.modulation_peak(10 + noise + 0.3 * np.sin(2 * np.pi * t / 30), 30) > 50


def test_no_source_comes_back_within_the_clip_nor_at_a_shown_offset():
    clock = PhaseClock(PERIOD, SPEC.frames, seed=2, fps=SPEC.fps)
    restarts = [clock.restart(k) for k in range(200)]
    assert clock.reuse == SPEC.frames  # 10 s is longer than this 3 s clip
    for k, (t, _, s) in enumerate(restarts):
        for t0, _, s0 in restarts[:k]:
            if s0 == s:
                assert t - t0 >= SPEC.frames
            if t - t0 < SPEC.frames:  # offsets that could meet: never the same moment
                assert abs((s - t) - (s0 - t0)) >= OFFSET_GAP
    long_clip = PhaseClock(PERIOD, 1000, seed=2, fps=30.0)
    assert long_clip.reuse == 300
    drawn = [long_clip.restart(k) for k in range(300)]
    for k, (t, _, s) in enumerate(drawn):
        assert all(t - t0 >= 300 for t0, _, s0 in drawn[:k] if s0 == s)


def test_no_output_frame_repeats_another(river, played):
    plan, frames, _ = played
    input_step = np.median(measure.steps(river, plan.mask))
    least = measure.least_difference(frames, plan.mask, window=LENGTH - 1)
    assert least > measure.LIMITS["repeat"] * input_step, (least, input_step)  # a repeat: noise


def test_inflow_edge_is_not_a_mirror_image(river, played):
    plan, frames, _ = played
    band = slice(0, 80)  # the river enters at the left edge; the phases carry it this far
    ours = measure.mirror_correlation(frames[::20], plan.mask, band)  # as many frames as ...
    clip = measure.mirror_correlation(river[::6], plan.mask, band)  # ... here: 15
    # the largest of many window correlations is noisy: 0.1 of slack (it read 0.55 against
    # 0.50 here, 0.61 against 0.66 on a 180-frame river; the mirrored padding gave 0.66 here)
    assert ours <= clip + 0.1, (ours, clip)
    folded = frames[::20].copy()  # what the old padding made: the water reflected at a fold
    folded[:, :, 44:60] = folded[:, :, 76:60:-1]
    assert measure.mirror_correlation(folded, plan.mask, band) > 0.95


def test_the_swells_are_not_washed_out(river, played):
    """A plain mix of the phases' local means kept 0.72 of the river's large-scale contrast;
    mixed around the flowing area's mean colour at the scale the clip's coherence asks
    (``FlowPlan.spread_scale``), the output's mean is the input's within 10%."""
    plan, frames, _ = played
    assert plan.coherence < 0.1  # flowing water: its moments are unrelated
    level = measure.spread_series(river, plan.mask).mean()
    assert abs(measure.spread_series(frames, plan.mask).mean() / level - 1) <= 0.10


@pytest.fixture(scope="module")
def smoke_played():
    spec = smoke_clip.SmokeSpec(frames=90)
    smoke = smoke_clip.make_smoke(spec)
    plan = prepare(smoke, PERIOD).plan
    with render.create_context(headless=True, size=(spec.width, spec.height)) as context:
        with FlowRegion(context.ctx, smoke, plan, seed=1, fps=spec.fps) as region:
            return smoke, plan, np.stack(list(render_frames(region, 240)))


def test_smoke_puffs_keep_their_contrast(smoke_played):
    """The smoke's puffs are larger than the blend's 8 px local means: a plain mix of four
    even phases left them grey, 0.66 of the input's large-scale contrast on average."""
    smoke, plan, frames = smoke_played
    level = measure.spread_series(smoke, plan.mask).mean()
    assert abs(measure.spread_series(frames, plan.mask).mean() / level - 1) <= 0.10


def test_smoke_detail_held_at_every_age(smoke_played):
    """Smoke puffs on a curl flow: the phases' detail rose with their age (1.16-1.33 of the
    input's, a restart rhythm 4x the input's on 450 frames) where nothing corrects it; the
    per-age gains measured on the clip and the mix's scale (``FlowPlan.mix_scale``) hold
    every output frame within 10% of the input's mean (0.98-1.09 here; the gains alone gave
    1.01-1.13, the even mixes of sparse detail 3-5% too sharp) and leave no restart rhythm."""
    smoke, plan, frames = smoke_played
    assert plan.gain(PERIOD) < 0.9 * plan.gain(0)  # the drift is there to correct
    level = measure.contrast_series(smoke, plan.mask).mean()
    series = measure.contrast_series(frames, plan.mask) / level
    assert (np.abs(series - 1) <= 0.10).all(), (series.min(), series.max())
    assert measure.modulation_peak(series, PERIOD / 4) < 10.0
