"""Steered tables with the variety of free play: a held stick shows all it asks for, evenly.

A control table plays the paper's rule on a future cost with a control term. Held for long,
that play settles in the one cheapest loop among the frames asked for: on a disc shuttling left
and right, the stick held right showed one 16-frame loop of the clip's 200 right-moving frames
(top-jump share 1.0), a GIF again. So, as for free play (:mod:`.selection`), the play *inside*
the frames asked for is chosen by the flow program: the least visible flow that shows only
those frames, at the clip's rate, at least as even over them as free play is there
(``STEER_VARIETY``), a frame counted as shown once it has a fifth of the mean share of those
frames, no jump taking more than ``CAP`` of the jumps nor, where the frames come in runs, more
than half of a run's end's. Where the stick's command finds play outside those frames, the
control table's own rows (the future cost with its control term) lead it in.

Three things keep a held stick from collapsing into a few loops there:

- the candidates include :func:`run_entries`, a jump from each frame to the start of each run
  of the frames asked for: the local minima of F land where a frame matches the source's
  successor, which on the shuttle held right is near the runs' ends (their last 10 frames of
  30 were all it showed);
- a run's end must jump, so a flow may close into loops that never meet (one run jumping to
  its own start for good): :func:`connected_flows` solves again without them;
- each run's end jumps to about ``BRANCHES`` places, so play is not one fixed cycle (two
  shuttles held right repeated every 180 frames).

Real clips have few good jumps, and most run against a held direction: on box.mp4 not one
jump between two right-moving frames scores under 6.8 mean frame steps (free play's limit is
``WORST_JUMP``, 3). A held stick asks for motion the clip cannot give without visible jumps,
so its candidates are free play's and the control table's own (the minima of its future cost)
under the least limit of ``LIMITS`` (at most ``STEER_WORST_JUMP``, 10 steps) that shows
nearly as many frames as the largest does; where none shows any, the control table plays as it
is (a direction the clip :func:`cannot_follow` plays freely: :mod:`.steering`). Jump
sources are kept a dwell apart, so that play is not sent back by every one of a row of frames
(it would take 100,000 frames to get past them), or half a dwell where one jump would
otherwise take most.
"""
from __future__ import annotations

import numpy as np

from installation.texture.flow_program import Flows, Jumps, Variety, solve_flows
from installation.texture.probabilities import JumpOptions, TransitionGraph, dense_options
from installation.texture.rate import stationary_visits
from installation.texture.selection import (
    CAP,
    MIN_SHARE,
    WORST_JUMP,
    best_per_row,
    flow_graph,
    scored_jumps,
)

MIN_FRAMES = 8  # fewer frames asked for than this: the control table plays as it is
STEER_WORST_JUMP = 10.0  # a held stick's jumps score at most this many mean frame steps
LIMITS = (WORST_JUMP, 4.5, 6.0, 8.0, STEER_WORST_JUMP)  # tried in turn, least visible first
SPREADS = (1.0, 0.5)  # dwells between two sources of a held stick's jumps, at the least
BRANCHES = 2  # a run's end jumps to at least about this many places (each jump's cap)
CONNECT_TRIES = 8  # solves of the flow program to find a flow in one piece
STEER_VARIETY = 1.0  # of free play's variety over the frames asked for: as varied there
NEAR_BEST = 0.1  # frame steps: a run's landing this close to its best is as good
NEAR_PART = 0.8  # a limit is enough where its part has this share of the frames the last's has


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


def spread_sources(s: np.ndarray, d: np.ndarray, w: np.ndarray, reach: int,
                   ends: np.ndarray):
    """The jumps of sources at least ``reach`` frames apart: the ends of runs (``ends``, a
    mask: they must jump), then the best first (the input sorted by source, then weight).
    Where each of a row of frames may jump back along the same motion, play sent back with
    even odds at every one of them hardly ever gets past them: on box.mp4 held right, 100,000
    frames of play did not settle. With one source per stretch, play gets through a stretch
    at least as often as it is sent back."""
    first = np.flatnonzero(np.r_[True, s[1:] != s[:-1]]) if s.size else np.zeros(0, int)
    taken = np.zeros(ends.size, bool)
    near = np.zeros(ends.size + reach, bool)  # within reach of a taken source
    sources = s[first]
    best_first = sources[np.argsort(w[first], kind="stable")]
    for t in np.r_[sources[ends[sources]], best_first].tolist():  # the run ends first
        if ends[t] or not near[t]:
            taken[t] = True
            near[max(t - reach + 1, 0):t + reach] = True
    keep = taken[s]
    return s[keep], d[keep], w[keep]


