"""Mask tiling: every tile that the mask touches is drawn once, opaque only where it is 1."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from render.mask_tiles import TILE, prepare_masks


def coverage(vertices: np.ndarray, span, w, h) -> np.ndarray:
    """How many times each pixel is covered by the rectangles (two triangles each) of a span."""
    first, count = span
    cover = np.zeros((h, w), np.int32)
    for quad in vertices[first:first + count].reshape(-1, 6, 2):
        (x0, y0), (x1, y1) = quad.min(axis=0).astype(int), quad.max(axis=0).astype(int)
        cover[y0:y1, x0:x1] += 1
    return cover


@pytest.mark.parametrize("seed", range(3))
def test_tiles_cover_the_mask_exactly_once(seed):
    w, h = 7 * TILE + 5, 4 * TILE + 9  # edge tiles cut short
    rng = np.random.default_rng(seed)
    mask = np.zeros((h, w), np.float32)
    for _ in range(4):
        cv2.circle(mask, tuple(int(v) for v in rng.integers(0, (w, h))),
                   int(rng.integers(10, 60)), 1.0, -1)
    tiles = prepare_masks([mask], (w, h), feather_px=6)
    opaque = coverage(tiles.vertices, tiles.opaque[0], w, h)
    partial = coverage(tiles.vertices, tiles.partial[0], w, h)
    assert (opaque + partial).max() == 1                      # nothing drawn twice
    stored = tiles.masks[0]
    assert (opaque + partial)[stored > 0].all()               # everything visible drawn
    assert (stored[opaque == 1] == 255).all()                 # opaque tiles need no blending
    assert tiles.partial[0][1] > 0


def test_a_full_mask_is_one_rectangle_and_an_empty_one_nothing():
    tiles = prepare_masks([np.ones((100, 200), np.float32), np.zeros((100, 200), np.float32)],
                          (200, 100))
    assert tiles.opaque[0][1] == 6 and tiles.partial[0][1] == 0
    assert tiles.opaque[1][1] == 0 and tiles.partial[1][1] == 0


def test_wrong_mask_size_is_refused():
    with pytest.raises(ValueError, match="expected"):
        prepare_masks([np.ones((10, 10), np.float32)], (20, 10))
