"""The jump selection of random play: as often as asked, as varied as the paper, less visible.

The paper samples every row by P ~ exp(-F / sigma), sigma raised until random play jumps as
often as asked. That play is varied (it wanders over most of the clip) but takes mediocre jumps
about as often as the best. A rule that only takes the best jumps is less visible but, on real
clips, closes into one short loop of 15-30 frames and plays it forever: a GIF, not a texture.

So the paper's play at the asked rate is the *reference* for variety, and the flow program
(:mod:`installation.texture.flow_program`) finds the least visible play that is at least about
as even over the clip as the reference, jumps at the same rate, never lets one jump take more
than ``CAP`` of the jumps (or the reference's own top share, where a clip has so few), and
waits ``dwell`` frames after each landing. Its candidates are each row's local minima of the
future cost F (the jumps the paper could take), at most ``PER_ROW`` a row, none scoring above
``WORST_JUMP`` frame steps, inside the part of the clip from which play can always come back.

Where the paper's rule cannot reach the asked rate on a clip (its good jumps are few), the
texture aims at the rate the paper reaches, and says so (:attr:`Selection.reach`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from installation.texture.flow_program import Flows, Jumps, Variety, solve_flows
from installation.texture.probabilities import JumpOptions, TransitionGraph
from installation.texture.rate import fit_sigma, stationary_visits

WORST_JUMP = 3.0  # candidate jumps score at most this many mean frame steps
PER_ROW = 4  # the best-scoring candidates kept per frame
CAP = 0.2  # the largest share of all jumps one jump may take (unless the reference takes more)
REACH = 0.1  # the paper's rate within this share of the asked one: the rate is reachable
MIN_SHARE = 1e-9  # jump shares under this (as fractions of the play) are solver noise


@dataclass(frozen=True)
class Selection:
    """What chose a graph: the reference (the paper's sigma and rate), the rate aimed at, and
    whether the asked rate was out of the clip's reach."""

    reference_sigma: float
    reference_rate: float  # jumps per frame of the paper's play
    target_rate: float  # jumps per frame aimed at
    reach: str | None  # "below" / "above": the asked rate is out of reach that way; None: in
    variety_missed: float  # share of the reference's variety the play falls short of


def candidate_jumps(options: JumpOptions, step: float, dwell: int) -> Jumps | None:
    """The jumps the flow program may use (see the module), over frames 0..L where L is the
    last frame that can jump; None if no jump can be taken without running into the end."""
    s, d, w = best_per_row(*scored_jumps(options, step))
    while s.size:
        last = int(s.max())
        back = closed_part(s, d, last)  # play landing past L would run off the end
        ok = back & (d + dwell <= last)
        if ok.all():
            return Jumps(n=last + 1, src=s, dst=d, weight=w)
        s, d, w = s[ok], d[ok], w[ok]
    return None


def scored_jumps(options: JumpOptions, step: float):
    """(src, dst, weight) of the options that are jumps scoring at most ``WORST_JUMP`` frame
    steps (weight: the score in frame steps), sorted by source, then weight."""
    src, dst = options.src, options.dst
    ok = (dst != src + 1) & (options.score <= WORST_JUMP * max(step, 1e-12))
    s, d = src[ok], dst[ok]
    w = options.score[ok] / max(step, 1e-12)
    order = np.lexsort((w, s))
    return s[order], d[order], w[order]


def best_per_row(s: np.ndarray, d: np.ndarray, w: np.ndarray):
    """The ``PER_ROW`` best of each source's jumps (the input sorted as scored_jumps sorts)."""
    keep = np.arange(s.size) - np.searchsorted(s, s) < PER_ROW
    return s[keep], d[keep], w[keep]


def closed_part(s: np.ndarray, d: np.ndarray, last: int) -> np.ndarray:
    """Which jumps lie in the part of the clip that play from ``last`` can reach and come back
    from (the strongly connected component of ``last``, play running forward between jumps)."""
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components
    n = last + 1
    inside = (s <= last) & (d <= last)
    a = np.concatenate([np.arange(n - 1), s[inside]])
    b = np.concatenate([np.arange(1, n), d[inside]])
    _, label = connected_components(sparse.csr_matrix((np.ones(a.size), (a, b)), shape=(n, n)),
                                    connection="strong")
    keep = np.zeros(s.size, bool)
    keep[inside] = (label[s[inside]] == label[last]) & (label[d[inside]] == label[last])
    return keep


def flow_graph(options: JumpOptions, jumps: Jumps, flows: Flows, dwell: int) -> TransitionGraph:
    """The chain whose stationary flow is ``flows``: a free frame i jumps along e with chance
    f_e / F_i and plays on otherwise; the program's last frame always jumps; frames play never
    reaches free (only in a dwell, or never) play on."""
    n, last = options.n, jumps.n - 1
    take = flows.jump > MIN_SHARE
    s, d, f = jumps.src[take], jumps.dst[take], flows.jump[take]
    free = np.zeros(n)
    free[:jumps.n] = flows.free
    out = np.bincount(s, weights=f, minlength=n)
    has = out > 0
    prob_jump = f / np.where(has, np.maximum(free, out), 1.0)[s]
    stay = np.where(has, 1.0 - out / np.maximum(np.maximum(free, out), 1e-300), 1.0)
    stay[last] = 0.0 if has[last] else stay[last]
    succ = np.arange(n - 1)
    succ = succ[stay[succ] > 0]
    src = np.concatenate([s, succ])
    dst = np.concatenate([d, succ + 1])
    prob = np.concatenate([prob_jump, stay[succ]])
    order = np.lexsort((dst, src))
    src, dst, prob = src[order], dst[order], prob[order]
    total = np.bincount(src, weights=prob, minlength=n)
    prob = prob / total[src]
    ptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=ptr[1:])
    recovery = options.recovery.copy()
    recovery[ptr[1:] > ptr[:-1]] = -1
    return TransitionGraph(n=n, src=src.astype(np.int32), dst=dst.astype(np.int32),
                           prob=prob.astype(np.float32), ptr=ptr,
                           recovery=recovery.astype(np.int32), dwell=dwell)


