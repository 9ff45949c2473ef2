"""A flow region composed by the region renderer beside a frame-jumping region: the flow's
picture is copied into the renderer's frame cache on the GPU each tick and drawn through its
mask, while the other region shows the clip frames a texture's jumps pick."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

import flow_clip
import render
from installation.flow.plan import prepare
from installation.flow.playback import FlowControl, FlowRegion
from render.flow_advect import control_matrix
from render_helpers import assert_images_close

SPEC = flow_clip.RiverSpec(frames=60)


def test_flow_region_beside_a_frame_jumping_region():
    """The gallery's region is the whole river band and a margin (as regions are drawn); the
    flow region flows where it moves and the jumping region shows the clip everywhere else."""
    river = flow_clip.make_river(SPEC)
    region_mask = cv2.dilate(flow_clip.river_mask(SPEC).astype(np.uint8),
                             np.ones((9, 9), np.uint8)).astype(bool)
    played = [0, 1, 2, 3, 40, 41, 42, 10, 11, 12]  # a texture's frames with two jumps
    size = (SPEC.width, SPEC.height)
    with render.create_context(headless=True, size=size) as context:
        with render.Renderer(context, source_size=size, output_size=size,
                             frame_provider=lambda clip, i: river[i]) as renderer, \
                FlowRegion.for_region(context.ctx, river, SPEC.fps, region_mask,
                                      seed=2) as flow:
            flowing = flow.plan.mask
            assert not (flowing & ~region_mask).any()
            assert (flowing ^ flow_clip.river_mask(SPEC)).mean() < 0.01
            banks = ~region_mask
            renderer.set_regions([banks.astype(np.float32), region_mask.astype(np.float32)])
            uploads = []
            for t, index in enumerate(played):
                flow.tick(FlowControl(rotation_deg=10.0 * t))
                flow.publish(renderer.frames, ("flow", 0))
                uploads.append(renderer.frames.uploads)
                renderer.draw([render.RegionLayer(0, ("clip", index)),
                               render.RegionLayer(1, ("flow", 0))])
                picture = renderer.read()
                expected = np.where(banks[..., None], river[index], flow.read())
                assert_images_close(picture, expected, tolerance=0, what=f"frame {t}")
                margin = region_mask & ~flowing  # in the region, not flowing: the still picture
                assert np.array_equal(picture[margin], flow.plan.background[margin])
            previous = flow.read()
            flow.tick()
            assert np.abs(flow.read().astype(np.int16) - previous).mean() > 3  # it flows
    assert uploads[0] == 1  # the flow's first picture took the one upload
    assert uploads[-1] == 1 + len(set(played[:-1]))  # then only clip frames: GPU copies


def test_control_matrix_turns_clockwise_on_screen_and_scales():
    m = np.array(control_matrix(2.0, 90.0)).reshape(2, 2).T  # GLSL's column-major order
    assert np.allclose(m @ [1.0, 0.0], [0.0, 2.0])  # right turns to down (y down)
    assert np.allclose(np.array(control_matrix(1.0, 0.0)), [1, 0, 0, 1])


def test_flow_region_refuses_a_frame_cache_of_another_size():
    river = flow_clip.make_river(SPEC)
    prepared = prepare(river, 60)
    size = (SPEC.width, SPEC.height)
    with render.create_context(headless=True, size=size) as context:
        with render.Renderer(context, source_size=(64, 48), output_size=(64, 48)) as renderer, \
                FlowRegion(context.ctx, river, prepared.plan) as flow:
            flow.tick()
            with pytest.raises(ValueError, match="frame cache"):
                flow.publish(renderer.frames, ("flow", 0))
