"""Regions of the picture that loop independently, found from motion.

A waterfall beside a swaying tree needs two textures: one global texture would have to wait for
both to repeat together. Automatic regions come from per-pixel temporal variance: threshold
(Otsu on the standard deviation, above a noise floor), a morphological close and dilation so a
moving object's whole swept area is one blob, connected components, and components smaller than
``min_area`` merged into their nearest neighbour. What is left is a static background.
"""
from __future__ import annotations

import cv2
import numpy as np

from installation.regions.region import Region

NOISE_STD = 4.0  # grey-level standard deviation that sensor and JPEG noise stay under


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


def find_regions(frames: np.ndarray, min_area: float = 0.01, dilate_px: int | None = None,
                 max_regions: int = 8) -> list[Region]:
    """Moving regions, largest first, ids from 1 (0 is the static background)."""
    h, w = frames.shape[1:3]
    std = temporal_std(frames, step=max(1, len(frames) // 200))
    scaled = np.clip(std * (255.0 / max(float(std.max()), 1e-6)), 0, 255).astype(np.uint8)
    otsu, _ = cv2.threshold(scaled, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    level = max(otsu * float(std.max()) / 255.0, NOISE_STD)
    moving = (std > level).astype(np.uint8)
    radius = dilate_px if dilate_px is not None else max(2, round(0.02 * max(w, h)))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    moving = cv2.morphologyEx(moving, cv2.MORPH_CLOSE, kernel)
    moving = cv2.dilate(moving, kernel)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(moving, connectivity=8)
    areas = stats[1:, cv2.CC_STAT_AREA]
    if areas.size == 0:
        return []
    order = np.argsort(-areas) + 1
    big = [int(k) for k in order if stats[k, cv2.CC_STAT_AREA] >= min_area * w * h][:max_regions]
    if not big:
        big = [int(order[0])]
    merged = _merge_small(labels, big, [int(k) for k in order if int(k) not in big])
    return [Region(i + 1, _fill_holes(merged == k)) for i, k in enumerate(big)]


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    """A region is its outline filled: a still patch inside a moving area belongs to it."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    filled = np.zeros(mask.shape, np.uint8)
    cv2.drawContours(filled, contours, -1, 1, thickness=cv2.FILLED)
    return filled.astype(bool) | mask


def _merge_small(labels: np.ndarray, big: list[int], small: list[int]) -> np.ndarray:
    """Relabel each small component as the big one nearest to it."""
    if not small:
        return labels
    out = labels.copy()
    dists = []
    for k in big:
        dists.append(cv2.distanceTransform((labels != k).astype(np.uint8), cv2.DIST_L2, 3))
    nearest = np.asarray(big)[np.argmin(np.stack(dists), axis=0)]
    for k in small:
        sel = labels == k
        out[sel] = nearest[sel]
    return out
