"""Sparse transition tables: the best k candidates of each frame, and the method on them.

The incremental analyzer (``incremental.py``) keeps, for every frame i, the k cheapest finite
transitions i -> j by transition cost C (the natural successor is kept apart, always), each with
the costs of its two neighbours C[i, j-1] and C[i, j+1] (+inf where those are forbidden, not yet
valid or outside the clip). Entries of C only ever go from +inf to their final value as frames
arrive, so the kept values are exact and a row's list only changes by merging new entries.

On these tables the future cost is the exact Bellman solution *restricted to the kept
transitions*, and the options of a row follow the dense rule (local minima of F, plus the
successor) with the neighbours' future costs computed from the stored neighbour costs.
What differs from dense analysis is written down in ``incremental.py``'s docstring.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from installation.texture.future_cost import FutureCost, policy_iteration
from installation.texture.probabilities import JumpOptions


@dataclass
class Candidates:
    """Per row: up to k (dst, value) pairs, padded with dst -1 / value +inf; ``extra`` arrays
    (same shape) travel with them (the neighbour costs)."""

    k: int
    dst: np.ndarray  # (n, k) int32
    val: np.ndarray  # (n, k) float32
    extra: list[np.ndarray]

    @classmethod
    def empty(cls, k: int, extras: int = 0) -> "Candidates":
        return cls(k, np.empty((0, k), np.int32), np.empty((0, k), np.float32),
                   [np.empty((0, k), np.float32) for _ in range(extras)])

    @property
    def n(self) -> int:
        return self.dst.shape[0]

    def grow(self, n: int) -> None:
        """Add empty rows up to n."""
        add = n - self.n
        if add <= 0:
            return
        self.dst = np.concatenate([self.dst, np.full((add, self.k), -1, np.int32)])
        self.val = np.concatenate([self.val, np.full((add, self.k), np.inf, np.float32)])
        self.extra = [np.concatenate([e, np.full((add, self.k), np.inf, np.float32)])
                      for e in self.extra]

    def set_rows(self, r0: int, values: np.ndarray, col0: int = 0,
                 extras: list[np.ndarray] | None = None) -> None:
        """Rows r0.. get the k smallest finite entries of ``values`` (columns col0..)."""
        dst, val, ext = top_k(values, self.k, col0, extras or [])
        r1 = r0 + values.shape[0]
        self.dst[r0:r1], self.val[r0:r1] = dst, val
        for e, x in zip(self.extra, ext):
            e[r0:r1] = x

    def merge_cols(self, r0: int, values: np.ndarray, col0: int,
                   extras: list[np.ndarray] | None = None) -> None:
        """Rows r0.. see new columns col0.. with ``values``: keep the k smallest of old and new.

        Only rows where a new value beats the current k-th are touched, so on a long clip a
        merge costs little more than the comparison.
        """
        if values.size == 0:
            return
        r1 = r0 + values.shape[0]
        worst = self.val[r0:r1].max(axis=1)
        rows = np.flatnonzero(values.min(axis=1) < worst)
        if rows.size == 0:
            return
        extras = extras or []
        cols = np.broadcast_to(np.arange(col0, col0 + values.shape[1], dtype=np.int32),
                               (rows.size, values.shape[1]))
        g = rows + r0
        both_val = np.concatenate([self.val[g], values[rows]], axis=1)
        both_dst = np.concatenate([self.dst[g], cols], axis=1)
        both_ext = [np.concatenate([e[g], x[rows]], axis=1) for e, x in zip(self.extra, extras)]
        part = np.argpartition(both_val, self.k - 1, axis=1)[:, :self.k]
        self.val[g] = np.take_along_axis(both_val, part, 1)
        dst = np.take_along_axis(both_dst, part, 1)
        dst[~np.isfinite(self.val[g])] = -1
        self.dst[g] = dst
        for e, x in zip(self.extra, both_ext):
            e[g] = np.take_along_axis(x, part, 1)

    def copy(self, n: int | None = None) -> "Candidates":
        n = self.n if n is None else n
        return Candidates(self.k, self.dst[:n].copy(), self.val[:n].copy(),
                          [e[:n].copy() for e in self.extra])

    @property
    def nbytes(self) -> int:
        return self.dst.nbytes + self.val.nbytes + sum(e.nbytes for e in self.extra)


def top_k(values: np.ndarray, k: int, col0: int = 0, extras: list[np.ndarray] = ()):
    """Per row, the k smallest finite entries: (dst int32, val float32, [extra...]), padded."""
    r, w = values.shape
    if w > k:
        part = np.argpartition(values, k - 1, axis=1)[:, :k]
    else:
        part = np.broadcast_to(np.arange(w), (r, w))
    val = np.full((r, k), np.inf, np.float32)
    dst = np.full((r, k), -1, np.int32)
    ext = [np.full((r, k), np.inf, np.float32) for _ in extras]
    kk = part.shape[1]
    val[:, :kk] = np.take_along_axis(values, part, 1)
    dst[:, :kk] = part + col0
    for out, x in zip(ext, extras):
        out[:, :kk] = np.take_along_axis(x, part, 1)
    dst[~np.isfinite(val)] = -1
    return dst, val, ext


def neighbour_costs(row_block: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """C[i, j-1] and C[i, j+1] for every entry of a full row block (+inf past the edges)."""
    left = np.full_like(row_block, np.inf)
    right = np.full_like(row_block, np.inf)
    left[:, 1:] = row_block[:, :-1]
    right[:, :-1] = row_block[:, 1:]
    return left, right


@dataclass(frozen=True)
class SparseTable:
    """What the sparse solver sees: per row the kept jumps and, apart, the successor."""

    n: int
    dst: np.ndarray  # (n, k) int64, -1 padded
    cost_p: np.ndarray  # (n, k) float64 C^p, +inf padded
    left_p: np.ndarray  # (n, k) C^p of j-1
    right_p: np.ndarray  # (n, k) C^p of j+1

    @classmethod
    def from_candidates(cls, cand: Candidates, n: int, p: float) -> "SparseTable":
        left, right = cand.extra
        return cls(n, cand.dst[:n].astype(np.int64),
                   np.power(cand.val[:n], p, dtype=np.float64),
                   np.power(left[:n], p, dtype=np.float64),
                   np.power(right[:n], p, dtype=np.float64))

    def with_successor(self) -> tuple[np.ndarray, np.ndarray]:
        """(dst, C^p) with the successor as one more column (self at +inf for the last frame)."""
        rows = np.arange(self.n)
        succ = np.where(rows < self.n - 1, rows + 1, rows)
        sc = np.where(rows < self.n - 1, 0.0, np.inf)
        dst = np.concatenate([self.dst, succ[:, None]], axis=1)
        dst = np.where(dst < 0, rows[:, None], dst)
        return dst, np.concatenate([self.cost_p, sc[:, None]], axis=1)


def sparse_initial_policy(dst: np.ndarray, cost_p: np.ndarray) -> np.ndarray:
    """The dense :func:`initial_policy` on a sparse table: forward play, the cheapest backward
    jump s -> d, and from frames after s the cheapest kept jump back to s or earlier."""
    n = dst.shape[0]
    rows = np.arange(n)
    policy = np.minimum(rows + 1, n - 1)
    back = np.where(dst <= rows[:, None], cost_p, np.inf)
    flat = int(np.argmin(back))
    s, c = divmod(flat, back.shape[1])
    if not np.isfinite(back[s, c]):
        return policy
    policy[s] = dst[s, c]
    if s + 1 < n:
        after = np.where(dst[s + 1:] <= s, cost_p[s + 1:], np.inf)
        best = np.argmin(after, axis=1)
        ok = np.isfinite(after[np.arange(after.shape[0]), best])
        policy[s + 1:][ok] = dst[s + 1:][ok, best[ok]]
    return policy


def solve_sparse(table: SparseTable, alpha: float, tolerance: float,
                 policy: np.ndarray | None = None, max_sweeps: int = 200) -> FutureCost:
    """m_i = min over kept j of C^p[i, j] + alpha m_j, by the same policy iteration as dense."""
    dst, cp = table.with_successor()
    rows = np.arange(table.n)
    if policy is None:
        policy = sparse_initial_policy(dst, cp)

    def lookup(pol):
        hit = dst == pol[:, None]
        c = np.where(hit, cp, np.inf).min(axis=1)
        return c

    log_alpha = np.log(alpha)

    def sweep(discounted):
        q = cp + discounted[dst]
        best = np.argmin(q, axis=1)
        value, to, step_cost = q[rows, best], dst[rows, best], cp[rows, best]
        # Chain step: playing forward to a later frame's best jump, w_i = min_k>=i alpha^(k-i)
        # a_k (a reverse cumulative minimum in the log domain). Plain improvement moves such a
        # change back one frame per sweep; this takes it along the whole run at once and stays
        # monotone (the values w bound the new policy's from above). Exact evaluation follows.
        with np.errstate(divide="ignore", invalid="ignore"):
            c = np.log(value) + rows * log_alpha
            w = np.exp(np.minimum.accumulate(c[::-1])[::-1] - rows * log_alpha)
        nxt = np.full(table.n, np.inf)
        nxt[:-1] = alpha * w[1:]
        fwd = nxt < value * (1 - 1e-12)
        value = np.where(fwd, nxt, value)
        to = np.where(fwd, np.minimum(rows + 1, table.n - 1), to)
        step_cost = np.where(fwd, 0.0, step_cost)
        return to, value, step_cost

    step = lookup(policy)
    # A policy entry that is no kept transition (possible only for a warm start) plays on.
    bad = ~np.isfinite(step) & (policy != np.minimum(rows + 1, table.n - 1))
    policy = np.where(bad, np.minimum(rows + 1, table.n - 1), policy)
    step = np.where(bad, lookup(policy), step)
    return policy_iteration(sweep, policy, step, alpha, tolerance, max_sweeps)


def sparse_options(table: SparseTable, fut: FutureCost, alpha: float, near: Candidates,
                   p: float) -> JumpOptions:
    """The dense rule's :class:`JumpOptions` on the kept candidates: a kept jump is an option where
    it is a local minimum of F against its true neighbours j-1, j+1 (their costs are stored with
    it); the successor always is (score 0). A frame with no option recovers to its cheapest
    D^p + alpha m_j among its ``near`` list.
    """
    n = table.n
    m = fut.min_cost
    rows = np.arange(n)
    dst = table.dst
    has = dst >= 0
    safe = np.where(has, dst, 0)
    with np.errstate(invalid="ignore"):
        f_c = np.where(has, table.cost_p + alpha * m[safe], np.inf)
        lm = np.where(has & (dst > 0), m[np.maximum(safe - 1, 0)], np.inf)
        rm = np.where(has & (dst + 1 < n), m[np.minimum(safe + 1, n - 1)], np.inf)
        f_l = table.left_p + alpha * lm
        f_r = table.right_p + alpha * rm
        f_s = np.where(rows < n - 1, alpha * m[np.minimum(rows + 1, n - 1)], np.inf)
    row_min = np.minimum(f_c.min(axis=1), f_s)
    keep = np.isfinite(f_c) & (f_c <= f_l) & (f_c <= f_r)
    keep_s = np.isfinite(f_s)
    # sorted (src, dst) pairs, the successor merged in its place
    all_dst = np.concatenate([np.where(keep, dst, n), np.where(keep_s, rows + 1, n)[:, None]], 1)
    all_f = np.concatenate([f_c, f_s[:, None]], 1)
    order = np.argsort(all_dst, axis=1, kind="stable")
    all_dst = np.take_along_axis(all_dst, order, 1)
    all_f = np.take_along_axis(all_f, order, 1)
    all_c = np.take_along_axis(np.concatenate([table.cost_p, np.zeros((n, 1))], 1), order, 1)
    sel = all_dst < n
    src = np.broadcast_to(rows[:, None], sel.shape)[sel]
    excess = all_f[sel] - row_min[src]
    recovery = np.full(n, -1, dtype=np.int32)
    empty = np.flatnonzero(np.bincount(src, minlength=n) == 0)
    if empty.size:
        nd = near.dst[empty].astype(np.int64)
        ok = nd >= 0
        with np.errstate(invalid="ignore"):
            rc = np.where(ok, np.power(near.val[empty], p, dtype=np.float64)
                          + alpha * m[np.where(ok, nd, 0)], np.inf)
        best = np.argmin(rc, axis=1)
        fine = np.isfinite(rc[np.arange(empty.size), best])
        recovery[empty[fine]] = nd[np.arange(empty.size), best][fine]
    # the score of a kept jump is its filtered cost C (the plain distance to the successor is
    # not kept per candidate here)
    return JumpOptions(n=n, src=src.astype(np.int64), dst=all_dst[sel].astype(np.int64),
                       excess=excess.astype(np.float64), recovery=recovery,
                       score=np.power(all_c[sel], 1.0 / p, dtype=np.float64))
