"""Jump rate: how often random play over a transition graph jumps, computed, not simulated.

Random play is a Markov chain: from frame i it plays on to i+1 with probability r_i (the
successor's share of the row) and otherwise jumps. Its stationary jump rate is
sum_i pi_i (1 - r_i) per output frame. Solving pi = pi P directly costs O(N^3); but the chain
has structure: between two jumps it only plays forward. So we iterate the *embedded* chain on
landing frames instead: from a landing distribution y, the frames played before the next jump
are x = y (I - S)^-1 (S the successor part: x_i = y_i + r_{i-1} x_{i-1}, one linear recurrence,
solved by a doubling scan in log2 N vector steps), and the next landing distribution is x J
(J the jump part). The rate is then sum(y) / sum(x) at the fixed point: one over the mean run.
The fixed point is found on the embedded chain itself, built once as a small matrix over the
landing frames and stepped (then squared where it settles slowly): exact also where jumps are
rare or periodic. Beyond ``EXACT_STATES`` landing frames the landing distribution is iterated
through the doubling scan instead, each step O(E log N) vector work.

A graph with a dwell (``graph.dwell`` = K frames) never jumps in the K frames after a landing:
play from a landing frame j runs on to min(j + K, N - 1) whatever the rows say, and only from
there may jump. So each landing is first carried K frames on (each of those frames visited
once), and the recurrence above starts from where it is carried to.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from installation.texture.probabilities import TransitionGraph

RATE_TOLERANCE = 1e-6  # relative change of the rate between two iterations at convergence


def forward_runs(y: np.ndarray, r: np.ndarray) -> np.ndarray:
    """x_i = y_i + r_{i-1} x_{i-1} (x_0 = y_0): the expected visits of each frame, given landing
    mass ``y``, before the next jump. A Hillis-Steele scan over affine maps: exact, vectorised."""
    a = np.empty_like(r)
    a[0] = 0.0
    a[1:] = r[:-1]
    x = y.astype(np.float64).copy()
    shift = 1
    while shift < x.size:
        x[shift:] += a[shift:] * x[:-shift]
        a[shift:] *= a[:-shift]
        shift *= 2
    return x


def chain_parts(graph: TransitionGraph, fallback: int = 0):
    """(r, src, dst, prob): the successor probability of every frame and the jump edges.

    A frame with an empty row jumps to its recovery frame (or ``fallback``), as the player does.
    """
    n = graph.n
    src = graph.src.astype(np.int64)
    dst = graph.dst.astype(np.int64)
    prob = graph.prob.astype(np.float64)
    succ = dst == src + 1
    r = np.zeros(n)
    r[src[succ]] = prob[succ]
    jumps = ~succ
    js, jd, jp = src[jumps], dst[jumps], prob[jumps]
    empty = np.flatnonzero(np.diff(graph.ptr) == 0)
    if empty.size:
        rec = graph.recovery[empty].astype(np.int64)
        rec = np.where(rec >= 0, rec, fallback)
        js = np.concatenate([js, empty])
        jd = np.concatenate([jd, rec])
        jp = np.concatenate([jp, np.ones(empty.size)])
    return r, js, jd, jp


EXACT_STATES = 600  # landing frames up to which the embedded chain is solved by squaring
STEPS = 64  # steps of the lazy embedded chain before its powers of two are used
SQUARINGS = 40  # at most: then (I + M) / 2 raised up to 2^40, far beyond any mixing time
SETTLED = 1e-9  # largest change of a landing probability at which the squaring stops


def dwell_visits(y: np.ndarray, dwell: int) -> tuple[np.ndarray, np.ndarray]:
    """(carried, held): landing mass ``y`` carried ``dwell`` frames on (to at most the last
    frame), where play may first jump; and the visits of the frames it passed on the way."""
    n = y.size
    if dwell <= 0:
        return y, np.zeros(n)
    land = np.flatnonzero(y)
    end = np.minimum(land + dwell, n - 1)
    carried = np.bincount(end, weights=y[land], minlength=n)
    edges = np.bincount(land, weights=y[land], minlength=n + 1)
    edges -= np.bincount(end, weights=y[land], minlength=n + 1)
    return carried, np.cumsum(edges)[:n]


def free_and_total(y: np.ndarray, r: np.ndarray, dwell: int) -> tuple[np.ndarray, np.ndarray]:
    """(free, total) visits of each frame before the next jump, given landing mass ``y``:
    ``free`` counts the visits where play may jump (after the dwell), ``total`` all."""
    carried, held = dwell_visits(y, dwell)
    free = forward_runs(carried, r)
    return free, free + held


def stationary_visits(graph: TransitionGraph, start: int = 0, fallback: int = 0,
                      max_iterations: int = 2000):
    """(rate, visits, src, dst, flow): the long-run jumps per output frame of random play from
    ``start``, the share of output frames each source frame takes, and each jump edge's share
    of the jumps.

    With at most ``EXACT_STATES`` landing frames the embedded chain is solved directly
    (:func:`embedded_landing`); beyond, it is iterated (:func:`iterated_landing`)."""
    n = graph.n
    r, js, jd, jp = chain_parts(graph, fallback)
    start = min(start, n - 1)
    states = np.unique(np.concatenate([jd, [start]]))
    if states.size <= EXACT_STATES:
        y = embedded_landing(r, js, jd, jp, states, start, graph.dwell)
    else:
        y = iterated_landing(r, js, jd, jp, start, max_iterations, graph.dwell)
    free, total = free_and_total(y, r, graph.dwell)
    rate = float(y.sum() / total.sum())
    flow = free[js] * jp
    return rate, total / total.sum(), js, jd, flow / max(flow.sum(), 1e-300)


def stationary_jumps(graph: TransitionGraph, start: int = 0, fallback: int = 0,
                     max_iterations: int = 2000):
    """The long-run jumps per output frame of random play from ``start``, and each jump
    edge's share of them: (rate, src, dst, flow) (see :func:`stationary_visits`)."""
    rate, _, js, jd, flow = stationary_visits(graph, start, fallback, max_iterations)
    return rate, js, jd, flow