def fit_selection(options: JumpOptions, target: float, step: float, unit: float,
                  threshold: float, dwell: int, variety: float, start: int = 0,
                  fallback: int = 0,
                  tick: Callable[[], None] = lambda: None
                  ) -> tuple[TransitionGraph, Selection] | None:
    """The least visible graph at ``target`` jumps per frame with the variety of the paper's
    rule there (see the module). ``unit`` is sigma's unit and ``threshold`` the prune
    threshold of the paper's rule; ``step`` the clip's mean distance between consecutive
    frames; ``dwell`` the frames to run on after each landing; ``variety`` the share of the
    reference's variety to keep. Where no flow can be found (no
    jump can be taken without running into the end, as early in a recording), the paper's own
    graph with the dwell; None where even that has no jump."""
    sigma, paper, per_frame = fit_sigma(lambda s: options.graph(s, threshold), target, unit,
                                        start=start, fallback=fallback, tick=tick)
    reach = None
    if abs(per_frame - target) > REACH * target:
        reach = "below" if target < per_frame else "above"
        target = per_frame
    _, visits, _, _, flow = stationary_visits(paper, start, fallback)
    top = float(flow.max()) if flow.size else 0.0
    jumps = candidate_jumps(options, step, dwell)
    tick()
    flows = None if jumps is None else solve_flows(jumps, target, dwell,
                                                   Variety.of(visits, variety), max(CAP, top))
    tick()
    if flows is None or flows.rate <= 0:
        if paper.jump_count == 0:
            return None
        return options.graph(sigma, threshold, dwell), Selection(sigma, per_frame, target,
                                                                 reach, 0.0)
    graph = flow_graph(options, jumps, flows, dwell)
    return graph, Selection(sigma, per_frame, target, reach, flows.variety_missed)


def reach_note(selection: Selection | None, asked: float, fps: float) -> str | None:
    """One line for a person where the asked rate (jumps per second) is out of the clip's
    reach; None where it is in reach."""
    if selection is None or selection.reach is None:
        return None
    can = selection.reference_rate * fps
    if selection.reach == "below":
        return (f"this clip cannot jump less than {can:.2g} times a second (asked {asked:g}): "
                f"its good jumps are few; it plays at {can:.2g}")
    return (f"this clip cannot jump more than {can:.2g} times a second (asked {asked:g}) "
            f"without visible cuts; it plays at {can:.2g}")
