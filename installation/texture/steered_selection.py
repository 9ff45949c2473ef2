"""Steered tables with the variety of free play: a held stick shows all it asks for, evenly.

A control table plays the paper's rule on a future cost with a control term. Held for long,
that play settles in the one cheapest loop among the frames asked for: on a disc shuttling left
and right, the stick held right showed one 16-frame loop of the clip's 200 right-moving frames
(top-jump share 1.0), a GIF again. So, as for free play (:mod:`.selection`), the play *inside*
the frames asked for is chosen by the flow program: the least visible flow that shows only
those frames, at the clip's rate, at least about as even over them as free play is there, no
jump taking more than ``CAP`` of the jumps. Where the stick's command finds play outside those
frames, the control table's own rows (the future cost with its control term) lead it in.
"""
from __future__ import annotations

import numpy as np

from installation.texture.flow_program import Jumps, Variety, solve_flows
from installation.texture.probabilities import JumpOptions, TransitionGraph
from installation.texture.rate import stationary_visits
from installation.texture.selection import (
    CAP,
    MIN_SHARE,
    best_per_row,
    flow_graph,
    scored_jumps,
)

MIN_FRAMES = 8  # fewer frames asked for than this: the control table plays as it is


def run_ends(allowed: np.ndarray) -> np.ndarray:
    """For each frame, the last frame of the run of allowed frames it lies in (-1 outside)."""
    n = allowed.size
    end = np.full(n, -1, np.int64)
    last = -1
    for i in range(n - 1, -1, -1):
        if not allowed[i]:
            last = -1
            continue
        if last < 0:
            last = i
        end[i] = last
    return end


def allowed_jumps(options: JumpOptions, step: float, dwell: int,
                  allowed: np.ndarray) -> tuple[Jumps, np.ndarray] | None:
    """The candidate jumps among the ``allowed`` frames (each row's best local minima of the
    unsteered F, as for free play), landing at least ``dwell`` frames before their run ends,
    inside the largest part of those frames that play can always come back to; and that part
    (a mask). None where no such part exists."""
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components
    s, d, w = scored_jumps(options, step)
    inside = allowed.copy()
    while inside.sum() >= MIN_FRAMES:
        end = run_ends(inside)
        keep = inside[s] & inside[d] & (d + dwell <= end[d])
        ks, kd, kw = best_per_row(s[keep], d[keep], w[keep])
        n = inside.size
        play = np.flatnonzero(inside[:-1] & inside[1:])
        graph = sparse.csr_matrix((np.ones(play.size + ks.size),
                                   (np.concatenate([play, ks]), np.concatenate([play + 1, kd]))),
                                  shape=(n, n))
        _, label = connected_components(graph, connection="strong")
        sizes = np.bincount(label[inside], minlength=label.max() + 1)
        part = inside & (label == int(np.argmax(sizes)))
        if np.array_equal(part, inside):
            if ks.size == 0:
                return None
            last = int(np.flatnonzero(part)[-1])
            return Jumps(n=last + 1, src=ks, dst=kd, weight=kw), part
        inside = part
    return None


def merge_rows(first: TransitionGraph, second: TransitionGraph,
               take_first: np.ndarray) -> TransitionGraph:
    """A graph with ``first``'s rows where ``take_first`` and ``second``'s elsewhere."""
    n = first.n
    pieces_dst, pieces_prob = [], []
    counts, recovery = np.zeros(n, np.int64), second.recovery.copy()
    for i in range(n):
        g = first if take_first[i] else second
        a, b = g.ptr[i], g.ptr[i + 1]
        pieces_dst.append(g.dst[a:b])
        pieces_prob.append(g.prob[a:b])
        counts[i] = b - a
        recovery[i] = g.recovery[i]
    ptr = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=ptr[1:])
    return TransitionGraph(n=n, src=np.repeat(np.arange(n), counts).astype(np.int32),
                           dst=np.concatenate(pieces_dst).astype(np.int32),
                           prob=np.concatenate(pieces_prob).astype(np.float32), ptr=ptr,
                           recovery=recovery.astype(np.int32), dwell=first.dwell)


def free_visits(base) -> np.ndarray:
    """Each frame's share of free play on ``base`` (the clip's free analysis): what a steered
    table's play is held to be about as even as, among its frames."""
    fallback = int(np.argmin(base.future.min_cost))
    return stationary_visits(base.graph, 0, fallback)[1]


def steered_graph(base, table, allowed: np.ndarray, options: JumpOptions,
                  visits: np.ndarray) -> TransitionGraph:
    """The graph a steered table plays (see the module): ``base`` is the clip's free analysis
    (chosen by the selection rule), ``table`` the control table's, ``allowed`` the frames the
    control asks for, ``options`` the unsteered jump options of the clip, ``visits`` free
    play's (:func:`free_visits`). The control table's own graph where the selection rule did
    not choose ``base``'s or no flow can be found."""
    sel = base.selection
    if sel is None or allowed.sum() < MIN_FRAMES:
        return table.graph
    dwell = base.params.dwell
    step = float(np.mean(np.diagonal(base.distance, 1))) if base.n > 1 else 0.0
    found = allowed_jumps(options, step, dwell, allowed)
    if found is None:
        return table.graph
    jumps, part = found
    there = np.where(part, visits, 0.0)
    if there.sum() <= 0:
        there = part.astype(np.float64)
    flows = solve_flows(jumps, sel.target_rate, dwell,
                        Variety.of(there / there.sum(), base.params.variety), CAP,
                        part[:jumps.n])
    if flows is None or flows.rate <= 0:
        return table.graph
    lp = flow_graph(options, jumps, flows, dwell)
    shown = np.zeros(base.n, bool)
    shown[:jumps.n] = flows.visits > MIN_SHARE
    return merge_rows(lp, table.graph, shown)
