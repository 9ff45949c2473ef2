"""The coarse clip the labels are solved on, its dominant periods, and the output loop length.

Liao 2013 searches every period; a few labels keep the graph cut small, so the candidates are
the clip's dominant periods: each moving block's best lag of its temporal autocorrelation (the
least mean squared difference between the block and itself ``p`` frames later, the smallest
lag within a margin of the best so that twice a period never stands for it), voted by how much
the block moves. The output loop length is common to every pixel: the least common multiple of
the chosen periods is usually far too long (23, 37, 50 -> 42,550 frames), so the shortest length
that holds a whole number of each period's loops within ``STRETCH`` is used, and each pixel's
loop is played that little faster or slower."""
from __future__ import annotations

import cv2
import numpy as np

from installation.errors import UserError

COARSE_SIDE = 48     # cells along the long side of the grid the labels are solved on
MIN_PERIOD = 8       # frames: shorter "loops" are flicker, not motion
MIN_PAIRS = 1 / 3    # share of the clip's frames a lag is measured on: fewer find chance minima
MOVING = 6.0 / 255   # a cell moves when its frame steps' MOVING_PERCENTILE is over this
MOVING_PERCENTILE = 90  # a motion that crosses a cell for a tenth of the clip still counts
BEST_MARGIN = 1.15   # a smaller lag within this factor of the least difference wins
MAX_CANDIDATES = 4   # periods kept as labels
MIN_VOTE = 0.05      # share of the moving cells' votes a period needs
STRETCH = 0.005      # largest relative change of a pixel's period to fit the output length
MAX_LOOP = 3000      # frames: the longest output loop searched


def coarse_clip(frames: np.ndarray) -> tuple[np.ndarray, int]:
    """(N, h, w, 3) float32 in [0, 1], area-averaged by a whole factor to about
    ``COARSE_SIDE`` cells on the long side, and that factor (pixels a cell)."""
    n, rows, cols = frames.shape[:3]
    factor = max(1, int(np.ceil(max(rows, cols) / COARSE_SIDE)))
    size = (max(1, cols // factor), max(1, rows // factor))
    whole = frames[:, :size[1] * factor, :size[0] * factor]
    out = np.stack([cv2.resize(f, size, interpolation=cv2.INTER_AREA) for f in whole])
    return out.reshape(n, size[1], size[0], -1).astype(np.float32) / 255.0, factor


def frame_steps(video: np.ndarray) -> np.ndarray:
    """(N - 1, h, w) colour distance of each cell from one frame to the next."""
    return np.linalg.norm(np.diff(video, axis=0), axis=-1)


def motion(video: np.ndarray) -> np.ndarray:
    """(h, w) how much each cell moves: the ``MOVING_PERCENTILE`` of its frame steps, so that
    sensor noise (every step small) is told from a motion that passes now and then."""
    return np.percentile(frame_steps(video), MOVING_PERCENTILE, axis=0)


def moving_cells(video: np.ndarray) -> np.ndarray:
    return motion(video) > MOVING


def lag_differences(video: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """(len(lags), h, w) mean squared colour difference of each cell with itself ``lag`` later."""
    return np.stack([((video[p:] - video[:-p]) ** 2).sum(-1).mean(0) for p in lags])


def candidate_periods(video: np.ndarray, max_period: int | None = None) -> list[int]:
    """The clip's dominant periods (frames), most voted first; [] when nothing moves."""
    n = video.shape[0]
    top = int(n * (1 - MIN_PAIRS)) if max_period is None else max_period
    lags = np.arange(MIN_PERIOD, max(MIN_PERIOD, top) + 1)
    moving = moving_cells(video)
    if not moving.any() or lags[-1] >= n - 1:
        return []
    diff = lag_differences(video, lags)[:, moving]            # (lags, cells)
    least = diff.min(0)
    best = np.argmax(diff <= least * BEST_MARGIN + 1e-9, axis=0)
    # the first lag within the margin may sit on the way down into the minimum: walk down
    for _ in range(len(lags)):
        nxt = np.minimum(best + 1, len(lags) - 1)
        down = diff[nxt, np.arange(diff.shape[1])] < diff[best, np.arange(diff.shape[1])]
        if not down.any():
            break
        best = np.where(down, nxt, best)
    weight = motion(video)[moving]
    votes = np.bincount(best, weights=weight, minlength=len(lags))
    smooth = np.convolve(votes, [1, 1, 1], mode="same")  # a period's vote spills to +-1 frame
    chosen: list[int] = []
    total = votes.sum()
    for k in np.argsort(-smooth, kind="stable"):
        if smooth[k] < MIN_VOTE * total or len(chosen) == MAX_CANDIDATES:
            break
        if all(abs(int(lags[k]) - c) > 1 for c in chosen):
            lo, hi = max(0, k - 1), min(len(lags), k + 2)
            chosen.append(int(lags[lo + np.argmax(votes[lo:hi])]))
    return chosen


def loop_length(periods: list[int]) -> int:
    """The common output length: the shortest from the longest period up to ``MAX_LOOP`` that
    fits a whole number of each period within ``STRETCH``, else the one that fits best."""
    ps = np.array(sorted(set(periods)), float)
    if ps.size == 0:
        raise UserError("no period to loop")
    lengths = np.arange(int(ps.max()), max(int(ps.max()), MAX_LOOP) + 1)
    counts = np.maximum(1, np.rint(lengths[:, None] / ps[None]))
    stretch = np.abs(lengths[:, None] / (counts * ps[None]) - 1).max(1)
    fits = np.flatnonzero(stretch <= STRETCH)
    return int(lengths[fits[0]] if fits.size else lengths[np.argmin(stretch)])
