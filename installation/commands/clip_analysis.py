"""Glue between a clip file and the core: decode, features, analysis, with progress."""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from capture import LoadedClip, load_clip
from installation.commands.progress import StageProgress
from installation.texture.analysis import Analysis, TextureParams, analyze_features, with_penalty
from installation.texture.control import mean_cost, parse_range, range_penalty
from installation.texture.features import frame_features


@dataclass
class ClipTexture:
    clip: LoadedClip
    features: np.ndarray
    analysis: Analysis  # unconstrained
    controlled: Analysis | None = None  # with the target-range term, when one is given
    target: tuple[int, int] | None = None  # that range, first and last frame

    @property
    def playing(self) -> Analysis:
        """The analysis that playback follows."""
        return self.controlled or self.analysis


def load_and_analyze(path: str, params: TextureParams, target: str | None = None,
                     target_weight: float = 4.0, progress: bool = True,
                     incremental: bool = False,
                     before_analysis: Callable[[np.ndarray], None] | None = None) -> ClipTexture:
    """Decode and analyse a clip; ``before_analysis(frames)`` checks what depends on the
    frames (the regions a command names) before the analysis, so a wrong option is refused at
    once, not after a progress bar."""
    decoding = StageProgress(f"decoding {os.path.basename(path)}", enabled=progress)
    try:
        clip = load_clip(path, progress=lambda done, total: decoding("decoding", done, total))
    finally:
        decoding.close()
    if clip.truncated:
        print(f"warning: {clip.describe_truncation()}", file=sys.stderr)
    params = replace(params, fps=clip.fps)  # the jump rate is per second of this clip
    span = parse_range(target, len(clip.frames)) if target is not None else None  # before the
    # analysis: a wrong range is refused at once, not after a progress bar
    if before_analysis is not None:
        before_analysis(clip.frames)
    bar = StageProgress(f"analysing {len(clip.frames)} frames", enabled=progress)
    try:
        feats = frame_features(clip.frames, params.feature_width)
        if incremental:
            from installation.texture.incremental import analyze_incrementally
            analysis = analyze_incrementally(feats, params, progress=bar)
        else:
            analysis = analyze_features(feats, params, progress=bar)
        result = ClipTexture(clip=clip, features=feats, analysis=analysis)
        if span is not None:
            a, b = span
            unit = mean_cost(analysis.cost_p)
            penalty = range_penalty(analysis.n, a, b, target_weight, unit)
            result.controlled = with_penalty(analysis, penalty)
            result.target = (a, b)
    finally:
        bar.close()
    return result