def run_entries(score: np.ndarray, inside: np.ndarray, end: np.ndarray, step: float,
                dwell: int, limit: float):
    """(src, dst, weight) of each frame's least visible jump (``score``, the clip's
    visibility, in ``step`` units; at most ``limit``) into the first ``dwell`` frames of each
    run of ``inside`` frames, landing at least ``dwell`` frames before the run ends. The
    options (local minima of F) land where a frame matches the one after the source: on a
    disc shuttling left and right, held right, near where the right-moving runs end, so only
    their last 10 frames of 30 could be shown (coverage 0.23 against free play's 0.94). A
    jump from one run's end to another's start shows the whole run. Of the landings about as
    good as the best (within ``NEAR_BEST`` of a frame step), the earliest: a later one leaves
    the frames before it unshown."""
    starts = np.flatnonzero(inside & ~np.r_[False, inside[:-1]])
    sources = np.flatnonzero(inside)
    pieces = []
    for first in starts:
        window = np.arange(first, min(first + max(dwell, 1) - 1, end[first] - dwell) + 1)
        if window.size == 0:
            continue
        sub = score[np.ix_(sources, window)] / max(step, 1e-12)
        best = np.argmax(sub <= sub.min(axis=1, keepdims=True) + NEAR_BEST, axis=1)
        w = sub[np.arange(sources.size), best]
        d = window[best]
        ok = np.isfinite(w) & (w <= limit) & (d != sources + 1)
        pieces.append((sources[ok], d[ok], w[ok]))
    if not pieces:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    return tuple(np.concatenate(k) for k in zip(*pieces))


def allowed_jumps(options: JumpOptions, score: np.ndarray, step: float, dwell: int,
                  allowed: np.ndarray, limit: float = WORST_JUMP, spread: float = SPREADS[0]
                  ) -> tuple[Jumps, np.ndarray] | None:
    """The candidate jumps among the ``allowed`` frames (each row's best local minima of the
    unsteered F, as for free play, and the :func:`run_entries` by ``score``, the clip's
    visibility), landing at least ``dwell`` frames before their run ends, inside the
    largest part of those frames that play can always come back to; and that part (a mask).
    None where no such part exists."""
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components
    scale = limit / WORST_JUMP  # scored_jumps keeps WORST_JUMP of its unit: give it a larger one
    s, d, w = scored_jumps(options, step * scale)
    w = w * scale
    successor = np.isfinite(np.append(np.diagonal(score, 1), np.inf))
    inside = allowed & (np.isfinite(score).sum(axis=1) > successor)  # the clip's last frames
    # have no jump: a run ending there would be a dead end
    while inside.sum() >= MIN_FRAMES:
        end = run_ends(inside)
        keep = inside[s] & inside[d] & (d + dwell <= end[d])
        es, ed, ew = run_entries(score, inside, end, step, dwell, limit)
        cs, cd, cw = (np.concatenate([s[keep], es]), np.concatenate([d[keep], ed]),
                      np.concatenate([w[keep], ew]))
        order = np.lexsort((cw, cs))
        taken = np.unique(spread_sources(cs[order], cd[order], cw[order],
                                         max(int(spread * dwell), 1),
                                         end == np.arange(inside.size))[0])
        mine = np.isin(s, taken) & keep
        ks, kd, kw = best_per_row(s[mine], d[mine], w[mine])
        theirs = np.isin(es, taken)
        key, first = np.unique(np.concatenate([ks * inside.size + kd,
                                               es[theirs] * inside.size + ed[theirs]]),
                               return_index=True)
        kw = np.concatenate([kw, ew[theirs]])[first]
        ks, kd = key // inside.size, key % inside.size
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


def steered_options(options: JumpOptions, table, score: np.ndarray) -> JumpOptions:
    """The free play's options and the control table's own (the local minima of its future
    cost with the control term, scored by ``score``, the clip's visibility): a held stick may
    need a jump that free play would never take, such as the one back to where a motion the
    stick asks for starts again."""
    own = dense_options(table.future_matrix(), score, score)  # its recovery is not used
    key = np.unique(np.concatenate([options.src * options.n + options.dst,
                                    own.src * own.n + own.dst]))
    src, dst = key // options.n, key % options.n
    return JumpOptions(n=options.n, src=src, dst=dst, excess=np.zeros(src.size),
                       recovery=options.recovery, score=np.where(dst == src + 1, 0.0,
                                                                 score[src, dst]))


