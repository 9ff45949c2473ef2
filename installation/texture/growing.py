"""The part of the incremental analysis that runs on every appended batch (no threads here).

For a batch of b new frames (clip grows from n0 to n1 frames):

1. one matrix product ``X_new @ X[:n1].T`` gives the b new rows of D (and, D being symmetric, its
   b new columns), accumulated in float64 from the float32 features stored (each storage block is
   converted as it is multiplied) and turned into distances by the batch's own formula
   (:func:`~installation.texture.distance.distances_from_gram`), so they round as the batch's do
   however the frames arrive;
2. the rows of D' whose filter window became whole (``valid_end(n0) .. valid_end(n1)``) are
   filtered from a rolling window of the last rows of D (:func:`filter_row_block`); D' is
   symmetric, so those rows are also its new columns;
3. they give the new rows *and* columns of C (``C[i, j] = D'[i+1, j]``, with the transition rules
   applied for the clip's new length: the previous last frame stops being a dead end and gains its
   successor);
4. running sums take in the newly finite costs (count and sum of finite non-zero C, for sigma), the
   new consecutive-frame distances (the mean step), and the new backward transitions (a running
   list of the ``loop_candidates`` cheapest, the primitive loops);
5. the sparse tables take in the new entries (the k cheapest transitions of each frame by C, with
   their neighbours' costs, and the k nearest frames by D for recovery); in dense mode the N x N
   D and C are written too.

Entries of C only ever go from +inf to their final value, so nothing computed is ever revised:
each entry is computed once, when the frames its filter window needs are in.
"""
from __future__ import annotations

import numpy as np

from installation.texture.analysis import TextureParams
from installation.texture.distance import (
    GRAM_BLOCK,
    apply_transition_rules,
    centred,
    distances_from_gram,
    filter_row_block,
    squared_norms,
    valid_end,
)
from installation.texture.loops import PrimitiveLoop
from installation.texture.sparse import Candidates, neighbour_costs

CHUNK = 1024  # feature rows per storage block: growing never copies the feature matrix