def embedded_landing(r: np.ndarray, js: np.ndarray, jd: np.ndarray, jp: np.ndarray,
                     states: np.ndarray, start: int, dwell: int = 0) -> np.ndarray:
    """The landing distribution (length n) that random play from ``start`` settles to.

    From a landing frame j, play reaches frame s >= j with probability S(j, s), the product
    of the successor probabilities r over [j, s), and jumps there along each of s's jump edges:
    the embedded chain M over the t landing frames is S (t x sources) times the sources' jump
    probabilities (sources x t). Its lazy
    form (I + M) / 2 (aperiodic: a periodic jump pattern settles too) is stepped from
    ``start`` until it stops changing: with several closed groups of frames, the mix that play
    from ``start`` sees. Where it has not settled after ``STEPS`` steps (jumps rare or
    periodic: step by step would need thousands), each further step applies the chain raised
    to the next power of two, by squaring. With a ``dwell``, play from j may first jump at
    min(j + dwell, N - 1)."""
    n = r.size
    if js.size == 0:  # plays to the end and stays: nothing to settle
        y = np.zeros(n)
        y[start] = 1.0
        return y
    zero = r <= 0
    logs = np.concatenate([[0.0], np.cumsum(np.log(np.where(zero, 1.0, r)))])
    zeros = np.concatenate([[0], np.cumsum(zero)])
    sources, row = np.unique(js, return_inverse=True)
    t = states.size
    free = np.minimum(states + max(dwell, 0), n - 1)  # where play from each landing may jump
    with np.errstate(under="ignore"):  # S(j, s) for every landing frame j and source s
        reach = np.where((zeros[sources][None, :] == zeros[free][:, None])
                         & (sources[None, :] >= free[:, None]),
                         np.exp(np.minimum(logs[sources][None, :] - logs[free][:, None],
                                           0.0)), 0.0)
    jumps = np.zeros((sources.size, t))  # each source's jump probabilities by landing frame
    np.add.at(jumps, (row, np.searchsorted(states, jd)), jp)
    m = reach @ jumps
    m /= np.maximum(m.sum(axis=1, keepdims=True), 1e-300)
    lazy = 0.5 * (np.eye(t) + m)
    pi = np.zeros(t)
    pi[np.searchsorted(states, start)] = 1.0
    for step in range(STEPS + SQUARINGS):  # most chains settle in a few tens of steps; a
        # slow one is then raised to powers of two (t^3 a squaring, t^2 a step)
        nxt = pi @ lazy
        if step >= STEPS:
            lazy = lazy @ lazy
        if np.max(np.abs(nxt - pi)) <= SETTLED:
            pi = nxt
            break
        pi = nxt
    y = np.zeros(n)
    y[states] = pi
    return y


