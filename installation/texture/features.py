"""Frame features: each frame shrunk by a whole-number factor with INTER_AREA, in float.

A whole-number factor matters: INTER_AREA at a fractional scale is an order of magnitude slower
here, and a whole factor averages exact pixel blocks, so features are a plain box filter. The
box means are taken of float pixels: averaging uint8 rounds each mean to 8 bits, an error of up
to a few percent of D at the noise floor, where the best jumps are told apart. The means are
taken of the pixel values themselves and scaled to 0..1 after (the box filter is linear): one
float product per feature, not one per pixel, which was a third of the features' time.

Frames are shrunk one at a time as they are decoded (:class:`FeatureMaker`), and each frame in
strips of rows (:func:`shrink_float`): the float copy is of one strip, never of a whole clip or
even a whole large frame, and the result is bit for bit what one resize of the whole frame gives.
"""
from __future__ import annotations

import math

import numpy as np

from installation.errors import UserError

STRIP_BYTES = 4 << 20  # float pixels converted at a time
TO_UNIT = np.float32(1.0 / 255.0)


def downsample_factor(width: int, height: int, feature_width: int) -> int:
    """The whole-number factor that brings ``width`` closest to ``feature_width`` (at least 1)."""
    if feature_width <= 0:
        raise UserError(f"feature width must be positive, got {feature_width}")
    return max(1, min(round(width / feature_width), width, height))


def to_float(image: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``image`` cast exactly to float32 into ``out``."""
    np.copyto(out, image, casting="unsafe")
    return out


def shrink_float(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``cv2.resize(image in float32, size, INTER_AREA) / 255`` of a uint8 picture, made a
    strip of rows at a time where the rows split evenly: a strip covers a whole group of output
    rows whose source rows start and end on pixel boundaries, so each output pixel sums the
    same source pixels with the same weights as in one resize of the whole picture."""
    import cv2  # where used: the CLI loads this module for its --help, which needs no OpenCV
    h, w = image.shape[:2]
    tw, th = size
    group = th // math.gcd(h, th)  # output rows per group: g * h / th source rows, a whole number
    rows = h * group // th
    per_row = w * (image.shape[2] if image.ndim == 3 else 1) * 4
    groups = max(1, STRIP_BYTES // max(1, rows * per_row))
    if rows * groups >= h or group == th:
        out = cv2.resize(to_float(image, np.empty(image.shape, np.float32)), size,
                         interpolation=cv2.INTER_AREA)
        return np.multiply(out, TO_UNIT, out=out)
    out = np.empty((th, tw) + image.shape[2:], np.float32)
    buf = np.empty((rows * groups,) + image.shape[1:], np.float32)
    for o0 in range(0, th, group * groups):
        o1 = min(th, o0 + group * groups)
        r0, r1 = o0 * h // th, o1 * h // th
        strip = to_float(image[r0:r1], buf[:r1 - r0])
        out[o0:o1] = cv2.resize(strip, (tw, o1 - o0), interpolation=cv2.INTER_AREA).reshape(
            out[o0:o1].shape)
    return np.multiply(out, TO_UNIT, out=out)


class FeatureMaker:
    """The features of one frame of a ``width`` x ``height`` clip at a time (float32, values in
    0..1): the frame cropped to a whole number of factor blocks and shrunk by the factor.

    With ``mask`` (H x W, bool or 0..1 weights) the features are restricted to the masked area:
    pixels outside weigh 0, so the distances only see that region."""

    def __init__(self, width: int, height: int, feature_width: int = 64,
                 mask: np.ndarray | None = None):
        import cv2
        f = downsample_factor(width, height, feature_width)
        self.factor = f
        self.size = (width // f, height // f)
        fw, fh = self.size
        self.weights = self.keep = None
        if mask is not None:
            m = np.asarray(mask, dtype=np.float32)[: fh * f, : fw * f]
            weights = cv2.resize(m, (fw, fh), interpolation=cv2.INTER_AREA)
            self.keep = weights.reshape(-1) > 0
            self.weights = weights.reshape(fh, fw, 1)

    def shrunk(self, frame: np.ndarray) -> np.ndarray:
        """The frame's box means (fh x fw x c float32), before any mask."""
        fw, fh = self.size
        f = self.factor
        return shrink_float(frame[: fh * f, : fw * f], self.size)

    def __call__(self, frame: np.ndarray, small: np.ndarray | None = None) -> np.ndarray:
        """The feature vector of ``frame`` (``small``: its :meth:`shrunk`, where made already)."""
        vec = self.shrunk(frame) if small is None else small
        if self.weights is not None:
            vec = (vec * self.weights).reshape(-1, vec.shape[-1] if vec.ndim == 3 else 1)
            vec = vec[self.keep]
        return vec.reshape(-1)


def frame_features(frames: np.ndarray, feature_width: int = 64,
                   mask: np.ndarray | None = None) -> np.ndarray:
    """N x d float32 features (values in 0..1) of N BGR frames held in memory (a clip file is
    better streamed: :class:`FeatureMaker` per frame as it is decoded)."""
    frames = np.asarray(frames)
    n, h, w = frames.shape[:3]
    make = FeatureMaker(w, h, feature_width, mask)
    out = None
    for k in range(n):
        vec = make(frames[k])
        if out is None:
            out = np.empty((n, vec.size), dtype=np.float32)
        out[k] = vec
    return out
