"""Regions of the picture that loop independently, found from motion.

A waterfall beside a swaying tree needs two textures: one global texture would have to wait for
both to repeat together. But a region's border must never cross anything that moves: a person
who walks across a border would be cut in two, one side playing them and the other side playing
the ground from another time. So regions are the areas that motion ever reaches, kept whole:

1. *Where motion ever happens.* The clip is taken at a reduced size (long side ``WORK_SIDE``).
   The background is the per-pixel temporal median of an even subsample of its frames (a person
   who passes by, even often, is not in the median). Every frame (every ``step``-th past
   ``MAX_FRAMES``) is compared with it: the largest colour-channel difference, less the frame's
   own global shift (exposure, flicker), above a level well over the clip's noise (``LEVEL_X``
   times the median difference, at least ``MIN_LEVEL``), is that frame's motion; specks smaller
   than ``MIN_BLOB`` of the picture are dropped (noise, JPEG blocks), thin parts attached to a
   moving thing (a pendulum's rod, a walker's legs) are kept. The union over frames is the map
   of where anything ever moved. Unlike a threshold on the temporal standard deviation (Otsu,
   as this module had it before), a figure that crosses once counts as much as a bush that sways
   all the time: a rare walker's low variance next to a busy bush no longer drops parts of its
   path, or splits it into pieces.
2. *Whole in space and time.* That map is closed and dilated (``dilate_px``, 2% of the picture
   by default and at least one reduced pixel: a feathered edge does not fade a figure at the
   rim of its path, and the full-size rim the reduced picture averaged away is covered), and its
   connected components are the regions. Each frame's moving blob is connected and lies in the
   map, so it lies inside one component: the space-time rule (merge any two components one
   frame's blob touches, a union-find over blobs) holds by construction, with nothing left to
   merge, and no border crosses a moving thing in any frame. A walker is one blob in each frame
   and its successive blobs overlap (it moves less than its width a frame; the closing bridges
   small gaps), so its whole path is one region. Only motions apart on still ground become
   separate regions.
3. Components smaller than ``min_area`` of the picture, and any past ``max_regions``, are merged
   whole into the nearest kept one (merging never cuts); each kept component is scaled back to
   the clip's size and its holes filled. What is left is a static background.

Memory stays bounded: the background sample is at most ``BACKGROUND_FRAMES`` small frames, and
the frames are read one at a time into one small union map.
"""
from __future__ import annotations

import cv2
import numpy as np

from installation.regions.region import Region

NOISE_STD = 4.0  # grey-level standard deviation that sensor and JPEG noise stay under
WORK_SIDE = 160  # long side, in pixels, of the picture motion is detected on
BACKGROUND_FRAMES = 48  # frames whose per-pixel median is the still background
MAX_FRAMES = 1200  # frames compared with the background at most (evenly spaced past that)
MIN_LEVEL = 3 * NOISE_STD  # least colour difference from the background that is motion
LEVEL_X = 5.0  # motion is at least this many times the clip's median difference
MIN_BLOB = 0.0003  # a frame's moving speck under this fraction of the picture is noise


def temporal_std(frames: np.ndarray, step: int = 1) -> np.ndarray:
    """Per-pixel standard deviation of the grey level over the clip (every ``step``-th frame)."""
    acc = acc2 = None
    count = 0
    for frame in frames[::step]:
        g = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY).astype(np.float64)
        acc = g if acc is None else acc + g
        acc2 = g * g if acc2 is None else acc2 + g * g
        count += 1
    mean = acc / count
    return np.sqrt(np.maximum(acc2 / count - mean * mean, 0.0)).astype(np.float32)


def work_size(w: int, h: int) -> tuple[int, int]:
    """(width, height) motion is detected at: the clip's own size, or smaller to a long side of
    ``WORK_SIDE``."""
    scale = min(1.0, WORK_SIDE / max(w, h))
    return max(1, round(w * scale)), max(1, round(h * scale))


