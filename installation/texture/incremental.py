"""The incremental analyzer: the transition graph grows while the camera records.

A recorder thread calls :meth:`IncrementalAnalyzer.append` with the features of each new frame (or a
batch); a player thread reads :attr:`IncrementalAnalyzer.snapshot`. Two worker threads do the rest:

- *ingest* takes all frames pending (at most ``max_batch``) and runs them as one batch through
  :class:`~installation.texture.growing.GrowingCosts`: one matrix product against the stored
  features, then only the new rows and columns of D' and C. Batching is adaptive: while one batch
  is processed the next frames queue up, so one frame at a time costs no more than the product.
- *refresh* solves the future cost again (policy iteration warm-started from the previous
  policy), recomputes probabilities, pruning and loops, and publishes an immutable
  :class:`~installation.texture.snapshot.GraphSnapshot` (built by :mod:`.snapshot`) by one
  reference assignment under a lock. A player swaps to a new snapshot between two frames and
  never sees a half-updated graph (its arrays are read-only).

When all frames are in and the refresh has caught up, the final snapshot equals the batch analysis
of the same frames (the same pruned transitions, probabilities and future costs);
:func:`~installation.texture.incremental_batch.analyze_incrementally` returns an
:class:`Analysis` built from that snapshot
(:meth:`IncrementalAnalyzer.snapshot_analysis`), not from a batch rerun.

Dense and sparse mode
---------------------
Up to ``dense_limit`` frames the analyzer keeps N x N D and C (float32) and every refresh runs the
batch's dense stages. Beyond, it drops them and works on per-frame tables only: memory grows as
N (features, N x k candidates), not N^2. How sparse mode differs from the dense analysis:

1. Each frame keeps its ``k`` cheapest transitions by C (exact values: entries of C never change
   once computed, so a row's list only ever merges new entries), plus the natural successor.
   A transition outside a frame's k cheapest does not exist for the sparse solver, so
2. the future cost is the exact Bellman solution *on the kept transitions*: m_i is never below
   the dense m_i, and equal wherever the dense optimal path uses kept transitions only (the cheap
   jumps a path takes are almost always among the k cheapest);
3. probabilities are normalised over the kept transitions of the row, not the whole row. This
   only matters for the prune threshold (0.01 of the row): a transition near the threshold may
   be kept by one and dropped by the other. Local maxima are exact: each candidate stores the
   costs of its neighbours j-1 and j+1. After pruning both renormalise over what they keep, so a
   transition kept by both has the same probability where the kept sets agree;
4. a frame left without transitions recovers to the cheapest D^p + alpha m_j among its ``k``
   nearest frames by D (dense: among all frames);
5. sigma, the mean step, the best backward transitions and the primitive loops are exact
   (running sums and a running list of the ``loop_candidates`` cheapest backward jumps).

Before a snapshot is *playable* (a usable backward transition exists, as the batch's
``check_backward_transition`` requires, and the clip is long enough) its graph is plain playback
(each frame to the next, the last frame back to frame 0), so a player can start at once.
"""
from __future__ import annotations

import threading
import time
from typing import Callable

import numpy as np

from installation.texture.analysis import Analysis, TextureParams
from installation.texture.draft import draft_analysis
from installation.texture.future_cost import FutureCost, initial_policy
from installation.texture.growing import GrowingCosts
from installation.texture.snapshot import (
    GraphSnapshot,
    build_snapshot,
    snapshot_as_analysis,
    warm_policy,
)

DENSE_LIMIT = 2048  # frames (68 s at 30 fps) kept as N x N matrices; sparse beyond
CANDIDATES = 32  # k: transitions kept per frame in sparse mode
MAX_BATCH = 64  # frames per ingest batch at most
DEFAULT_PARAMS = TextureParams()  # frozen, so one shared default instance is safe


class _Closed(Exception):
    """A refresh ended early: the analyzer was closed while it solved."""