class GrowingCosts:
    """Features, distances and transition costs of a clip that grows batch by batch."""

    def __init__(self, params: TextureParams, dense_limit: int, k: int):
        params.validate()
        self.params = params
        self.m = params.taps
        self.dense_limit = dense_limit
        self.n = 0
        self.dim: int | None = None
        self.origin: np.ndarray | None = None  # the first frame: features are stored centred
        self._chunks: list[np.ndarray] = []
        self.sq = np.empty(0, np.float64)  # |x_i|^2, as squared_norms gives them
        self.win = np.empty((0, 0), np.float32)  # D rows win0 .. n-1, all n columns
        self.win0 = 0
        self.D: np.ndarray | None = None  # dense mode: capacity x capacity
        self.C: np.ndarray | None = None
        self.dense = dense_limit > 0
        self.cand = Candidates.empty(k, extras=2)  # by C, with C[i, j-1], C[i, j+1]
        self.near = Candidates.empty(k)  # by D, for recovery
        self.back_c = np.empty(0, np.float32)  # the cheapest backward transitions
        self.back_i = np.empty(0, np.int32)
        self.back_j = np.empty(0, np.int32)
        self.cost_sum = 0.0  # finite non-zero C: sum and count (sigma)
        self.cost_count = 0
        self.step_sum = 0.0  # D[i, i+1], i < n-1 (the mean step)

    # --- features ---------------------------------------------------------------------------
    def _store(self, x: np.ndarray) -> None:
        pos = 0
        while pos < x.shape[0]:
            at = self.n + pos
            c, r = divmod(at, CHUNK)
            if c == len(self._chunks):
                self._chunks.append(np.empty((CHUNK, self.dim), np.float32))
            take = min(CHUNK - r, x.shape[0] - pos)
            self._chunks[c][r:r + take] = x[pos:pos + take]
            pos += take

    def gram_rows(self, x: np.ndarray, n1: int) -> np.ndarray:
        """x @ X[:n1].T in float64: the stored float32 rows are converted ``GRAM_BLOCK`` at a
        time as they are multiplied (each read once per batch; storage stays float32)."""
        x64 = x.astype(np.float64)
        g = np.empty((x.shape[0], n1), np.float64)
        for c, chunk in enumerate(self._chunks):
            base = c * CHUNK
            rows = min(CHUNK, n1 - base)
            for r0 in range(0, rows, GRAM_BLOCK):
                r1 = min(r0 + GRAM_BLOCK, rows)
                g[:, base + r0:base + r1] = x64 @ chunk[r0:r1].astype(np.float64).T
        return g

    # --- one batch ----------------------------------------------------------------------------
    def append(self, x: np.ndarray) -> None:
        x = np.ascontiguousarray(x, dtype=np.float32)
        if x.ndim != 2 or x.shape[0] == 0:
            raise ValueError("append takes one feature row or a batch of rows")
        if self.dim is None:
            self.dim = x.shape[1]
        elif x.shape[1] != self.dim:
            raise ValueError(f"features have {x.shape[1]} values, earlier frames {self.dim}")
        if self.origin is None:
            self.origin = x[0].copy()
        x = centred(x, self.origin)  # as pairwise_distances does: distances round alike
        n0, b = self.n, x.shape[0]
        n1 = n0 + b
        self._store(x)
        d_new = self._distance_rows(x, n0, n1)
        self._update_window(d_new, n0, n1)
        if self.dense and n1 > self.dense_limit:
            self.dense, self.D, self.C = False, None, None  # sparse from here on
        if self.dense:
            self._grow_dense(n1)
            self.D[n0:n1, :n1] = d_new
            self.D[:n0, n0:n1] = d_new[:, :n0].T
        k = np.arange(b)
        ok = n0 + k - 1 >= 0
        self.step_sum += float(d_new[k[ok], n0 + k[ok] - 1].astype(np.float64).sum())
        self.cand.grow(n1)
        self.near.grow(n1)
        nd = d_new.copy()
        nd[k, n0 + k] = np.inf  # a frame is not its own neighbour
        self.near.set_rows(n0, nd)
        self.near.merge_cols(0, np.ascontiguousarray(d_new[:, :n0].T), n0)
        self._new_costs(n0, n1)
        if self.dense:
            i = np.arange(max(n0 - 1, 0), n1 - 1)
            self.C[i, i + 1] = 0.0
        self.n = n1

    def _distance_rows(self, x: np.ndarray, n0: int, n1: int) -> np.ndarray:
        """D[n0:n1, :n1], the same arithmetic as :func:`pairwise_distances`."""
        sq_new = squared_norms(x)
        self.sq = np.concatenate([self.sq, sq_new])
        d = distances_from_gram(self.gram_rows(x, n1), sq_new, self.sq[:n1])
        k = np.arange(x.shape[0])
        d[k, n0 + k] = 0.0
        return d

    def _update_window(self, d_new: np.ndarray, n0: int, n1: int) -> None:
        keep = min(n0, 2 * self.m + 2)
        win = np.empty((keep + d_new.shape[0], n1), np.float32)
        if keep:
            win[:keep, :n0] = self.win[self.win.shape[0] - keep:, :n0]
            win[:keep, n0:] = d_new[:, n0 - keep:n0].T
        win[keep:] = d_new
        self.win, self.win0 = win, n0 - keep

    def _grow_dense(self, n1: int) -> None:
        cap = 0 if self.D is None else self.D.shape[0]
        if n1 <= cap:
            return
        new_cap = min(max(256, 2 * cap, n1), max(self.dense_limit, n1))
        d = np.zeros((new_cap, new_cap), np.float32)
        c = np.full((new_cap, new_cap), np.inf, np.float32)
        if cap:
            d[:cap, :cap] = self.D
            c[:cap, :cap] = self.C
        self.D, self.C = d, c

    def _new_costs(self, n0: int, n1: int) -> None:
        m, gap = self.m, self.params.min_gap
        a0, a1 = valid_end(n0, m), valid_end(n1, m)
        if a1 <= a0:
            return
        s0 = max(a0 - 1, m)  # one old row of D' too: the neighbours of the first new column
        s = filter_row_block(self.win, self.win0, s0, a1, m, n1)  # D'[s0:a1, :n1]
        r0 = max(a0 - 1, 0)  # C rows r0 .. a1-2 are new: C[i] = D'[i+1]
        cr = s[r0 + 1 - s0:a1 - s0].copy()
        apply_transition_rules(cr, r0, 0, n1, gap)
        cc = np.full((n1, a1 - s0), np.inf, np.float32)  # C[:, s0:a1] = D'[s0:a1, 1:].T
        cc[:n1 - 1] = s[:, 1:n1].T
        apply_transition_rules(cc, 0, s0, n1, gap)
        new_cols = cc[:r0, a0 - s0:]  # old rows, new columns a0 .. a1-1
        for block in (cr, new_cols):
            v = block[np.isfinite(block) & (block > 0)]
            self.cost_sum += float(v.sum(dtype=np.float64))
            self.cost_count += int(v.size)
        self._new_backward(cr, r0)
        if self.dense:
            self.C[r0:a1 - 1, :n1] = cr
            self.C[:n1, s0:a1] = cc
        # sparse tables: new rows whole, old rows merge the new columns
        rows = np.arange(r0, a1 - 1)
        left, right = neighbour_costs(cr)
        jumps = cr.copy()
        succ = rows + 1 < n1
        jumps[np.flatnonzero(succ), rows[succ] + 1] = np.inf  # the successor is kept apart
        self.cand.set_rows(r0, jumps, 0, [left, right])
        if r0 > 0:
            wide = np.full((r0, a1 - a0 + 2), np.inf, np.float32)  # C[:r0, a0-1 .. a1]
            wide[:, s0 - (a0 - 1):a1 - a0 + 1] = cc[:r0]
            self.cand.merge_cols(0, np.ascontiguousarray(new_cols), a0,
                                 [np.ascontiguousarray(wide[:, :-2]),
                                  np.ascontiguousarray(wide[:, 2:])])
            hit_r, hit_s = np.nonzero(self.cand.dst[:r0] == a0 - 1)
            self.cand.extra[1][hit_r, hit_s] = wide[hit_r, 1]  # C[i, a0] became valid

    def _new_backward(self, cr: np.ndarray, r0: int) -> None:
        """Merge the new backward transitions j <= i (rows of ``cr``) into the running list."""
        limit = self.params.loop_candidates
        rows = np.arange(r0, r0 + cr.shape[0])
        cols = np.arange(cr.shape[1])
        back = (cols[None, :] <= rows[:, None]) & (rows[:, None] - cols[None, :] + 1
                                                  >= self.params.min_gap) & np.isfinite(cr)
        ii, jj = np.nonzero(back)
        if ii.size == 0:
            return
        c = cr[ii, jj]
        if c.size > limit:
            top = np.argpartition(c, limit - 1)[:limit]
            ii, jj, c = ii[top], jj[top], c[top]
        c_all = np.concatenate([self.back_c, c])
        i_all = np.concatenate([self.back_i, (ii + r0).astype(np.int32)])
        j_all = np.concatenate([self.back_j, jj.astype(np.int32)])
        order = np.lexsort((j_all, i_all, c_all))[:limit]
        self.back_c, self.back_i, self.back_j = c_all[order], i_all[order], j_all[order]

    # --- what the refresh reads -------------------------------------------------------------
    def primitives(self) -> list[PrimitiveLoop]:
        return [PrimitiveLoop(int(i), int(j), float(c))
                for c, i, j in zip(self.back_c, self.back_i, self.back_j)]

    def mean_cost(self) -> float | None:
        return self.cost_sum / self.cost_count if self.cost_count else None

    def mean_step(self) -> float:
        return self.step_sum / (self.n - 1) if self.n > 1 else 0.0

    @property
    def nbytes(self) -> int:
        """Memory held (arrays), features included."""
        total = sum(c.nbytes for c in self._chunks) + self.sq.nbytes + self.win.nbytes
        total += self.cand.nbytes + self.near.nbytes
        if self.D is not None:
            total += self.D.nbytes + self.C.nbytes
        return total
