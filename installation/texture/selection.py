"""The jump selection rule of random play: jump only where a jump is good, as often as asked.

The paper samples every row by P ~ exp(-F / sigma). To reach a jump rate, sigma must grow until
enough probability leaks off the natural successor, and then it leaks everywhere: mediocre jumps
are taken about as often as the best ones. Here the decision is split in two instead:

- *where* to jump: only the options whose jump scores at most ``limit`` (the score is the jump's
  filtered transition cost C: how far what the jump shows is from what the viewer expected,
  over a few frames around it), each row's local minima of F only;
- *how often*: a frame that has such a jump takes it with probability ``q``, and otherwise plays
  on. The chain must never run into the dead end, so the last frame that can jump always jumps,
  and no jump lands beyond it: random play then stays inside a stretch it can always leave.

``limit`` and ``q`` are fitted to the asked rate (:func:`fit_selection`), with the jump rate
of the chain computed exactly (:mod:`installation.texture.rate`). Among the limits that reach
the rate, the one whose played jumps score least on average wins: a higher limit lets in worse
jumps, but a lower one can force the last frame's jump, which may be worse still.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from installation.texture.probabilities import JumpOptions, TransitionGraph
from installation.texture.rate import stationary_jumps

GOOD_JUMP = 2.0  # a jump scoring above this many mean frame steps is a visible cut
LIMITS = 32  # limits tried, from the best jump's score to GOOD_JUMP steps
STEPS = 14  # bisection steps on q (2% of the rate, or the q interval exhausted)
CLOSE = 0.02  # relative rate error that ends the bisection
NEAR = np.log(1.15)  # out of reach: rates within 15% of the closest count as equally close
CANDIDATES = 6  # feasible limits, lowest first, whose fitted q is compared by mean score


@dataclass(frozen=True)
class Selection:
    """A fitted selection: the graph, its limit and jump probability, and what it does."""

    graph: TransitionGraph
    limit: float  # the worst jump score allowed (feature distance)
    probability: float  # q: the chance that a frame with a good jump takes it
    per_frame: float  # expected jumps per output frame
    mean_score: float  # expected mean score of the jumps played (feature distance)


def selection_graph(options: JumpOptions, limit: float, q: float) -> TransitionGraph | None:
    """The graph that jumps along options scoring <= ``limit`` with probability ``q`` (the last
    frame that can jump: always), split evenly over a row's allowed jumps; None if no option
    is allowed. Rows left empty go to ``options.recovery`` (see :func:`candidates`)."""
    n, src, dst = options.n, options.src, options.dst
    jump = dst != src + 1
    allowed = jump & (options.score <= limit)
    # the last frame that can jump is the last with an allowed jump back: past it, frames that
    # only jump forward would land past every way back, so nothing may land beyond it
    back = allowed & (dst <= src)
    if not back.any():
        return None
    last = int(src[back].max())
    allowed &= dst <= last
    count = np.bincount(src[allowed], minlength=n)
    take = np.where(count > 0, q, 0.0)
    take[last] = 1.0
    rows_q = take[src]
    keep = allowed | (~jump & (rows_q < 1.0))
    prob = np.where(allowed, rows_q / np.maximum(count[src], 1), 1.0 - rows_q)[keep]
    ks, kd = src[keep], dst[keep]
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(ks, minlength=n), out=ptr[1:])
    recovery = options.recovery.copy()
    recovery[ptr[1:] > ptr[:-1]] = -1
    return TransitionGraph(n=n, src=ks.astype(np.int32), dst=kd.astype(np.int32),
                           prob=prob.astype(np.float32), ptr=ptr, recovery=recovery)


def candidates(options: JumpOptions, cap: float) -> JumpOptions:
    """The options a selection up to ``cap`` can use: the successors and the jumps scoring at
    most ``cap`` (on a long clip a small share of all, so each fitted graph is cheap). A row
    left with no option recovers to its lowest-scoring one of all (the last frame, say, whose
    only options are jumps); the original recovery stays for rows that had none."""
    n, src = options.n, options.src
    order = np.lexsort((options.score, src))
    has = np.bincount(src, minlength=n) > 0
    first = np.searchsorted(src[order], np.flatnonzero(has))
    recovery = options.recovery.copy()
    recovery[has] = options.dst[order][first]
    keep = (options.dst == src + 1) | (options.score <= cap)
    return JumpOptions(n=n, src=src[keep], dst=options.dst[keep], excess=options.excess[keep],
                       recovery=recovery, score=options.score[keep])


def mean_score(options: JumpOptions, graph: TransitionGraph, start: int, fallback: int
               ) -> tuple[float, float]:
    """(jumps per frame, mean score of the jumps played) of random play on ``graph``; a
    recovery jump that is no option scores as the worst option."""
    per_frame, js, jd, flow = stationary_jumps(graph, start, fallback)
    if flow.size == 0:
        return per_frame, 0.0
    keys = options.src * options.n + options.dst
    want = js * options.n + jd
    at = np.minimum(np.searchsorted(keys, want), keys.size - 1)
    score = np.where(keys[at] == want, options.score[at], options.score.max())
    return per_frame, float(np.sum(flow * score))


def fit_selection(options: JumpOptions, target: float, step: float, start: int = 0,
                  fallback: int = 0, tick: Callable[[], None] = lambda: None
                  ) -> Selection | None:
    """The selection that jumps ``target`` times per frame with the least visible jumps.

    ``step`` is the clip's typical distance between consecutive frames: jumps scoring above
    ``GOOD_JUMP`` steps are left out while better ones exist. Where no limit and q reach the
    target (the good jumps form only short loops, or too few frames have one), the closest
    rate wins (the least visible of those about as close): the clip then jumps more or less
    often than asked rather than badly. None where no jump can be taken without running into
    the dead end (every jump lands past the last frame that has one, as early in a recording).
    """
    jump = options.dst != options.src + 1
    if not jump.any():
        return None
    best = float(options.score[jump].min())
    cap = max(GOOD_JUMP * step, best)
    options = candidates(options, cap)
    # a geometric grid from the best jump to the cap: the limits do not move when one option
    # more or less is kept (the incremental analyzer must choose as the batch does)
    limits = best * np.geomspace(1.0, cap / best, LIMITS) if best > 0 else np.geomspace(
        max(cap, 1e-12) * 1e-3, max(cap, 1e-12), LIMITS)

    def evaluate(limit: float, q: float) -> Selection | None:
        tick()  # each graph: a heartbeat for a supervised caller
        g = selection_graph(options, limit, q)
        if g is None:
            return None
        per_frame, score = mean_score(options, g, start, fallback)
        return Selection(g, float(limit), q, per_frame, score)

    feasible, ends = [], []
    for limit in limits:
        pair = [e for e in (evaluate(limit, 0.0), evaluate(limit, 1.0)) if e is not None]
        ends += pair
        # an end within CLOSE of the target reaches it (as the bisection's own stop does)
        if len(pair) == 2 and pair[0].per_frame <= target * (1 + CLOSE) and \
                target * (1 - CLOSE) <= pair[1].per_frame:
            feasible.append(bisect_q(evaluate, limit, pair[0], pair[1], target))
            if len(feasible) == CANDIDATES:
                break
    if feasible:
        return min(feasible, key=lambda s: s.mean_score)
    if not ends:
        return None
    # out of reach: the least visible of the selections within NEAR of the closest rate
    miss = [abs(np.log(max(e.per_frame, 1e-12) / target)) for e in ends]
    near = [e for e, m in zip(ends, miss) if m <= min(miss) + NEAR]
    return min(near, key=lambda s: s.mean_score)


def bisect_q(evaluate, limit: float, lo: Selection, hi: Selection, target: float) -> Selection:
    """q between lo.probability and hi.probability whose rate is ``target`` (the rate rises
    with q: more frames jump); the closest seen."""
    best = min((lo, hi), key=lambda s: abs(s.per_frame - target))
    a, b = lo.probability, hi.probability
    for _ in range(STEPS):
        if abs(best.per_frame - target) <= CLOSE * target:
            break
        mid = evaluate(limit, 0.5 * (a + b))
        if abs(mid.per_frame - target) < abs(best.per_frame - target):
            best = mid
        if mid.per_frame > target:
            b = mid.probability
        else:
            a = mid.probability
    return best
