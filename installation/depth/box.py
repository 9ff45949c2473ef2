"""The near-far box: which depths the subject occupies in one frame.

A person in front of a wall is two humps in the histogram of measured depths with a gap
between. The histogram is taken over log depth (bins 2% wide) because stereo's depth error grows
with distance: a body's spread in millimetres at 3 m would blur it at 1 m. Humps whose valley is
shallow (a face and a torso 10 cm behind it) are one body; the subject is the nearest hump that
holds a real share of the picture, so a few noisy near pixels never win over a visitor.
"""
from __future__ import annotations

import numpy as np

from installation.errors import UserError

MIN_MM, MAX_MM = 200, 20_000  # what the OAK's stereo reports at all
BIN_RATIO = 1.02  # log bins: each 2% farther than the last
MIN_SHARE = 0.005  # a hump must hold this share of the picture's pixels to be a subject
VALLEY_SPLIT = 0.3  # humps are separate bodies where the valley falls below this of the lower

_EDGES = np.exp(np.arange(np.log(MIN_MM), np.log(MAX_MM) + np.log(BIN_RATIO), np.log(BIN_RATIO)))


def parse_depth_range(text: str) -> tuple[int, int]:
    """``--depth-range A:B`` in millimetres, A < B, within what a depth camera measures."""
    try:
        a, b = (int(v) for v in text.split(":"))
    except ValueError:
        raise UserError(f"--depth-range {text!r} must look like A:B (two whole numbers of "
                        "millimetres, e.g. 500:2000)") from None
    if not 0 < a < b <= 65535:
        raise UserError(f"--depth-range {text!r} needs 0 < A < B <= 65535 (millimetres)")
    return a, b


def subject_range(depth: np.ndarray) -> tuple[int, int] | None:
    """(near, far) millimetres of the nearest body in ``depth`` (uint16 mm, 0 = unmeasured), or
    None when no hump holds :data:`MIN_SHARE` of the picture (nobody there)."""
    d = depth[(depth >= MIN_MM) & (depth <= MAX_MM)]
    if d.size < MIN_SHARE * depth.size:
        return None
    hist = np.histogram(d, _EDGES)[0].astype(np.float64)
    kernel = np.exp(-0.5 * (np.arange(-4, 5) / 1.5) ** 2)
    smooth = np.convolve(hist, kernel / kernel.sum(), mode="same")
    for lo, hi in _humps(smooth):
        if hist[lo:hi].sum() >= MIN_SHARE * depth.size:
            return int(np.floor(_EDGES[lo])), int(np.ceil(_EDGES[hi]))
    return None


def _humps(h: np.ndarray) -> list[tuple[int, int]]:
    """Bin spans [lo, hi) of the histogram's bodies, nearest first: split at the zero runs and
    at every valley lower than VALLEY_SPLIT of the smaller peak beside it."""
    peaks = [i for i in range(len(h)) if h[i] > 0 and (i == 0 or h[i] >= h[i - 1])
             and (i == len(h) - 1 or h[i] > h[i + 1])]
    if not peaks:
        return []
    cuts = []  # the valley bin between each pair of neighbouring peaks, where it splits them
    top = h[peaks[0]]
    for left, right in zip(peaks, peaks[1:]):
        valley = left + int(np.argmin(h[left:right + 1]))
        top = max(top, h[left])
        if h[valley] < VALLEY_SPLIT * min(top, h[right]):
            cuts.append(valley)
            top = 0.0
    nonzero = np.flatnonzero(h > 0)
    bounds = [int(nonzero[0]), *cuts, int(nonzero[-1]) + 1]
    spans = []
    for lo, hi in zip(bounds, bounds[1:]):
        inside = np.flatnonzero(h[lo:hi] > h.max() * 1e-6)
        if inside.size:
            spans.append((lo + int(inside[0]), lo + int(inside[-1]) + 1))
    return spans
