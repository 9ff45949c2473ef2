"""A published state of the growing transition graph: :class:`GraphSnapshot`, immutable (its
arrays are read-only, so a player may hold one while the next is built), and
:func:`build_snapshot`, which solves what a refresh copied of the growing costs into one.

Kept apart from :mod:`installation.texture.incremental`, which owns the threads, the locks and
the growing matrices: building a snapshot is a pure function of that copy and the previous
solution (the warm start), so it can be read, and tested, without a thread. Before a snapshot
is playable its graph is plain playback (:func:`forward_graph`), so a player can start at once.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from installation.errors import UserError
from installation.texture.analysis import (
    NO_BACKWARD,
    Analysis,
    TextureParams,
    backward_is_usable,
    check_clip_length,
    choose_graph,
    clip_loops,
    transition_graph,
)
from installation.texture.future_cost import FutureCost, initial_policy, solve_future_cost
from installation.texture.loops import CompoundLoop, PrimitiveLoop
from installation.texture.probabilities import (
    TransitionGraph,
    dense_probabilities,
    no_transition,
    sigma_from_mean,
)
from installation.texture.sparse import (
    SparseTable,
    solve_sparse,
    sparse_initial_policy,
    sparse_options,
)


@dataclass(frozen=True)
class GraphSnapshot:
    """An immutable view of the graph over the first ``frames`` frames (arrays read-only)."""

    frames: int
    graph: TransitionGraph
    min_cost: np.ndarray  # m_i (float64), +inf for doomed frames and before playable
    sigma: float | None  # the paper's rule's sigma (None: the selection rule chose the graph);
    # before playable sigma's unit, nan while no transition besides plain playback exists
    jump_rate: float  # expected jumps per second of random play (0 before playable)
    playable: bool  # a usable loop exists: the graph can play a texture
    created: float  # clock() when published
    since_first: float  # seconds from the first appended frame to publication
    sparse: bool
    sweeps: int  # future-cost sweeps of this refresh (warm-started)
    converged: bool
    primitives: tuple[PrimitiveLoop, ...] = ()
    loops: tuple[CompoundLoop, ...] = ()  # cheapest first
    # the solution this snapshot was built from (min_cost is the snapshot's, policy read-only);
    # None before playable
    future: FutureCost | None = None
    selection: tuple[float, float] | None = None  # (jump score limit, q) of the selection rule


def _freeze(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.flags.writeable = False


def forward_graph(n: int) -> TransitionGraph:
    """Plain playback: i -> i+1, the last frame back to frame 0 (before a loop exists)."""
    src = np.arange(max(n - 1, 0), dtype=np.int32)
    ptr = np.zeros(n + 1, dtype=np.int64)
    ptr[1:n] = np.arange(1, n)
    ptr[n] = max(n - 1, 0)
    recovery = np.full(n, -1, dtype=np.int32)
    if n:
        recovery[n - 1] = 0
    return TransitionGraph(n=n, src=src, dst=src + 1, prob=np.ones(src.size, np.float32),
                           ptr=ptr, recovery=recovery)


def _unit(mean_cost: float | None, params: TextureParams) -> float:
    """sigma's unit, (mean C)^p; nan while no transition besides plain playback exists."""
    if mean_cost is None:
        return float("nan")
    return sigma_from_mean(mean_cost, 1.0, params.p)

def _playable(view: dict, sigma: float, params: TextureParams) -> bool:
    prims = view["primitives"]
    try:
        check_clip_length(view["n"], params)
    except ValueError:
        return False
    return bool(prims) and np.isfinite(sigma) and backward_is_usable(
        prims[0].cost, view["mean_step"], params)

def warm_policy(prev: FutureCost | None, n: int, init: Callable[[], np.ndarray]) -> np.ndarray:
    """The previous policy where it had a finite value, the initial policy elsewhere."""
    policy = init()
    if prev is not None and prev.policy is not None:
        k = min(prev.policy.size, n)
        ok = np.isfinite(prev.min_cost[:k])
        policy[:k] = np.where(ok, prev.policy[:k], policy[:k])
    return policy

