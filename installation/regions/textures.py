"""One texture per region: its own graph (features restricted to its area) and its own player.

The static background shows a still frame (the most typical one: nearest the per-pixel median)
or the global texture. The renderer composites regions over the background through feathered
masks, so a boundary that lies on static picture shows no seam.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from installation.errors import UserError
from installation.regions.region import Region
from installation.texture.analysis import Analysis, Progress, TextureParams, analyze_features
from installation.texture.features import frame_features
from installation.texture.player import Sequence, Step

BACKGROUNDS = ("still", "texture")


@dataclass(frozen=True)
class RegionTexture:
    region: Region
    analysis: Analysis


def analyze_regions(frames: np.ndarray, regions: list[Region], params: TextureParams,
                    progress: Progress | None = None) -> list[RegionTexture]:
    """Each region's own analysis: distances only see the pixels inside its mask
    (``progress``: each region's stages, as :func:`analyze_features` reports them)."""
    out = []
    for r in regions:
        feats = frame_features(frames, params.feature_width, mask=r.mask)
        if feats.shape[1] == 0:
            raise UserError(f"region {r.id} is smaller than one feature pixel; enlarge it")
        out.append(RegionTexture(r, analyze_features(feats, params, progress=progress)))
    return out


def still_frame(frames: np.ndarray, step: int | None = None) -> int:
    """The frame closest to the per-pixel median of the clip: the most typical still."""
    step = step or max(1, len(frames) // 64)
    sample = frames[::step].astype(np.float32)
    median = np.median(sample, axis=0)
    dist = [float(np.mean(np.abs(f.astype(np.float32) - median))) for f in frames]
    return int(np.argmin(dist))


def background_steps(kind: str, count: int, frames: np.ndarray,
                     global_sequence: Sequence | None) -> list[Step]:
    if kind == "still":
        k = still_frame(frames)
        return [Step(k, k, 0.0)] * count
    if kind == "texture":
        if global_sequence is None:
            raise UserError("a texture background needs the global sequence")
        return global_sequence.steps
    raise UserError(f"background must be one of {', '.join(BACKGROUNDS)}, not {kind!r}")


def region_masks(regions: list[Region], size: tuple[int, int]) -> list[np.ndarray]:
    """Renderer masks: the background (all ones) first, then each region's hard mask."""
    w, h = size
    return [np.ones((h, w), np.float32)] + [r.mask.astype(np.float32) for r in regions]