def closed_classes(jumps: Jumps, flows: Flows, allowed: np.ndarray) -> list[np.ndarray]:
    """The closed classes of the chain ``flows`` gives (frames as masks), the largest (in
    visits) left out: play inside one never leaves it."""
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components
    n = jumps.n
    shown = flows.visits > MIN_SHARE
    take = flows.jump > MIN_SHARE
    play = np.flatnonzero(shown[:-1] & shown[1:] & allowed[1:])
    graph = sparse.csr_matrix((np.ones(play.size + int(take.sum())),
                               (np.concatenate([play, jumps.src[take]]),
                                np.concatenate([play + 1, jumps.dst[take]]))), shape=(n, n))
    _, label = connected_components(graph, connection="strong")
    weight = np.bincount(label, weights=np.where(shown, flows.visits, 0.0))
    classes = np.unique(label[shown])
    return [label == k for k in classes if k != classes[np.argmax(weight[classes])]]


def connected_flows(jumps: Jumps, rate: float, dwell: int, variety: Variety, cap: float,
                    allowed: np.ndarray) -> tuple[Jumps, Flows | None]:
    """The flow program's solution over ``jumps`` in one piece. The ends of the runs asked
    for must always jump, so a flow may close into loops that never meet: on a disc
    shuttling left and right, held right, one right-moving run jumped only back to its own
    start (one 30-frame loop for good, where play landed in it). Each closed class but the
    largest loses the jumps inside it, and the program is solved again, up to
    ``CONNECT_TRIES`` times; the last solution in one piece, or the first."""
    flows = solve_flows(jumps, rate, dwell, variety, cap, allowed)
    first = (jumps, flows)
    for _ in range(CONNECT_TRIES):
        if flows is None or flows.rate <= 0:
            return first
        closed = closed_classes(jumps, flows, allowed)
        if not closed:
            return jumps, flows
        inner = np.zeros(jumps.src.size, bool)
        for c in closed:
            inner |= c[jumps.src] & c[jumps.dst]
        if not inner.any():
            return first
        jumps = Jumps(n=jumps.n, src=jumps.src[~inner], dst=jumps.dst[~inner],
                      weight=jumps.weight[~inner])
        flows = solve_flows(jumps, rate, dwell, variety, cap, allowed)
    return first


def top_share(flows: Flows) -> float:
    """The share of the jumps the most taken one takes in ``flows``."""
    return float(flows.jump.max() / max(flows.rate, 1e-300)) if flows.jump.size else 0.0


def relaxed_flows(options: JumpOptions, score: np.ndarray, step: float, dwell: int,
                  allowed: np.ndarray, visits: np.ndarray, rate: float, variety: float
                  ) -> tuple[Jumps, Flows] | None:
    """The flow over :func:`allowed_jumps` at the least visibility limit of ``LIMITS`` whose
    flow shows at least ``NEAR_PART`` of the frames the most showing one does (see
    :func:`steered_graph` for the rest). At each limit, jump sources are ``SPREADS`` dwells
    apart, the first that lets no jump take more than ``CAP`` of the jumps, else the one whose
    most taken jump takes least (more sources, each a little less free): on box.mp4 held
    right, with sources a dwell apart, the one run's end took 0.61 of the jumps, half a
    dwell apart 0.15."""
    found, seen = [], set()
    for limit in LIMITS:
        best = None
        for spread in SPREADS:
            got = allowed_jumps(options, score, step, dwell, allowed, limit, spread)
            if got is None:
                continue
            jumps, part = got
            key = (jumps.src.tobytes(), jumps.dst.tobytes())
            if key in seen:  # the same jumps as before: the same flow
                continue
            seen.add(key)
            there = np.where(part, visits, 0.0)
            if there.sum() <= 0:
                there = part.astype(np.float64)
            ends = int(np.count_nonzero(part & ~np.append(part[1:], False)))
            cap = min(CAP, 1.0 / (BRANCHES * ends))
            jumps, flows = connected_flows(jumps, rate, dwell,
                                           Variety.of(there[part] / there.sum(), variety), cap,
                                           part[:jumps.n])
            if flows is None or flows.rate <= 0:
                continue
            if best is None or top_share(flows) < top_share(best[1]):
                best = (jumps, flows)
            if top_share(flows) <= CAP + MIN_SHARE:
                break
        if best is not None:
            found.append(best + (int(np.count_nonzero(best[1].visits > MIN_SHARE)),))
        pick = _least_limit(found)
        if pick is not None and pick[2] >= NEAR_PART * allowed.sum():  # no larger limit can
            # show enough more to pass it over (a flow shows only allowed frames): on the
            # shuttle, the first limit shows 108 of 112 frames, and the other eight tries
            # found the same jumps
            break
    pick = _least_limit(found)
    return None if pick is None else pick[:2]


