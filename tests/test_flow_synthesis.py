"""Flow synthesis through the shader path (headless GL) on the river fixture: speed, direction,
detail, pops, no repeat, still banks; the controller bending the flow per frame; edited lines."""
from __future__ import annotations

from types import SimpleNamespace

import cv2
import numpy as np
import pytest

import flow_clip
import render
from installation.flow import measure
from installation.flow.field import extend_field
from installation.flow.lines import parse_lines
from installation.flow.phases import PhaseClock, make_plan
from installation.flow.plan import prepare
from installation.flow.playback import FlowControl, FlowRegion, render_frames

SPEC = flow_clip.RiverSpec()
PERIOD = 60    # frames: 2 s at 30 fps
LENGTH = 150   # output frames, longer than the 90-frame clip


@pytest.fixture(scope="module")
def river():
    return flow_clip.make_river(SPEC)


@pytest.fixture(scope="module")
def context():
    with render.create_context(headless=True, size=(SPEC.width, SPEC.height)) as ctx:
        yield ctx


@pytest.fixture(scope="module")
def prepared(river):
    return prepare(river, PERIOD)


def play(context, river, prepared, count=LENGTH, seed=0, control=None):
    with FlowRegion(context.ctx, river, prepared.plan, seed) as region:
        frames = render_frames(region, count, control) if control else render_frames(region,
                                                                                     count)
        return np.stack(list(frames)), region.clock.restarts


@pytest.fixture(scope="module")
def output(context, river, prepared):
    return play(context, river, prepared)[0]


def test_output_meets_every_acceptance_number(river, prepared, output):
    plan = prepared.plan
    report = measure.acceptance(river, output, plan.mask, plan.background, SPEC.fps)
    assert report["speed"]["input"] == pytest.approx(SPEC.speed, rel=0.1)
    assert report["speed"]["output"] == pytest.approx(report["speed"]["input"], rel=0.25)
    assert report["direction_deg"]["difference"] <= 20
    assert report["detail"]["output"] >= 0.75 * report["detail"]["input"]
    assert report["step"]["output_max"] <= 1.5 * report["step"]["input_median"]
    assert report["banks"]["largest_change"] <= 2.0
    assert all(report["holds"].values()), report


def test_output_streams_along_the_true_flow(output, prepared):
    truth = flow_clip.true_flow(SPEC)
    inside = flow_clip.river_mask(SPEC)
    got = measure.motion(output, inside)
    want = measure.flow_summary(truth[inside])
    assert got["speed"] == pytest.approx(SPEC.speed, rel=0.15)
    assert measure.angle_between(got["direction_deg"], want["direction_deg"]) < 10


def test_banks_are_the_clip_still_picture(river, output):
    banks = ~cv2.dilate(flow_clip.river_mask(SPEC).astype(np.uint8), np.ones((5, 5))).astype(bool)
    still = np.median(river, axis=0)
    assert np.abs(output[:, banks].astype(np.float32) - still[banks]).max() <= 1.0


def test_equal_weights_keep_the_detail_a_plain_mix_loses(river, prepared, output):
    """Frames 15, 45, ... weigh both phases 1/2: a plain mix of two unrelated frames keeps
    about 1/sqrt(2) of the detail (below the 75% asked); the blend keeps it."""
    plan = prepared.plan
    inside = plan.mask
    level = measure.detail(river, inside)
    halfway = output[15::30]
    assert measure.detail(halfway, inside) >= 0.85 * level
    mixed = (river[10].astype(np.float32) + river[70]) / 2
    assert measure.detail(np.rint(mixed).astype(np.uint8)[None], inside) < 0.75 * level


def test_no_repeat_within_two_seconds_and_seeds_differ(context, river, prepared, output):
    plan = prepared.plan
    steps = measure.steps(river, plan.mask)
    least = measure.least_difference(output, plan.mask, window=int(2 * SPEC.fps))
    assert least > measure.LIMITS["repeat"] * np.median(steps)  # a repeat differs by noise
    other, restarts = play(context, river, prepared, count=40, seed=5)
    assert np.abs(other[35].astype(np.int16) - output[35]).mean() > 5
    again, restarts_again = play(context, river, prepared, count=40, seed=5)
    assert np.array_equal(again, other) and restarts == restarts_again  # seeded: reproducible


def test_a_phase_shows_its_source_carried_along_the_field(context, river):
    """Phase 0 restarts first, at frame -45: at frame 0 it shows its source frame carried 45
    frames along the field, which is what the clip itself shows 45 frames later (upstream
    texture included: it came in from the clip's later frames)."""
    seed = next(s for s in range(100)
                if PhaseClock(PERIOD, SPEC.frames, s).restart(0)[2] + 45 < SPEC.frames)
    inside = flow_clip.river_mask(SPEC)
    exact = make_plan(river, inside, extend_field(flow_clip.true_flow(SPEC), inside), PERIOD)
    with FlowRegion(context.ctx, river, exact, seed) as region:
        start, phase, source = region.clock.restart(0)
        assert (start, phase) == (-45, 0)
        region.gl.draw((1.0, 0.0, 0.0, 0.0))
        frame = region.read()
    core = measure.eroded(inside, 4)
    later = river[source + 45][core].astype(np.int16)
    diff = np.abs(frame[core] - later).mean()
    unrelated = np.abs(frame[core] - river[source][core].astype(np.int16)).mean()
    assert diff < 0.2 * unrelated, (diff, unrelated)