def _small(frame: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    if frame.ndim == 2:
        frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    if (frame.shape[1], frame.shape[0]) != size:
        frame = cv2.resize(frame, size, interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(frame, np.uint8)


def _difference(small: np.ndarray, background: np.ndarray) -> np.ndarray:
    """Largest channel difference from the background (uint8), the frame's global shift (the
    median difference of a sparse grid of pixels, per channel) taken out first."""
    grid = (small[::4, ::4].astype(np.int16) - background[::4, ::4]).reshape(-1, 3)
    shift = np.partition(grid, len(grid) // 2, axis=0)[len(grid) // 2]
    ref = background
    if shift.any():
        ref = np.clip(background.astype(np.int16) + shift, 0, 255).astype(np.uint8)
    b, g, r = cv2.split(cv2.absdiff(small, ref))
    return cv2.max(cv2.max(b, g), r)


def ever_moving(frames: np.ndarray) -> np.ndarray:
    """Bool map, at ``work_size``, of where anything moved in any compared frame: the union of
    each frame's moving blobs (see the module's docstring)."""
    n, h, w = frames.shape[:3]
    size = work_size(w, h)
    picks = np.unique(np.linspace(0, n - 1, min(n, BACKGROUND_FRAMES)).round().astype(int))
    sample = np.stack([_small(frames[i], size) for i in picks])
    background = np.median(sample, axis=0).round().astype(np.uint8)
    spread = np.median(np.stack([_difference(s, background) for s in sample]))
    del sample
    level = max(MIN_LEVEL, LEVEL_X * float(spread))
    min_blob = max(3, round(MIN_BLOB * size[0] * size[1]))
    ever = np.zeros((size[1], size[0]), bool)
    for frame in frames[::max(1, -(-n // MAX_FRAMES))]:
        moving = (_difference(_small(frame, size), background) > level).astype(np.uint8)
        if not moving.any():
            continue
        count, labels = cv2.connectedComponents(moving, connectivity=8)
        keep = np.bincount(labels.ravel(), minlength=count) >= min_blob
        keep[0] = False
        ever |= moving.astype(bool) if keep[1:].all() else keep[labels]
    return ever


def find_regions(frames: np.ndarray, min_area: float = 0.01, dilate_px: int | None = None,
                 max_regions: int = 8) -> list[Region]:
    """Moving regions, largest first, ids from 1 (0 is the static background); each is an area
    that motion ever reaches, whole, so no border crosses a moving thing (module docstring)."""
    h, w = frames.shape[1:3]
    ever = ever_moving(frames).astype(np.uint8)
    sw, sh = ever.shape[1], ever.shape[0]
    radius = dilate_px if dilate_px is not None else max(2, round(0.02 * max(w, h)))
    r = max(1, round(radius * sw / w))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    moving = cv2.dilate(cv2.morphologyEx(ever, cv2.MORPH_CLOSE, kernel), kernel)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(moving, connectivity=8)
    areas = stats[1:, cv2.CC_STAT_AREA]
    if areas.size == 0:
        return []
    order = np.argsort(-areas) + 1
    big = [int(k) for k in order if stats[k, cv2.CC_STAT_AREA] >= min_area * sw * sh]
    big = big[:max_regions] or [int(order[0])]
    merged = _merge_small(labels, big, [int(k) for k in order if int(k) not in big])
    return [Region(i + 1, _fill_holes(_scale_up(merged == k, (w, h))))
            for i, k in enumerate(big)]


def _scale_up(mask: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A work-size mask at the clip's size, its edge interpolated rather than in blocks (the
    dilation's margin is far wider than the half block this can move it)."""
    if (mask.shape[1], mask.shape[0]) == size:
        return mask
    return cv2.resize(mask.astype(np.float32), size, interpolation=cv2.INTER_LINEAR) >= 0.5


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    """A region is its outline filled: a still patch inside a moving area belongs to it."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    filled = np.zeros(mask.shape, np.uint8)
    cv2.drawContours(filled, contours, -1, 1, thickness=cv2.FILLED)
    return filled.astype(bool) | mask


def _merge_small(labels: np.ndarray, big: list[int], small: list[int]) -> np.ndarray:
    """Relabel each small component, whole, as the big one nearest to it (nearest by the least
    distance from any of its pixels: a component between two big ones is not shared out)."""
    if not small:
        return labels
    out = labels.copy()
    dists = [cv2.distanceTransform((labels != k).astype(np.uint8), cv2.DIST_L2, 3) for k in big]
    for k in small:
        sel = labels == k
        out[sel] = big[int(np.argmin([float(d[sel].min()) for d in dists]))]
    return out