def _least_limit(found: list) -> tuple | None:
    """The first of ``found`` (jumps, flows, frames shown; by limit) that shows at least
    ``NEAR_PART`` of the frames the most showing one does."""
    most = max((f[2] for f in found), default=0)
    return next((f for f in found if f[2] >= NEAR_PART * most), None)


def merge_rows(lp: TransitionGraph, table: TransitionGraph, shown: np.ndarray,
               score: np.ndarray) -> TransitionGraph:
    """``lp``'s rows where ``shown``; elsewhere ``table``'s, keeping only the moves that bring
    play closer, in moves, to the frames shown: the control table's own cheapest loop may lie
    outside them and would hold play there for good. A jump's move ends where play may next
    choose, ``dwell`` frames after it lands. A row with no such move jumps where play is in
    the frames shown when it may next choose, as little visibly as ``score`` (the clip's
    visibility) finds."""
    from scipy import sparse
    from scipy.sparse.csgraph import dijkstra
    n, dwell = lp.n, lp.dwell
    free_at = np.minimum(np.arange(n) + dwell, n - 1)  # where play landing on j next chooses
    after = np.where(table.dst == table.src + 1, table.dst, free_at[table.dst])
    moves = sparse.csr_matrix((np.ones(after.size), (table.src, after)), shape=(n, n))
    hops = dijkstra(moves.T, indices=np.flatnonzero(shown), unweighted=True, min_only=True)
    into = np.flatnonzero(shown[free_at]) if shown[free_at].any() else np.flatnonzero(shown)
    pieces_dst, pieces_prob = [], []
    counts, recovery = np.zeros(n, np.int64), np.full(n, -1, np.int64)
    for i in range(n):
        if shown[i]:
            dst, prob = lp.row(i)
            recovery[i] = lp.recovery[i]
        else:
            a, b = table.ptr[i], table.ptr[i + 1]
            ok = (hops[after[a:b]] < hops[i]) & (table.prob[a:b] > 0)
            dst, prob = table.dst[a:b][ok], table.prob[a:b][ok]
            prob = prob / max(float(prob.sum()), 1e-30)
            if dst.size == 0:
                recovery[i] = int(into[np.argmin(score[i, into])])
        pieces_dst.append(dst)
        pieces_prob.append(prob)
        counts[i] = dst.size
    ptr = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=ptr[1:])
    return TransitionGraph(n=n, src=np.repeat(np.arange(n), counts).astype(np.int32),
                           dst=np.concatenate(pieces_dst).astype(np.int32),
                           prob=np.concatenate(pieces_prob).astype(np.float32), ptr=ptr,
                           recovery=recovery.astype(np.int32), dwell=dwell)


def cannot_follow(allowed: np.ndarray, dwell: int) -> bool:
    """Whether fewer than two runs of ``allowed`` frames are longer than ``dwell``: a landing
    waits ``dwell`` frames before it may jump again, so play cannot stay inside shorter
    runs, and inside one run it can only loop (tree.avi held left: one run of 8 frames at
    the clip's end, played as an 11-frame loop)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], allowed.astype(int), [0]])))
    return int(np.count_nonzero(edges[1::2] - edges[::2] > dwell)) < 2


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
    found = relaxed_flows(steered_options(options, table, base.cost), base.cost, step, dwell,
                          allowed, visits, sel.target_rate, STEER_VARIETY)
    if found is None:
        return table.graph
    jumps, flows = found
    lp = flow_graph(options, jumps, flows, dwell)
    shown = np.zeros(base.n, bool)
    shown[:jumps.n] = flows.visits > MIN_SHARE
    return merge_rows(lp, table.graph, shown, base.cost)
