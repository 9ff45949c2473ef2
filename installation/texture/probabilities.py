"""Jump probabilities from future costs, and pruning to a sparse transition graph."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from installation.errors import UserError


def choose_sigma(cost: np.ndarray, multiple: float, p: float) -> float:
    """sigma = (``multiple`` x the mean finite non-zero transition cost C)^p.

    The multiple is taken in the units of C (as in the paper, where P ~ exp(-D/sigma)), then
    raised to p because the future cost F sums C^p. Taking the multiple of mean(C^p) instead gives
    a temperature dominated by the many very unlike pairs: on the back-and-forth fixture a quarter
    of all jumps then reverse the motion; with this choice none do.
    """
    vals = cost[np.isfinite(cost) & (cost > 0)]
    if not vals.size:
        raise no_transition(cost)
    return sigma_from_mean(vals.mean(), multiple, p)


def no_transition(cost: np.ndarray) -> UserError:
    """Why transition costs ``cost`` leave no jump: every frame is the same picture (each cost
    0: a still clip, where "differs too much" would be the wrong advice), or no pair of frames
    is alike enough, or none is allowed."""
    finite = cost[np.isfinite(cost)]
    if finite.size and not finite.any():
        return UserError("every frame of the clip is the same picture: nothing moves, so there "
                         "is nothing to loop; record something that moves")
    return UserError("the clip has no usable transition besides plain playback "
                     "(too short, or every frame differs too much)")


def sigma_from_mean(mean: float, multiple: float, p: float) -> float:
    """sigma from the mean finite non-zero cost, as in :func:`choose_sigma`; the incremental
    analyzer keeps that mean as running sums instead of rescanning C."""
    if multiple <= 0:
        raise UserError(f"sigma multiple must be positive, got {multiple}")
    return float((multiple * mean) ** p)


def probabilities(future: np.ndarray, sigma: float) -> np.ndarray:
    """P[i -> j] ~ exp(-F[i -> j] / sigma), each row normalised (all-zero rows stay zero).

    Row minima are subtracted before exp: F values are large (sums of discounted costs) and only
    their differences within a row matter.
    """
    if sigma <= 0:
        raise UserError(f"sigma must be positive, got {sigma}")
    row_min = np.min(future, axis=1, keepdims=True)
    row_min[~np.isfinite(row_min)] = 0.0  # a row of +inf stays +inf, so all zero after exp
    # in place, one N x N temporary: F has no NaN and no -inf, so +inf - min = +inf -> exp 0
    p = np.subtract(future, row_min, dtype=np.float64)
    with np.errstate(over="ignore"):  # a huge F / sigma is -inf, exp gives 0: as it should
        p *= -1.0 / sigma
    np.exp(p, out=p)
    total = p.sum(axis=1, keepdims=True)
    np.divide(p, total, out=p, where=total > 0)
    return p


def dense_probabilities(graph: "TransitionGraph") -> np.ndarray:
    """The graph's probabilities as an N x N float32 matrix (what a plot of P shows)."""
    p = np.zeros((graph.n, graph.n), dtype=np.float32)
    p[graph.src, graph.dst] = graph.prob
    return p


