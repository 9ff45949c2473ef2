"""Frame features: each frame shrunk by a whole-number factor with INTER_AREA, in float.

A whole-number factor matters: INTER_AREA at a fractional scale is an order of magnitude slower
here, and a whole factor averages exact pixel blocks, so features are a plain box filter. The
box means are taken of float pixels: averaging uint8 rounds each mean to 8 bits, an error of up
to a few percent of D at the noise floor, where the best jumps are told apart.
"""
from __future__ import annotations

import cv2
import numpy as np

from installation.errors import UserError


def downsample_factor(width: int, height: int, feature_width: int) -> int:
    """The whole-number factor that brings ``width`` closest to ``feature_width`` (at least 1)."""
    if feature_width <= 0:
        raise UserError(f"feature width must be positive, got {feature_width}")
    return max(1, min(round(width / feature_width), width, height))


def frame_features(frames: np.ndarray, feature_width: int = 64,
                   mask: np.ndarray | None = None) -> np.ndarray:
    """N x d float32 features (values in 0..1) of N BGR frames.

    With ``mask`` (H x W, bool or 0..1 weights) the features are restricted to the masked area:
    pixels outside weigh 0, so the distances only see that region.
    """
    frames = np.asarray(frames)
    n, h, w = frames.shape[:3]
    f = downsample_factor(w, h, feature_width)
    fw, fh = w // f, h // f
    weights = None
    if mask is not None:
        m = np.asarray(mask, dtype=np.float32)[: fh * f, : fw * f]
        weights = cv2.resize(m, (fw, fh), interpolation=cv2.INTER_AREA)
        keep = weights.reshape(-1) > 0
        weights = weights.reshape(fh, fw, 1)
    out = None
    for k in range(n):
        block = frames[k, : fh * f, : fw * f].astype(np.float32) * np.float32(1.0 / 255.0)
        small = cv2.resize(block, (fw, fh), interpolation=cv2.INTER_AREA)
        vec = small
        if weights is not None:
            vec = (vec * weights).reshape(-1, small.shape[-1] if small.ndim == 3 else 1)[keep]
        vec = vec.reshape(-1)
        if out is None:
            out = np.empty((n, vec.size), dtype=np.float32)
        out[k] = vec
    return out
