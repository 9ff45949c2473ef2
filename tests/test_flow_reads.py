"""The flow blend's source reads against exact bilinear reads done on the CPU (as the plan's
detail gains measure them): a GL that filters an 8-bit texture to 8 bits (llvmpipe rounds
every linear read to a whole grey level, half up) must not change the picture, least of all
at fractions of 1/4 and 1/2, where that rounding is structured (a phase of the coarse river
fixture read there had 4-7% more Laplacian contrast than the same read done exactly)."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from installation.flow.phases import contrast, sharpening_delta
from render.flow_advect import PHASES, FlowAdvect
from render_helpers import smooth_noise

SIZE = (96, 64)   # w, h
MARGIN = 4
SHARPEN = 0.3


@pytest.fixture(scope="module")
def source():
    """A padded source as the plan makes one: BGR detail, the luma's sharpening delta in alpha."""
    w, h = SIZE
    bgr = smooth_noise(h + 2 * MARGIN, w + 2 * MARGIN, seed=3, blur=2.0)
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    delta = np.clip(np.rint(sharpening_delta(grey, SHARPEN) + 128), 0, 255).astype(np.uint8)
    return np.dstack([bgr, delta])


def exact_read(source: np.ndarray, t: float) -> np.ndarray:
    """What the blend shows for one phase whose map reads every pixel ``t`` of a pixel right
    and down of its own place: the four texels weighed in float, the delta added by the
    fraction (3 * 2 t (1 - t)), rounded once."""
    w, h = SIZE
    s = source.astype(np.float64)
    rows, cols = slice(MARGIN, MARGIN + h), slice(MARGIN, MARGIN + w)
    below, right = slice(MARGIN + 1, MARGIN + h + 1), slice(MARGIN + 1, MARGIN + w + 1)
    read = ((1 - t) * (1 - t) * s[rows, cols] + t * (1 - t) * (s[rows, right] + s[below, cols])
            + t * t * s[below, right])
    picture = read[..., :3] + 6 * t * (1 - t) * (read[..., 3:] - 128)
    return np.clip(np.rint(picture), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("t", [0.25, 0.5, 0.3])
def test_a_phase_reads_as_exact_bilinear_reads(gl, source, t):
    w, h = SIZE
    # a still field of (-t, -t) carries the identity map to x + t in one advection step
    field = np.full((4, 4, 2), -t, np.float32)
    flow = FlowAdvect(gl.ctx, SIZE, field, np.ones((h, w), np.float32),
                      np.zeros((h, w, 3), np.uint8), MARGIN)
    try:
        for phase in range(PHASES):
            flow.set_source(phase, source)
        flow.advect()
        flow.draw((1.0,) + (0.0,) * (PHASES - 1))
        got = flow.read()
    finally:
        flow.release()
    want = exact_read(source, t)
    # 8-bit filtered reads were 0.5-1.5 grey levels over on average, up to 3, at these
    # fractions; exact ones differ only where the picture's rounding meets a tie
    diff = np.abs(got.astype(np.int16) - want)
    assert diff.max() <= 1 and diff.mean() < 0.05, (diff.max(), diff.mean())
    inside = np.zeros((h, w), bool)
    inside[2:-2, 2:-2] = True
    grey = [cv2.cvtColor(p, cv2.COLOR_BGR2GRAY) for p in (got, want)]
    assert contrast(grey[0], inside) == pytest.approx(contrast(grey[1], inside), rel=0.005)