class IncrementalAnalyzer:
    """Grows a clip's transition graph as frames arrive; publishes immutable snapshots.

    Keyword arguments:

    ``dense_limit``
        Frames up to which the analyzer keeps the N x N distance and cost matrices (float32, dense
        mode: every refresh equals the batch analysis). The first batch that takes the clip past
        it switches to sparse mode for good (memory linear in N; see the module docstring for
        how sparse differs from dense). 0 means sparse from the first frame. Default
        ``DENSE_LIMIT`` (2048 frames, about 68 s at 30 fps; 2 x 2048^2 x 4 B = 32 MiB).
    ``k``
        Sparse mode: the candidate transitions kept per frame (its ``k`` cheapest by C, besides
        the natural successor) and the nearest frames by D kept for recovery. Memory grows as
        about N x k x 24 bytes; a larger ``k`` brings sparse closer to dense. Default
        ``CANDIDATES`` (32). Must be at least 1. Entries are collected from the first frame in
        both modes, so the switch to sparse is exact whatever the clip's length.
    ``max_batch``
        Frames the ingest thread takes per matrix product at most (default ``MAX_BATCH``).
    ``background``
        False runs nothing in threads: :meth:`append` ingests at once and :meth:`refresh`
        publishes (deterministic, for tests and for callers that want no threads).
    ``clock``
        Injectable (seconds, monotonic).
    """

    def __init__(self, params: TextureParams = DEFAULT_PARAMS, *, dense_limit: int = DENSE_LIMIT,
                 k: int = CANDIDATES, max_batch: int = MAX_BATCH, background: bool = True,
                 clock: Callable[[], float] = time.monotonic):
        if k < 1 or max_batch < 1:
            raise ValueError("k and max_batch must be at least 1")
        self.params = params
        self.max_batch = max_batch
        self._clock = clock
        self._costs = GrowingCosts(params, dense_limit, k)
        self._state = threading.Lock()  # guards _costs
        self._cv = threading.Condition()  # guards pending, counters, snapshot, error
        self._pending: list[np.ndarray] = []
        self._appended = 0
        self._ingested = 0
        self._append_times = np.empty(1024)
        self._delays: list[np.ndarray] = []
        self._first: float | None = None
        self._playable_at: float | None = None
        self._snapshot: GraphSnapshot | None = None
        self._future: FutureCost | None = None  # last solution (warm start)
        self._error: BaseException | None = None
        self._closed = False
        self._threads: list[threading.Thread] = []
        if background:
            for name, target in (("ingest", self._ingest_loop), ("refresh", self._refresh_loop)):
                t = threading.Thread(target=self._guard(target), name=f"texture-{name}",
                                     daemon=True)
                t.start()
                self._threads.append(t)

    # --- the recorder's side ----------------------------------------------------------------
    def append(self, features: np.ndarray) -> None:
        """Queue one feature row (d,) or a batch (b, d); returns at once in background mode."""
        x = np.array(features, dtype=np.float32, copy=True, ndmin=2)
        if x.ndim != 2:
            raise ValueError("append takes one feature row or a batch of rows")
        now = self._clock()
        with self._cv:
            self._raise_error()
            if self._closed:
                raise RuntimeError("the analyzer is closed")
            if self._first is None:
                self._first = now
            if self._appended + x.shape[0] > self._append_times.size:
                grown = np.empty(max(2 * self._append_times.size, self._appended + x.shape[0]))
                grown[:self._appended] = self._append_times[:self._appended]
                self._append_times = grown
            self._append_times[self._appended:self._appended + x.shape[0]] = now
            self._appended += x.shape[0]
            self._pending.append(x)
            self._cv.notify_all()
        if not self._threads:
            self._ingest_pending()

    # --- the player's side ------------------------------------------------------------------
    @property
    def snapshot(self) -> GraphSnapshot | None:
        """The latest published snapshot (None before the first)."""
        with self._cv:
            return self._snapshot

    @property
    def frames(self) -> int:
        """Frames appended so far (ingested or not)."""
        with self._cv:
            return self._appended

    @property
    def time_to_playable(self) -> float | None:
        """Seconds from the first appended frame to the first playable snapshot."""
        with self._cv:
            if self._playable_at is None or self._first is None:
                return None
            return self._playable_at - self._first

    def delays(self) -> np.ndarray:
        """Per frame: seconds from its append to the first snapshot that covers it."""
        with self._cv:
            return np.concatenate(self._delays) if self._delays else np.empty(0)

    @property
    def nbytes(self) -> int:
        with self._state:
            return self._costs.nbytes

    @property
    def sparse(self) -> bool:
        with self._state:
            return not self._costs.dense

    def wait(self, timeout: float | None = None) -> GraphSnapshot | None:
        """Block until every appended frame is in a published snapshot; returns it."""
        deadline = None if timeout is None else self._clock() + timeout
        with self._cv:
            while True:
                self._raise_error()
                snap = self._snapshot
                if snap is not None and snap.frames == self._appended and not self._pending:
                    return snap
                if not self._threads:
                    break
                left = None if deadline is None else deadline - self._clock()
                if left is not None and left <= 0:
                    raise TimeoutError(f"the analyzer has {self._appended} frames, the snapshot "
                                       f"{snap.frames if snap else 0}")
                self._cv.wait(0.05 if left is None else min(left, 0.05))
        return self.refresh()

    def stop(self, timeout: float | None = None) -> None:
        """No more frames come: wait until every appended frame is ingested (its costs are in
        D and C), then let the threads end after the refresh they are in, starting no other
        (:meth:`close` joins them). A finished recording's draft (:meth:`draft_analysis`)
        needs the costs at once, and a last refresh would only compete with it for the CPU."""
        deadline = None if timeout is None else self._clock() + timeout
        with self._cv:
            while self._threads and self._ingested < self._appended:
                self._raise_error()
                left = None if deadline is None else deadline - self._clock()
                if left is not None and left <= 0:
                    raise TimeoutError(f"the analyzer has ingested {self._ingested} of "
                                       f"{self._appended} frames")
                self._cv.wait(0.05 if left is None else min(left, 0.05))
            self._raise_error()
            self._closed = True
            self._cv.notify_all()

    def close(self) -> None:
        """No frame is ingested once closed: frames still pending are dropped, and the threads
        end after the batch and the refresh they are in. Whoever needs every frame's costs
        waits for them first (:meth:`stop`, :meth:`wait`). The gallery closes a clip's
        analyzers once its recording is drafted or is prepared from its frames, and at a
        shutdown, where draining a backlog of batches (each a product against every stored
        frame) kept the interpreter from the gallery's own exit on a loaded PC for seconds."""
        with self._cv:
            self._closed = True
            self._cv.notify_all()
        for t in self._threads:
            t.join()
        self._threads = []

    def __enter__(self) -> "IncrementalAnalyzer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- workers ----------------------------------------------------------------------------
    def _guard(self, target):
        def run():
            try:
                target()
            except BaseException as exc:  # reported to the caller's next append/wait
                with self._cv:
                    self._error = exc
                    self._cv.notify_all()
        return run

    def _raise_error(self) -> None:
        if self._error is not None:
            raise RuntimeError(f"the incremental analyzer failed: {self._error}") from self._error

    def _take(self) -> np.ndarray | None:
        """Up to max_batch pending rows (call with _cv held)."""
        if not self._pending:
            return None
        x = np.concatenate(self._pending) if len(self._pending) > 1 else self._pending[0]
        batch, rest = x[:self.max_batch], x[self.max_batch:]
        self._pending = [rest] if rest.shape[0] else []
        return batch

    def _ingest_pending(self) -> None:
        while True:
            with self._cv:
                batch = None if self._closed else self._take()
            if batch is None:
                return
            with self._state:
                self._costs.append(batch)
            with self._cv:
                self._ingested += batch.shape[0]
                self._cv.notify_all()

    def _ingest_loop(self) -> None:
        while True:
            with self._cv:
                while not self._pending and not self._closed:
                    self._cv.wait()
                if self._closed:
                    return
            self._ingest_pending()

    def _refresh_loop(self) -> None:
        while True:
            with self._cv:
                while not self._closed and (self._ingested == 0 or (
                        self._snapshot is not None and self._snapshot.frames == self._ingested)):
                    self._cv.wait()
                if self._closed:
                    return
            try:
                self.refresh(self._until_closed)
            except _Closed:
                return

    def _until_closed(self) -> None:
        """The refresh thread's tick: a refresh solving when the analyzer is stopped or closed
        ends at its next stage, unpublished (a shutdown had waited seconds on a loaded PC for
        the last snapshot's selection, and a stop's draft needs the CPU)."""
        if self._closed:
            raise _Closed

    # --- the refresh --------------------------------------------------------------------------
    def refresh(self, tick: Callable[[], None] = lambda: None) -> GraphSnapshot | None:
        """Solve and publish a snapshot of everything ingested so far (the refresh thread calls
        this; call it yourself with ``background=False``). ``tick`` is called between the
        solve's stages."""
        with self._state:
            view = self._read_state()
        if view is None:
            return None
        snap, fut = build_snapshot(view, self.params, self._future, self._clock, self._first,
                                   tick)
        with self._cv:
            prev = self._snapshot.frames if self._snapshot is not None else 0
            if snap.frames > prev:
                self._delays.append(snap.created - self._append_times[prev:snap.frames])
            if snap.playable and self._playable_at is None:
                self._playable_at = snap.created
            self._future = fut if fut is not None else self._future
            self._snapshot = snap  # the one atomic swap
            self._cv.notify_all()
        return snap

    def _read_state(self) -> dict | None:
        """What a refresh needs, copied (or immutable) under the state lock."""
        g = self._costs
        n = g.n
        if n == 0:
            return None
        view = dict(n=n, dense=g.dense, mean_cost=g.mean_cost(), mean_step=g.mean_step(),
                    primitives=g.primitives())
        if g.dense:
            view["cost"] = g.C[:n, :n].copy()
            view["distance"] = g.D[:n, :n]  # final for i, j < n: later batches write beyond
        else:
            view["cand"] = g.cand.copy(n)
            view["near"] = g.near.copy(n)
        return view

    # --- the whole analysis -----------------------------------------------------------------
    def snapshot_analysis(self, snap: GraphSnapshot | None = None) -> Analysis:
        """An :class:`Analysis` of the published snapshot ``snap`` (default: the latest), dense
        mode only (:func:`~installation.texture.snapshot.snapshot_as_analysis`). Frames ingested
        after ``snap`` are left out (the first ``snap.frames`` rows and columns of D and C are
        final), so a recording in progress gets the analysis its refresh thread already made,
        without solving it again."""
        snap = self.snapshot if snap is None else snap
        if snap is None:
            raise ValueError("nothing has been analysed yet: no snapshot is published")
        with self._state:
            g = self._costs
            if not g.dense:
                raise ValueError(f"the analyzer is in sparse mode ({g.n} frames > dense limit "
                                 f"{g.dense_limit}): there is no dense analysis to return")
            n = snap.frames
            if g.n < n:
                raise ValueError(f"the snapshot covers {n} frames, the analyzer holds only "
                                 f"{g.n}: it is not this analyzer's snapshot")
            d, cost = g.D[:n, :n].copy(), g.C[:n, :n].copy()
        return snapshot_as_analysis(snap, d, cost, self.params)

    def draft_analysis(self, frames: int, tick: Callable[[], None] = lambda: None) -> Analysis:
        """A draft :class:`Analysis` of the first ``frames`` ingested frames (dense mode only):
        the paper's rule on the distances and costs this analyzer holds
        (:func:`~installation.texture.draft.draft_analysis`), the future cost warm-started from
        the last refresh's solution, so a finished recording plays at once while its full
        analysis is made."""
        with self._state:
            g = self._costs
            if not g.dense:
                raise ValueError(f"the analyzer is in sparse mode ({g.n} frames > dense limit "
                                 f"{g.dense_limit}): there is no dense analysis to draft")
            if g.n < frames:
                raise ValueError(f"the analyzer holds {g.n} of the {frames} frames to draft")
            d, cost = g.D[:frames, :frames].copy(), g.C[:frames, :frames].copy()
            # the running list covers every frame held: only whole when that is all of them
            prims = g.primitives() if g.n == frames else None
        cost_p = np.power(cost, self.params.p, dtype=np.float64)
        with self._cv:
            previous = self._future
        policy = warm_policy(previous, frames, lambda: initial_policy(cost_p))
        return draft_analysis(d, cost, self.params, policy=policy, primitives=prims, tick=tick)