def test_controller_turns_and_speeds_the_flow_per_frame(context, river, prepared):
    half = 60

    def control(t):
        return FlowControl() if t < half else FlowControl(speed=1.5, rotation_deg=90)

    frames, _ = play(context, river, prepared, count=2 * half, control=control)
    inside = measure.eroded(prepared.plan.mask, 6)
    before = measure.motion(frames[:half], inside)
    after = measure.motion(frames[half + 1:], inside)
    assert measure.angle_between(after["direction_deg"], before["direction_deg"] + 90) < 20
    assert after["speed"] == pytest.approx(1.5 * before["speed"], rel=0.25)


def test_bent_lines_make_the_river_flow_the_new_way(context, river):
    """Edited lines: right to left, down then up, at 1.5 px a frame; each half of the river
    follows its own segment (the clip flows left to right)."""
    lines = parse_lines({"lines": [{"points": [[188, 50], [96, 95], [4, 45]], "speed": 1.5}]},
                        (SPEC.width, SPEC.height))
    edited = prepare(river, PERIOD, lines=lines)
    frames, _ = play(context, river, edited, count=90)
    mask = edited.plan.mask
    for columns, segment in ((slice(120, 180), (96 - 188, 95 - 50)),
                             (slice(12, 72), (4 - 96, 45 - 95))):
        part = np.zeros_like(mask)
        part[:, columns] = mask[:, columns]
        got = measure.motion(frames, part)
        want = np.degrees(np.arctan2(segment[1], segment[0]))
        assert measure.angle_between(got["direction_deg"], want) < 20, (got, want)
        assert got["speed"] == pytest.approx(1.5, rel=0.25)


def test_sharp_detail_survives_the_sub_pixel_reads(context):
    """A river of one-pixel grain: bilinear reads at sub-pixel positions would keep about 70%
    of its high frequencies; the pre-sharpened sources keep them at the input's."""
    sharp = flow_clip.make_river(flow_clip.RiverSpec(grain=0.4, speed=1.3, frames=60))
    planned = prepare(sharp, PERIOD)
    frames, _ = play(context, sharp, planned, count=90)
    level = measure.detail(sharp, planned.plan.mask)
    assert 0.9 * level <= measure.detail(frames, planned.plan.mask) <= 1.2 * level
    steps = measure.steps(frames, planned.plan.mask)
    assert steps.max() <= 1.5 * np.median(measure.steps(sharp, planned.plan.mask))


def test_speed_scales_the_flow_and_a_given_mask_keeps_the_rest_still(context, river):
    half = flow_clip.river_mask(SPEC).copy()
    half[:, SPEC.width // 2:] = False
    planned = prepare(river, PERIOD, speed=1.5, mask=half)
    assert planned.plan.speed == 1.5 and planned.edited
    frames, _ = play(context, river, planned, count=60)
    got = measure.motion(frames, half)
    assert got["speed"] == pytest.approx(planned.target["speed"], rel=0.25)
    assert planned.target["speed"] == pytest.approx(1.5 * SPEC.speed, rel=0.1)
    still = planned.plan.background
    rest = ~cv2.dilate(half.astype(np.uint8), np.ones((5, 5))).astype(bool)
    assert np.abs(frames[:, rest].astype(np.int16) - still[rest]).max() == 0


def test_the_stick_points_where_the_water_goes(context, river, prepared):
    """Stick down (image y), trigger half pressed: the river turns to flow down, 1.5x as fast."""
    with FlowRegion(context.ctx, river, prepared.plan) as region:
        steering = SimpleNamespace(vector=(0.0, 1.0), jump_rate=0.5)
        control = FlowControl.from_steering(steering, region.direction_deg)
        assert control.speed == pytest.approx(1.5)
        assert region.direction_deg + control.rotation_deg == pytest.approx(90.0)
        frames = np.stack(list(render_frames(region, 60, lambda t: control)))
    got = measure.motion(frames, measure.eroded(prepared.plan.mask, 6))
    assert measure.angle_between(got["direction_deg"], 90.0) < 20
    released = FlowControl.from_steering(SimpleNamespace(vector=None, jump_rate=0.0), 0.0)
    assert released == FlowControl()
    half = FlowControl.from_steering(SimpleNamespace(vector=(0.0, -0.5), jump_rate=0.0), 0.0)
    assert half.rotation_deg == pytest.approx(-45.0)  # half pushed: half the turn
