"""The paper's jump rule at a given rate: the reference the selection rule is measured against.

P ~ exp(-F / sigma) over the whole row, pruned to the row's local maxima above the prune
threshold (the natural successor kept), with sigma searched so that random play jumps as often
as asked. Used by ``benchmarks/quality.py`` and the quality tests, never to play.
"""
from __future__ import annotations

import numpy as np

from installation.texture.analysis import Analysis
from installation.texture.probabilities import TransitionGraph, choose_sigma, probabilities, prune
from installation.texture.rate import fit_sigma


def paper_graph(a: Analysis, per_frame: float) -> TransitionGraph:
    """The paper's graph on the analysis ``a`` (no control term) whose random play jumps
    ``per_frame`` times per output frame, or the closest rate it reaches."""
    future = a.future_matrix()
    recovery = (np.power(a.distance, a.params.p, dtype=np.float64)
                + a.params.alpha * a.future.min_cost[None, :])
    fallback = int(np.argmin(a.future.min_cost))
    unit = choose_sigma(a.cost, 1.0, a.params.p)
    return fit_sigma(lambda sigma: prune(probabilities(future, sigma), a.params.prune_threshold,
                                         recovery), per_frame, unit, fallback=fallback)[1]
