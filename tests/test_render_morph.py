"""A morph computes one optical flow per jump, not one per frame of the jump's fade.

The clip is a steady pan, so after a jump the old and the new sequence stay the same distance
apart for the whole fade: the flow of the jump's first pair holds for every later pair, and the
morph warps each frame's (a, b) along it.
"""
from __future__ import annotations

import numpy as np

from installation.runtime.layers import layer_for
from installation.texture.player import LoopPlayer, synthesize
from render_helpers import make_renderer, smooth_noise

SIZE, PAN, FADE = 128, (2, 1), 3  # frame i is the picture moved by i * PAN; 3-frame fades


def pan_clip(count: int) -> tuple[np.ndarray, dict]:
    margin = 48
    big = smooth_noise(SIZE + 2 * margin, SIZE + 2 * margin, seed=11, blur=2.5)

    def crop(dx, dy):  # the picture moved right by dx and down by dy
        return np.ascontiguousarray(big[margin - dy:margin - dy + SIZE,
                                        margin - dx:margin - dx + SIZE])
    return crop, {("clip", i): crop(PAN[0] * i, PAN[1] * i) for i in range(count)}


def test_a_morphing_fade_computes_one_flow_and_warps_every_frame(gl):
    crop, frames = pan_clip(20)
    order = [0, 1, 2, 8, 9, 10, 11, 12, 13, 14]  # one jump, 2 -> 8
    steps = synthesize(LoopPlayer(order), len(order), FADE, 20).steps
    fading = [s for s in steps if 0 < s.weight < 1]
    assert len(fading) == FADE and len({s.fade for s in fading}) == 1
    assert len({(s.a, s.b) for s in fading}) == FADE  # both frames move on every step

    renderer = make_renderer(gl, frames, (SIZE, SIZE), flow_downscale=1)
    try:
        shots = []
        for step in steps:
            for transition in ("morph", "crossfade"):
                renderer.draw([layer_for(step, transition, clip_id="clip")])
                shots.append((step, transition, renderer.read()))
        assert renderer.flows.computed == 1
    finally:
        renderer.release()

    inner = slice(24, SIZE - 24)

    def error(img, ref):
        return float(np.abs(img[inner, inner].astype(int) - ref[inner, inner]).mean())

    for step, transition, image in shots:
        if transition != "morph" or not 0 < step.weight < 1:
            continue
        # between a (moved a * PAN) and b (moved b * PAN), at weight w: moved by the mix
        moved = [(1 - step.weight) * step.a * p + step.weight * step.b * p for p in PAN]
        expected = crop(*(int(round(v)) for v in moved))
        faded = next(img for s, t, img in shots if s is step and t == "crossfade")
        if abs(step.weight - 0.5) < 0.01:
            assert error(image, expected) < 4, error(image, expected)
        assert error(image, expected) < 0.5 * error(faded, expected), step