def iterated_landing(r: np.ndarray, js: np.ndarray, jd: np.ndarray, jp: np.ndarray,
                     start: int, max_iterations: int, dwell: int = 0) -> np.ndarray:
    """The landing distribution by iterating the embedded chain from ``start`` (to
    ``RATE_TOLERANCE`` in the rate). It is iterated lazily (half old, half new), so a periodic
    jump pattern converges too; a chain with several closed groups gives the mix that play
    from ``start`` would see."""
    n = r.size
    y = np.zeros(n)
    y[start] = 1.0
    prev = np.nan
    for _ in range(max_iterations):
        free, total = free_and_total(y, r, dwell)
        rate = float(y.sum() / total.sum())
        if np.isfinite(prev) and abs(rate - prev) <= RATE_TOLERANCE * rate:
            break
        prev = rate
        landed = np.bincount(jd, weights=free[js] * jp, minlength=n)
        y = 0.5 * y + 0.5 * landed / max(landed.sum(), 1e-300)
    return y


def jump_rate_per_frame(graph: TransitionGraph, start: int = 0, fallback: int = 0) -> float:
    """The long-run jumps per output frame of random play from ``start``."""
    return stationary_jumps(graph, start, fallback)[0]


GRID = np.geomspace(1e-4, 10.0, 11)  # sigma in units of (mean C)^p, scanned before bisecting
STEPS = 16  # bisection steps at most (each one graph and one rate)


def fit_sigma(build: Callable[[float], TransitionGraph], target: float, unit: float,
              start: int = 0, fallback: int = 0, tick: Callable[[], None] = lambda: None
              ) -> tuple[float, TransitionGraph, float]:
    """(sigma, graph, rate): the graph ``build(sigma)`` of the paper's rule whose random play
    jumps ``target`` times per frame, or the closest one.

    The rate is not monotone in sigma: a tiny sigma follows the cheapest policy (which jumps
    wherever a loop pays), a huge one spreads every row evenly. So a coarse log grid (``GRID``
    x ``unit``) brackets the target, and a log-bisection refines it to 2%. Where no sigma
    reaches the target, the grid's closest is the answer. ``tick`` after each graph."""
    def evaluate(sigma: float):
        tick()
        g = build(sigma)
        return sigma, g, jump_rate_per_frame(g, start, fallback)

    def close(e) -> bool:
        return abs(e[2] - target) <= 0.02 * target

    scan = [evaluate(float(m * unit)) for m in GRID]
    reached = [e for e in scan if close(e)]
    if reached:  # the smallest sigma that reaches the rate: the sharpest such rule, and the
        # same choice when two grid sigmas both reach it to within rounding
        return reached[0]
    best = min(scan, key=lambda e: abs(e[2] - target))
    for a, b in zip(scan, scan[1:]):
        if min(a[2], b[2]) < target < max(a[2], b[2]):
            return bisect(evaluate, a, b, target, best, close)
    return best


def bisect(evaluate, lo_e, hi_e, target: float, best, close):
    """Log-bisection of ``evaluate(sigma)`` (entries: sigma, graph, rate) between the two
    evaluated ends towards ``target``; the closest result seen (``best`` to begin with)."""
    lo, hi = np.log(lo_e[0]), np.log(hi_e[0])
    rising = hi_e[2] > lo_e[2]
    for _ in range(STEPS):
        mid = 0.5 * (lo + hi)
        e = evaluate(float(np.exp(mid)))
        if abs(e[2] - target) < abs(best[2] - target):
            best = e
        if close(e):
            break
        if (e[2] > target) == rising:
            hi = mid
        else:
            lo = mid
    return best