@dataclass(frozen=True)
class TransitionGraph:
    """The pruned graph: for frame i, destinations dst[ptr[i]:ptr[i+1]] with probabilities.

    A frame with no outgoing transition (the last frame, or a frame that can only run into the
    dead end) has an empty row; players recover from it with ``recovery[i]``.

    ``dwell``: after a jump lands, play runs on this many frames before it may jump again
    (the rows are the chances once it may): no jump is taken while the last one's crossfade
    still shows, so no burst of jumps shows as a double exposure.
    """

    n: int
    src: np.ndarray  # int32, sorted
    dst: np.ndarray  # int32
    prob: np.ndarray  # float32, each row sums to 1
    ptr: np.ndarray  # int64, n + 1 row offsets
    recovery: np.ndarray  # int32 destination for frames with an empty row, -1 elsewhere
    dwell: int = 0  # frames after a landing in which play runs on

    def row(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        a, b = self.ptr[i], self.ptr[i + 1]
        return self.dst[a:b], self.prob[a:b]

    @property
    def jump_count(self) -> int:
        """Transitions other than the natural successor."""
        return int(np.count_nonzero(self.dst != self.src + 1))


@dataclass(frozen=True)
class JumpOptions:
    """What a row of the graph may do, independent of sigma: every local minimum of F[i, :]
    (a local maximum of P, whatever sigma) and the natural successor, each with its excess
    future cost F[i -> j] - min_k F[i -> k]; plus the recovery frame of rows with no option.

    Sigma only scales the excess, so the rate fit (:mod:`installation.texture.rate`) builds a
    graph for many sigmas from one table. Probabilities are normalised over these options: the
    same rule for the dense analysis and for the incremental analyzer's kept candidates.
    """

    n: int
    src: np.ndarray  # int64, sorted by (src, dst)
    dst: np.ndarray  # int64
    excess: np.ndarray  # float64, finite, >= 0
    recovery: np.ndarray  # int32 destination for frames with no option, -1 elsewhere
    score: np.ndarray  # float64: how visible each option's jump is (0 for the successor); see
    # :mod:`installation.texture.selection`

    def graph(self, sigma: float, threshold: float, dwell: int = 0) -> TransitionGraph:
        """P ~ exp(-excess / sigma) per row; options under ``threshold`` dropped (the successor
        is kept while it has any probability), then renormalised; played with ``dwell``."""
        if sigma <= 0:
            raise UserError(f"sigma must be positive, got {sigma}")
        with np.errstate(over="ignore"):
            w = np.exp(self.excess * (-1.0 / sigma))
        total = np.bincount(self.src, weights=w, minlength=self.n)
        p = w / np.where(total > 0, total, 1.0)[self.src]
        keep = (p > threshold) | ((self.dst == self.src + 1) & (p > 0))
        src, dst, kept = self.src[keep], self.dst[keep], p[keep]
        total = np.bincount(src, weights=kept, minlength=self.n)
        ptr = np.zeros(self.n + 1, dtype=np.int64)
        np.cumsum(np.bincount(src, minlength=self.n), out=ptr[1:])
        recovery = self.recovery.copy()
        recovery[ptr[1:] > ptr[:-1]] = -1
        return TransitionGraph(n=self.n, src=src.astype(np.int32), dst=dst.astype(np.int32),
                               prob=(kept / total[src]).astype(np.float32), ptr=ptr,
                               recovery=recovery, dwell=dwell)


def dense_options(future: np.ndarray, recovery_cost: np.ndarray,
                  score: np.ndarray) -> JumpOptions:
    """The :class:`JumpOptions` of a dense F (N x N, +inf where forbidden).
    ``recovery_cost`` (N x N, e.g. D^p + alpha m) picks where a row with no option goes;
    ``score`` (N x N) is each jump's visibility score."""
    n = future.shape[0]
    keep = np.isfinite(future)
    keep[:, 1:] &= future[:, 1:] <= future[:, :-1]
    keep[:, :-1] &= future[:, :-1] <= future[:, 1:]
    succ = np.arange(n - 1)
    keep[succ, succ + 1] = np.isfinite(future[succ, succ + 1])
    src, dst = np.nonzero(keep)
    row_min = np.min(future, axis=1)
    excess = future[src, dst] - row_min[src]
    recovery = recovery_frames(np.flatnonzero(np.bincount(src, minlength=n) == 0),
                               recovery_cost)
    return JumpOptions(n=n, src=src.astype(np.int64), dst=dst.astype(np.int64),
                       excess=excess.astype(np.float64), recovery=recovery,
                       score=np.where(dst == src + 1, 0.0, score[src, dst]).astype(np.float64))


def recovery_frames(empty: np.ndarray, recovery_cost: np.ndarray) -> np.ndarray:
    """Where each frame in ``empty`` (a row with no transition) recovers to: its cheapest
    ``recovery_cost`` entry other than itself (-1 where none is finite, and for every other
    frame)."""
    recovery = np.full(recovery_cost.shape[0], -1, dtype=np.int32)
    if empty.size:
        rc = recovery_cost[empty].copy()
        rc[np.arange(empty.size), empty] = np.inf
        best = np.argmin(rc, axis=1)
        ok = np.isfinite(rc[np.arange(empty.size), best])
        recovery[empty[ok]] = best[ok]
    return recovery


def prune(p: np.ndarray, threshold: float, recovery_cost: np.ndarray) -> TransitionGraph:
    """Keep each row's local maxima above ``threshold`` (after normalising) and the natural
    successor where it has any probability, then renormalise.

    Local maxima matter because a good jump has neighbours that are nearly as good (j-1, j+1);
    keeping all of them would only spread probability over near-duplicates of one jump.
    ``recovery_cost`` (N x N, e.g. D^p + alpha m) picks where a frame with an empty row goes.
    """
    n = p.shape[0]
    keep = p > threshold
    keep[:, 1:] &= p[:, 1:] >= p[:, :-1]
    keep[:, :-1] &= p[:, :-1] >= p[:, 1:]
    succ = np.arange(n - 1)
    keep[succ, succ + 1] |= p[succ, succ + 1] > 0
    kept = np.where(keep, p, 0.0)
    total = kept.sum(axis=1)
    src, dst = np.nonzero(kept)
    prob = (kept[src, dst] / total[src]).astype(np.float32)
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=ptr[1:])
    recovery = recovery_frames(np.flatnonzero(total == 0), recovery_cost)
    return TransitionGraph(n=n, src=src.astype(np.int32), dst=dst.astype(np.int32), prob=prob,
                           ptr=ptr, recovery=recovery)
