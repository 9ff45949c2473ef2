"""One Markov step: pick the next state from a row of a transition graph.

The texture player, the N-gram text and the motion graph's random walks all draw their next
state the same way: one uniform number against the running sum of the row's weights. Weights
need not be normalised (counts work as well as probabilities), and the draw consumes exactly
one number of the generator, so a seed gives the same sequence whatever the weights' scale.
"""
from __future__ import annotations

import numpy as np


def sample_next(dst: np.ndarray, weight: np.ndarray, rng: np.random.Generator) -> int:
    """One of ``dst`` drawn with probability proportional to ``weight`` (non-negative, not all
    zero). A row of one entry still consumes a draw, so walks stay aligned across seeds."""
    cum = np.cumsum(weight, dtype=np.float64)
    k = int(np.searchsorted(cum, rng.random() * cum[-1], side="right"))
    return int(dst[min(k, len(dst) - 1)])
