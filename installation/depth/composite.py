"""Depth for what the flat renderer composites: regions of different source frames, each
crossfading on its own, laid over one another through their masks.

The colour picture of a frame with regions is made by the renderer; the portrait needs the
depth of the same picture, pixel for pixel. Masks are taken hard (over a half): a feathered
edge blends colours well, but a depth half way between a body and the wall is a surface that
is not there. A crossfade blends the depths of its two frames where both measured; where
either did not, the pixel stays unmeasured (the portrait fills it from the background).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

Part = tuple[np.ndarray, int, int | None, float]  # (mask, frame a, frame b or None, weight)


def blend_depth(a: np.ndarray, b: np.ndarray, weight: float) -> np.ndarray:
    """``a`` towards ``b`` by ``weight`` (uint16 mm), 0 where either is unmeasured."""
    mixed = np.rint((1.0 - weight) * a.astype(np.float32) + weight * b.astype(np.float32))
    return np.where((a > 0) & (b > 0), mixed, 0).astype(np.uint16)


def composite_depth(parts: Sequence[Part], depth_of: Callable[[int], np.ndarray]) -> np.ndarray:
    """The depth of the composited picture: each part (in drawing order, the first covering
    everything) over the ones before it where its mask exceeds one half; ``depth_of(frame)``
    gives a source frame's depth."""
    out = None
    for mask, a, b, weight in parts:
        depth = depth_of(a) if b is None or weight <= 0.0 else blend_depth(depth_of(a),
                                                                         depth_of(b), weight)
        out = depth.copy() if out is None else np.where(mask > 0.5, depth, out)
    if out is None:
        raise ValueError("no parts to composite")
    return out