def build_snapshot(view: dict, params: TextureParams, previous: FutureCost | None,
                   clock: Callable[[], float], first: float | None,
                   tick: Callable[[], None] = lambda: None
                   ) -> tuple[GraphSnapshot, FutureCost | None]:
    """Solve ``view`` (what a refresh copied of the growing costs: ``n``, ``dense``,
    ``mean_cost``, ``mean_step``, ``primitives``, and ``cost`` and ``distance`` when dense,
    ``cand`` and ``near`` when sparse) into a snapshot, warm-started from the ``previous``
    solution; returns it and its solution (None before playable). ``created`` is ``clock()``
    once solved, ``since_first`` counts from ``first``, the first frame's append. ``tick`` is
    called between the graph's stages (what it raises ends the build there)."""
    n = view["n"]
    unit = _unit(view["mean_cost"], params)
    playable = _playable(view, unit, params)
    fut, choice = None, None
    if not playable:
        graph, m, sweeps, converged = forward_graph(n), np.full(n, np.inf), 0, True
        loops: tuple[CompoundLoop, ...] = ()
    else:
        if view["dense"]:
            cost_p = np.power(view["cost"], params.p, dtype=np.float64)
            policy = warm_policy(previous, n, lambda: initial_policy(cost_p))
            fut = solve_future_cost(cost_p, params.alpha, params.tolerance, policy=policy)
            tick()
            choice = transition_graph(view["distance"], view["cost"], cost_p, fut, unit,
                                      params, tick)
        else:
            table = SparseTable.from_candidates(view["cand"], n, params.p)
            dst, cp = table.with_successor()
            policy = warm_policy(previous, n, lambda: sparse_initial_policy(dst, cp))
            fut = solve_sparse(table, params.alpha, params.tolerance, policy=policy)
            options = sparse_options(table, fut, params.alpha, view["near"], params.p)
            tick()
            choice = choose_graph(options, unit, fut.min_cost, params, view["mean_step"], tick)
        graph = choice.graph
        m, sweeps = fut.min_cost, fut.sweeps
        converged = fut.residual <= fut.tolerance
        found = clip_loops(view["primitives"], n, params)
        loops = tuple(sorted(found.values(), key=lambda lp: (lp.cost, lp.length)))
    m = np.array(m, dtype=np.float64)
    _freeze(graph.src, graph.dst, graph.prob, graph.ptr, graph.recovery, m)
    published = None
    if fut is not None:
        policy = None if fut.policy is None else np.array(fut.policy, copy=True)
        if policy is not None:
            _freeze(policy)
        published = replace(fut, min_cost=m, policy=policy)
    now = clock()
    snap = GraphSnapshot(frames=n, graph=graph, min_cost=m,
                         sigma=unit if choice is None else choice.sigma,
                         jump_rate=0.0 if choice is None else choice.per_second,
                         selection=None if choice is None else choice.selection,
                         playable=playable,
                         created=now, since_first=now - (first or now),
                         sparse=not view["dense"], sweeps=sweeps, converged=converged,
                         primitives=tuple(view["primitives"]), loops=loops,
                         future=published)
    return snap, fut


def snapshot_as_analysis(snap: GraphSnapshot, distance: np.ndarray, cost: np.ndarray,
                         params: TextureParams) -> Analysis:
    """The :class:`Analysis` of a published dense snapshot, with the analyzer's D and C of its
    frames: the snapshot's own graph, future cost, sigma and loops, and what it does not hold
    (C^p, the dense unpruned P for plots) derived. Raises the batch's errors for a snapshot
    that is not playable (too short, no usable transition, no usable backward transition)."""
    check_clip_length(snap.frames, params)
    if not snap.playable:
        if not np.isfinite(snap.sigma):
            raise no_transition(cost)  # the batch's error
        raise UserError(NO_BACKWARD)
    assert snap.future is not None  # a playable snapshot is solved
    cost_p = np.power(cost, params.p, dtype=np.float64)
    return Analysis(params=params, distance=distance, cost=cost, cost_p=cost_p,
                    sigma=snap.sigma, jump_rate=snap.jump_rate, future=snap.future,
                    prob=dense_probabilities(snap.graph), graph=snap.graph,
                    primitives=list(snap.primitives),
                    loops={lp.length: lp for lp in snap.loops}, selection=snap.selection)
