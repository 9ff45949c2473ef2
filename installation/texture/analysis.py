"""The batch analysis: features in, a transition graph and its loops out."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Callable

import numpy as np

from installation.errors import UserError
from installation.texture.distance import filter_dynamics, pairwise_distances, transition_cost
from installation.texture.future_cost import DEFAULT_TOLERANCE, FutureCost, solve_future_cost
from installation.texture.loops import CompoundLoop, PrimitiveLoop, compound_loops, primitive_loops
from installation.texture.probabilities import (
    JumpOptions,
    TransitionGraph,
    choose_sigma,
    dense_options,
    dense_probabilities,
)
from installation.texture.rate import fit_sigma, jump_rate_per_frame
from installation.texture.selection import Selection, fit_selection
from installation.texture.settings import SETTINGS

Progress = Callable[[str, int, int], None]  # (stage, done, total)


@dataclass(frozen=True)
class TextureParams:
    """Parameters of the method; the defaults work on real footage (see --help). Those a
    person may set are bounded by :data:`SETTINGS`."""

    feature_width: int = 64  # features are frames shrunk to about this width
    taps: int = 2  # m, half-width of the dynamics filter; 0 turns it off
    p: float = 2.0  # exponent on the transition cost: favours many small errors over one big
    alpha: float = 0.995  # discount of the future cost
    sigma: float | None = None  # explicit sigma; None: fitted to jump_rate
    jump_rate: float = 1.0  # mean jumps per second of random play; 0: sigma from sigma_multiple
    fps: float = 30.0  # the clip's frame rate (turns jump_rate into jumps per frame)
    sigma_multiple: float = 0.1
    prune_threshold: float = 0.01  # probability under which a local maximum is dropped
    min_gap: int = 15  # jumps landing closer than this to the successor are forbidden:
    # no frozen frames, no loops shorter than half a second at 30 fps
    tolerance: float = DEFAULT_TOLERANCE
    loop_candidates: int = 24  # primitive loops fed to the compound-loop DP
    max_loop_length: int = 400
    max_jump_factor: float = 3.0  # a usable jump costs at most this x the mean frame-to-frame step
    min_dwell: float = 0.3  # seconds of plain play after each jump before the next may come:
    # no bursts of jumps, no double exposures (see ``dwell``)
    crossfade: int = 0  # frames the player blends after each jump (the dwell outlasts it)
    variety: float = 0.9  # the share of the paper's variety (at the same rate) free play keeps:
    # lower trades variety for less visible jumps, higher the other way

    def validate(self) -> None:
        for name, bounds in SETTINGS.items():
            value = getattr(self, name)
            if not (name == "sigma" and value is None) and not bounds.holds(value):
                raise UserError(f"{bounds.meaning} must be {bounds.describe()}, not {value}")
        if not self.fps > 0:
            raise UserError("the frame rate must be positive")
        if self.loop_candidates < 1:
            raise UserError("at least one loop candidate is needed")

    def with_settings(self, values: dict) -> "TextureParams":
        """These parameters with each setting in ``values`` (by name; other keys are not
        settings and are left out: a parsed command line, the config's [texture] section) in
        its place, validated: the one copy from where settings are given to the method."""
        params = replace(self, **{k: v for k, v in values.items() if k in SETTINGS})
        params.validate()
        return params

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def dwell(self) -> int:
        """Frames play runs on after each landing: ``min_dwell`` in frames, and at least the
        crossfade + 2, so no jump comes while the last one's crossfade still shows, nor right
        after it (where there is a crossfade)."""
        least = self.crossfade + 2 if self.crossfade > 0 else 0
        return max(least, int(round(self.min_dwell * self.fps)))


@dataclass(frozen=True)
class Analysis:
    params: TextureParams
    distance: np.ndarray  # D, N x N
    cost: np.ndarray  # C[i -> j] (filtered, with forbidden jumps at +inf)
    cost_p: np.ndarray  # C^p plus any control penalty: what the future cost sums
    sigma: float | None  # P ~ exp(-excess F / sigma); None: the selection rule chose the graph
    jump_rate: float  # expected jumps per second of random play on ``graph``
    future: FutureCost
    prob: np.ndarray  # dense P of ``graph`` (for plots)
    graph: TransitionGraph
    primitives: list[PrimitiveLoop] = field(default_factory=list)
    loops: dict[int, CompoundLoop] = field(default_factory=dict)
    selection: Selection | None = None  # what chose the graph, where the selection rule did

    @property
    def n(self) -> int:
        return self.distance.shape[0]

    def future_matrix(self) -> np.ndarray:
        return self.future.matrix(self.cost_p, self.params.alpha)

    def best_backward(self, count: int = 10) -> list[PrimitiveLoop]:
        return self.primitives[:count]

    def best_loops(self, count: int = 10) -> list[CompoundLoop]:
        return sorted(self.loops.values(), key=lambda lp: (lp.cost, lp.length))[:count]


def check_clip_length(n: int, params: TextureParams) -> None:
    need = 2 * params.taps + params.min_gap + 2
    if n < need:
        raise UserError(f"the clip has {n} frames; at least {need} are needed to find a loop "
                        f"with taps={params.taps} and min gap={params.min_gap}")


def backward_is_usable(best: float, step: float, params: TextureParams) -> bool:
    """Whether a best backward jump of cost ``best`` is usable, given the mean step between
    consecutive frames: at most ``max_jump_factor`` steps (see
    :func:`check_backward_transition`)."""
    return bool(np.isfinite(best) and best <= params.max_jump_factor * max(step, 1e-12))


def check_backward_transition(d: np.ndarray, cost: np.ndarray, params: TextureParams) -> None:
    """Refuse a clip whose best backward jump would show as a cut.

    Usable means at most ``max_jump_factor`` times the mean distance between consecutive frames:
    a jump that changes the picture more than a few ordinary steps is seen by everybody.
    """
    n = d.shape[0]
    step = float(np.mean(np.diagonal(d, 1))) if n > 1 else 0.0
    back = cost[np.tril_indices(n)]
    best = float(back.min()) if back.size else np.inf
    if not backward_is_usable(best, step, params):
        raise UserError(NO_BACKWARD)


NO_BACKWARD = ("the clip has no usable backward transition: no two moments look alike "
               "(record a longer clip of a repeating motion, or lower --min-gap)")


def analyze_features(features: np.ndarray, params: TextureParams = TextureParams(),
                     penalty: np.ndarray | None = None,
                     progress: Progress | None = None) -> Analysis:
    """Run the whole method on N x d features.

    ``penalty`` (length N, optional) is a per-destination cost added to C^p before the
    future-cost step: the target-range and direction control terms enter here.
    """
    params.validate()
    n = features.shape[0]
    check_clip_length(n, params)
    report = progress or (lambda stage, done, total: None)
    report("distances", 0, 4)
    d = pairwise_distances(features)
    report("filter", 1, 4)
    cost = transition_cost(filter_dynamics(d, params.taps), params.min_gap)
    return analyze_cost(d, cost, params, penalty, report)


def with_penalty(base: Analysis, penalty: np.ndarray, sigma: float | None = None) -> Analysis:
    """The same clip with a control term: reuses the distances, costs and loops of ``base``
    (loops are a property of the clip, not of the steering). The chain must be free to jump
    wherever the target calls, so a control table plays the paper's P ~ exp(-F / sigma), with
    ``sigma`` (default :func:`control_sigma` of ``base``) shared by all tables of a clip."""
    sigma = control_sigma(base) if sigma is None else sigma
    return analyze_cost(base.distance, base.cost, replace(base.params, sigma=sigma), penalty,
                        lambda *a: None, primitives=base.primitives, loops=base.loops)


def control_sigma(base: Analysis, tick: Callable[[], None] = lambda: None) -> float:
    """The sigma of a clip's control tables: the paper's rule fitted once, on the unsteered
    future cost, to the clip's jump rate; or ``base``'s own sigma where one chose its graph.
    One fit per clip, not per table: a live clip's refresh builds a dozen tables per region,
    and each fit evaluates a dozen graphs."""
    if base.sigma is not None:
        return base.sigma
    if base.selection is not None:
        return base.selection.reference_sigma
    params = base.params
    future = base.future_matrix()
    recovery = (np.power(base.distance, params.p, dtype=np.float64)
                + params.alpha * base.future.min_cost[None, :])
    fallback = int(np.argmin(base.future.min_cost))
    options = dense_options(future, recovery, base.cost)
    sigma, _, _ = fit_sigma(lambda s: options.graph(s, params.prune_threshold),
                            params.jump_rate / params.fps,
                            choose_sigma(base.cost, 1.0, params.p), fallback=fallback,
                            tick=tick)
    return sigma


def analyze_cost(d: np.ndarray, cost: np.ndarray, params: TextureParams,
                 penalty: np.ndarray | None, report: Progress, auto_sigma: float | None = None,
                 policy: np.ndarray | None = None,
                 primitives: list[PrimitiveLoop] | None = None,
                 loops: dict[int, CompoundLoop] | None = None) -> Analysis:
    """The stages after the transition cost (shared by the batch, control and incremental paths).

    The incremental analyzer passes what it already knows: ``auto_sigma`` (the unit of sigma,
    (mean C)^p, from running sums of the costs), ``policy`` (a warm start for the future cost) and
    ``primitives`` (its running list of the cheapest backward transitions); None computes them here
    from ``cost``. ``loops`` given (a steered variant of an analysed clip) skips the compound-loop
    search.
    """
    cost_p = np.power(cost, params.p, dtype=np.float64)
    unit = auto_sigma if auto_sigma is not None else choose_sigma(cost, 1.0, params.p)
    check_backward_transition(d, cost, params)
    if penalty is not None:
        cost_p = cost_p + penalty[None, :]
    report("future cost", 2, 4)
    # a steered table's future cost plans around the dwell (the free play's selection accounts
    # for it exactly itself)
    fut = solve_future_cost(cost_p, params.alpha, params.tolerance, policy=policy,
                            dwell=params.dwell if penalty is not None else 0)
    report("probabilities", 3, 4)
    choice = transition_graph(d, cost, cost_p, fut, unit, params,
                              tick=lambda: report("probabilities", 3, 4))
    prims = primitives if primitives is not None else primitive_loops(
        cost, params.loop_candidates, min_length=params.min_gap)
    if loops is None:
        loops = clip_loops(prims, d.shape[0], params)
    report("done", 4, 4)
    return Analysis(params=params, distance=d, cost=cost, cost_p=cost_p, sigma=choice.sigma,
                    jump_rate=choice.per_second, future=fut,
                    prob=dense_probabilities(choice.graph), graph=choice.graph,
                    primitives=prims, loops=loops, selection=choice.selection)


def transition_graph(d: np.ndarray, cost: np.ndarray, cost_p: np.ndarray, fut: FutureCost,
                     unit: float, params: TextureParams,
                     tick: Callable[[], None] = lambda: None) -> "GraphChoice":
    """The pruned graph of a solved future cost (dense): ``unit`` is (mean C)^p. A jump's score is
    its filtered cost C[i -> j]: adding the plain distance of the frame shown to the one expected,
    D[i+1, j], measured no better on the quality benchmark, and C alone is what the sparse mode
    keeps too."""
    n = d.shape[0]
    future = fut.matrix(cost_p, params.alpha)
    recovery = np.power(d, params.p, dtype=np.float64) + params.alpha * fut.min_cost[None, :]
    step = float(np.mean(np.diagonal(d, 1))) if n > 1 else 0.0
    return choose_graph(dense_options(future, recovery, cost), unit, fut.min_cost, params, step,
                        tick)


@dataclass(frozen=True)
class GraphChoice:
    """The graph random play walks, and the rule that chose it."""

    graph: TransitionGraph
    per_second: float  # expected jumps per second
    sigma: float | None = None  # the paper's rule: P ~ exp(-excess / sigma), pruned
    selection: Selection | None = None  # the selection rule: what it aimed at and why


def choose_graph(options: JumpOptions, unit: float, min_cost: np.ndarray,
                 params: TextureParams, step: float,
                 tick: Callable[[], None] = lambda: None) -> GraphChoice:
    """The one rule every path uses (batch, incremental dense and sparse, regions). Free play
    at a ``params.jump_rate`` uses the selection rule (:mod:`installation.texture.selection`:
    the least visible play with the paper's variety at that rate; ``step`` is the clip's mean
    distance between consecutive frames, a running sum in the incremental analyzer). An
    explicit ``params.sigma`` (a control table: :func:`control_sigma`), or rate 0 (sigma from
    ``sigma_multiple`` in units of C), is the paper's rule: P ~ exp(-F / sigma), pruned. Every
    graph waits ``params.dwell`` frames after a landing. ``tick`` is called after each graph a
    fit tries (a supervised part's heartbeat)."""
    fallback = int(np.argmin(min_cost)) if min_cost.size else 0
    dwell = params.dwell
    if params.sigma is None and params.jump_rate > 0:
        target = params.jump_rate / params.fps
        chosen = fit_selection(options, target, step, unit, params.prune_threshold, dwell,
                               params.variety, fallback=fallback, tick=tick)
        if chosen is not None:
            graph, sel = chosen
            return GraphChoice(graph, jump_rate_per_frame(graph, fallback=fallback) * params.fps,
                               selection=sel)
        sigma, graph, per_frame = fit_sigma(lambda s: options.graph(s, params.prune_threshold,
                                                                    dwell),
                                            target, unit, fallback=fallback, tick=tick)
        return GraphChoice(graph, per_frame * params.fps, sigma=sigma)
    sigma = params.sigma if params.sigma is not None else unit * params.sigma_multiple ** params.p
    graph = options.graph(sigma, params.prune_threshold, dwell)
    return GraphChoice(graph, jump_rate_per_frame(graph, fallback=fallback) * params.fps,
                       sigma=sigma)


def clip_loops(prims: list[PrimitiveLoop], n: int,
               params: TextureParams) -> dict[int, CompoundLoop]:
    """The compound loops of a clip of n frames from its primitive loops."""
    return compound_loops(prims, min(params.max_loop_length, 4 * n))
