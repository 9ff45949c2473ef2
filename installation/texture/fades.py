"""How long each jump's crossfade is: a dissolve between unlike pictures is a double exposure.

A crossfade hides a jump between two pictures that nearly agree: for a few frames the eye sees
one picture blur into the next. Where they disagree where something moves (a walker in one,
the empty street in the other), the same dissolve shows both at once, half transparent: a
ghost, far worse than the jump itself. So a jump a -> b fades for the full K frames while
frame b is within ``FULL`` frame steps of the frame a+1 it replaces (on the analysis' feature
distances, one step being the clip's median distance between consecutive frames), cuts from
``CUT`` steps on, and fades proportionally shorter in between. On the street scene
(fixtures/scenes.py) at 1 jump/s with a 3-frame crossfade this takes the double-exposed share
of the output from 0.41 to 0.20 per thousand pixels, cutting 9% of the jumps
(benchmarks/quality.py, "ghost").
"""
from __future__ import annotations

from typing import Callable

import numpy as np

FULL = 1.0  # frame steps up to which a jump gets its whole crossfade (like one frame step)
CUT = 2.0  # frame steps from which a jump is a cut: a dissolve would show two pictures


def fade_length(steps: float, crossfade: int) -> int:
    """The fade length of a jump whose two sides are ``steps`` frame steps apart."""
    if crossfade <= 0 or steps >= CUT:
        return 0
    if steps <= FULL:
        return crossfade
    return int(round(crossfade * (CUT - steps) / (CUT - FULL)))


def jump_fades(distance: np.ndarray, crossfade: int) -> Callable[[int, int], int]:
    """Each jump's fade length (from, to) on a clip's N x N feature distances."""
    n = distance.shape[0]
    steps = np.diagonal(distance, 1)
    step = float(np.median(steps)) if steps.size else 1.0

    def fades(src: int, dst: int) -> int:
        after = min(src + 1, n - 1)
        return fade_length(float(distance[after, dst]) / max(step, 1e-12), crossfade)

    return fades
