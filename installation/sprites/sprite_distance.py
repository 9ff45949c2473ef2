"""Distances between sprites, not frames: the sprite is somewhere else in every frame, so each
crop is laid in one window with its centroid at the centre and compared there, alpha-weighted.

Features are the window's premultiplied colour and its alpha, shrunk by a whole factor: a pixel
the sprite does not cover adds nothing to the colour, so colour only counts where the sprite
is, and alpha compares the outlines. The distances are the texture core's (Gram matrix), the
dynamics filter and the transition cost are applied per pair of stretches of the repertoire (a
window never runs from the source frames into the flipped ones), and each frame keeps its
cheapest jumps as candidates: the direction tables are solved on those (a few dozen per frame
instead of all, which is what makes 3,600 frames and 34 tables quick).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from installation.texture.control import mean_cost
from installation.texture.distance import (
    apply_transition_rules,
    filter_dynamics,
    pairwise_distances,
)
from installation.texture.features import downsample_factor

if TYPE_CHECKING:  # the CLI reads FEATURE_WIDTH for its help, which needs no OpenCV
    from installation.sprites.extract import SpriteClip

FEATURE_WIDTH = 32  # a sprite's window is a small part of a frame: this much is enough to match
CANDIDATES = 48  # cheapest jumps kept per frame, besides the natural successor
JUMP_COST = 2.0  # what any jump adds to its C^p, in mean costs (see transition_costs)


def aligned_features(clip: SpriteClip, feature_width: int) -> np.ndarray:
    """R x d float32: each repertoire frame's crop centred on its centroid in a common window,
    premultiplied BGR and alpha in 0..1, shrunk by a whole factor to about ``feature_width``."""
    import cv2
    ext = clip.extents()[clip.repertoire_present()] if clip.present.any() else clip.extents()
    half_w = int(np.ceil(max(-ext[:, 0].min(), ext[:, 2].max())))
    half_h = int(np.ceil(max(-ext[:, 1].min(), ext[:, 3].max())))
    win_w, win_h = 2 * half_w + 1, 2 * half_h + 1
    f = downsample_factor(win_w, win_h, feature_width)
    fw, fh = max(win_w // f, 1), max(win_h // f, 1)
    win_w, win_h = fw * f, fh * f
    out = np.zeros((clip.n, fh * fw * 4), np.float32)
    for i in range(clip.n):
        if not clip.present[i]:
            continue
        crop = clip.crops[i].astype(np.float32) * np.float32(1 / 255)
        # the centroid lands on the window's centre to the sub-pixel (the crop is
        # premultiplied, so bilinear resampling is right): a pose that comes back at another
        # place, a fraction of a pixel off the grid, is not charged for that fraction
        ax, ay = clip.centroid[i] - clip.origin[i]
        shift = np.float32([[1, 0, win_w // 2 - ax], [0, 1, win_h // 2 - ay]])
        window = cv2.warpAffine(crop, shift, (win_w, win_h), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        out[i] = cv2.resize(window, (fw, fh), interpolation=cv2.INTER_AREA).reshape(-1)
    if not clip.mirrored:
        return out
    flipped = out.reshape(clip.n, fh, fw, 4)[:, :, ::-1].reshape(clip.n, -1)
    return np.concatenate([out, flipped])


def noise_distance(clip: SpriteClip, features: np.ndarray) -> float:
    """The distance the camera's noise alone puts between two pictures of one pose (median
    over the frames): each feature's colour carries the noise ``clip.noise`` (grey levels)
    times its alpha, shrunk by the window's averaging, in both pictures. A return closer than
    a few of these is the same pose again; the refusal and the fades measure against it."""
    present = np.flatnonzero(clip.present)
    if not len(present) or clip.noise <= 0:
        return 0.0
    x = features[present].reshape(len(present), -1, 4)
    alpha = x[..., 3]
    crop_px = np.array([(clip.crops[i][..., 3] > 127).sum() for i in present], np.float64)
    feat_px = np.maximum((alpha > 0.5).sum(axis=1), 1)
    per_feature = np.sqrt(np.maximum(feat_px / np.maximum(crop_px, 1.0), 1e-6))  # ~1 / f
    sigma = clip.noise / 255.0 * per_feature
    return float(np.median(np.sqrt(2 * 3 * (alpha.astype(np.float64) ** 2).sum(axis=1))
                           * sigma))


@dataclass(frozen=True)
class SpriteCosts:
    """The repertoire's transition costs, as candidate lists.

    ``dst[i]`` are frame i's candidates (its successor first where it has one), ``cost_p[i]``
    their C^p (+inf pads rows with fewer). ``step`` is the mean distance between consecutive
    frames, ``unit`` the mean finite non-zero C^p (the scale of the control terms)."""

    dst: np.ndarray  # R x K int64
    cost_p: np.ndarray  # R x K float64
    cost: np.ndarray  # R x K float64, C itself
    step: float
    unit: float
    noise: float = 0.0  # what the camera's noise alone makes of one pose (noise_distance)

    @property
    def frames(self) -> int:
        return self.dst.shape[0]


def transition_costs(features: np.ndarray, segments: list[tuple[int, int]],
                     present: np.ndarray, taps: int, min_gap: int, p: float,
                     candidates: int = CANDIDATES, jump_cost: float = JUMP_COST,
                     noise: float = 0.0) -> SpriteCosts:
    """C[i -> j] = D'[i+1, j] over a repertoire made of ``segments`` (stretches of
    continuous video, [start, end)), each stretch's last frame a dead end; frames not
    ``present`` are never landed on, and a frame whose successor is absent is a dead end.

    Every jump's C^p gets ``jump_cost`` mean costs more: the direction term rewards frames that
    move a little better the way asked on every frame, and without a price per jump the sprite
    would hop between near-identical frames many times a second, scrambling its own motion
    (a wagging tail) for a degree of heading."""
    d = pairwise_distances(features)
    r = d.shape[0]
    cost = np.full((r, r), np.inf, np.float32)
    for a0, a1 in segments:
        for b0, b1 in segments:
            filt = filter_dynamics(np.ascontiguousarray(d[a0:a1, b0:b1]), taps)
            block = cost[a0:a1, b0:b1]
            block[:-1] = filt[1:]
            if (a0, a1) == (b0, b1):
                apply_transition_rules(block, 0, 0, a1 - a0, min_gap)
    absent = ~np.asarray(present, bool)
    cost[:, absent] = np.inf
    cost[absent] = np.inf
    steps = [d[i, i + 1] for a0, a1 in segments for i in range(a0, a1 - 1)
             if present[i] and present[i + 1]]
    step = float(np.mean(steps)) if steps else 0.0
    k = min(candidates, r - 1)
    rows = np.arange(r)
    succ = np.minimum(rows + 1, r - 1)
    has_succ = cost[rows, succ] == 0.0
    jumps = cost.copy()
    jumps[rows[has_succ], succ[has_succ]] = np.inf  # the successor goes first, by itself
    pick = np.argpartition(jumps, k - 1, axis=1)[:, :k] if k > 0 else np.zeros((r, 0), int)
    dst = np.concatenate([succ[:, None], pick], axis=1).astype(np.int64)
    c = np.concatenate([np.where(has_succ, 0.0, np.inf)[:, None],
                        np.take_along_axis(jumps, pick, axis=1)], axis=1).astype(np.float64)
    cost_p = np.power(c, p)
    unit = mean_cost(cost_p)
    cost_p[:, 1:] += jump_cost * unit
    return SpriteCosts(dst=dst, cost_p=cost_p, cost=c, step=step, unit=unit, noise=noise)
