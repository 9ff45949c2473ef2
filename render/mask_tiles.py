"""Region masks on the CPU: quantised to 8 bits and cut into tiles that say how to draw them.

Blending is the expensive part of compositing on llvmpipe (it costs several times the texture
reads), so each mask is split into 32x32 tiles: empty tiles are not drawn, opaque ones (mask 1
throughout) are written without blending, and only the partial ones (feathered edges) blend.
Regions that tile the picture then cost about one unblended full-frame pass between them.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np

TILE = 32

Span = tuple[int, int]  # (first vertex, vertex count)


@dataclass(frozen=True)
class RegionTiles:
    """``masks`` (n, h, w) uint8; ``vertices`` (k, 2) float32 pixel corners of tile triangles;
    ``opaque[i]`` and ``partial[i]``: region i's spans of ``vertices``."""

    masks: np.ndarray
    vertices: np.ndarray
    opaque: list[Span]
    partial: list[Span]


def prepare_masks(masks: Sequence[np.ndarray], size: tuple[int, int],
                  feather_px: float = 0.0) -> RegionTiles:
    """Check, optionally feather (Gaussian, sigma ``feather_px / 2``), quantise and tile."""
    w, h = size
    if not masks:
        raise ValueError("at least one region mask is needed")
    stack = np.empty((len(masks), h, w), np.uint8)
    corners, opaque, partial = [], [], []
    count = 0
    for i, mask in enumerate(masks):
        mask = np.asarray(mask, np.float32)
        if mask.shape != (h, w):
            raise ValueError(f"mask {i} is {mask.shape}; expected ({h}, {w})")
        if feather_px > 0:
            mask = cv2.GaussianBlur(mask, (0, 0), feather_px / 2)
        stack[i] = np.rint(np.clip(mask, 0.0, 1.0) * 255.0)
        low, high = _tile_extremes(stack[i])
        spans = []
        for chosen in (low == 255, (high > 0) & (low < 255)):
            quads = _quads(_rectangles(chosen), w, h)
            corners.append(quads)
            spans.append((count, len(quads)))
            count += len(quads)
        opaque.append(spans[0])
        partial.append(spans[1])
    return RegionTiles(stack, np.concatenate(corners).astype(np.float32), opaque, partial)


def _tile_extremes(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-tile minimum and maximum of a uint8 mask (edge tiles padded with their own edge)."""
    h, w = mask.shape
    ty, tx = -(-h // TILE), -(-w // TILE)
    padded = np.pad(mask, ((0, ty * TILE - h), (0, tx * TILE - w)), mode="edge")
    tiles = padded.reshape(ty, TILE, tx, TILE)
    return tiles.min(axis=(1, 3)), tiles.max(axis=(1, 3))


def _rectangles(chosen: np.ndarray) -> np.ndarray:
    """Cover the True tiles of a (rows, cols) grid with few rectangles (r0, c0, r1, c1).

    Runs along each row, merged with the same run in the rows below: a full mask is one
    rectangle, a feathered quadrant a handful. llvmpipe pays per triangle, and a tile split in
    two triangles shades its diagonal twice, so fewer, larger rectangles are much faster.
    """
    done, open_runs = [], {}
    for r, row in enumerate(np.vstack([chosen, np.zeros_like(chosen[:1])])):
        edges = np.flatnonzero(np.diff(np.r_[0, row.astype(np.int8), 0]))
        runs = set(zip(edges[::2].tolist(), edges[1::2].tolist()))
        for run in set(open_runs) - runs:
            done.append((open_runs.pop(run), run[0], r, run[1]))
        for run in runs - set(open_runs):
            open_runs[run] = r
    return np.array(done, np.int64).reshape(-1, 4)


def _quads(rects: np.ndarray, w: int, h: int) -> np.ndarray:
    """Two triangles (six corners) per rectangle of tiles, in pixels clipped to the picture."""
    r0, c0, r1, c1 = rects.T
    x0, y0 = c0 * TILE, r0 * TILE
    x1, y1 = np.minimum(c1 * TILE, w), np.minimum(r1 * TILE, h)
    corners = np.stack([x0, y0, x1, y0, x0, y1, x1, y0, x1, y1, x0, y1], axis=1)
    return corners.reshape(-1, 2)
