"""Jump rate: how often random play over a transition graph jumps, computed, not simulated.

Random play is a Markov chain: from frame i it plays on to i+1 with probability r_i (the
successor's share of the row) and otherwise jumps. Its stationary jump rate is
sum_i pi_i (1 - r_i) per output frame. Solving pi = pi P directly costs O(N^3); but the chain
has structure: between two jumps it only plays forward. So we iterate the *embedded* chain on
landing frames instead: from a landing distribution y, the frames played before the next jump
are x = y (I - S)^-1 (S the successor part: x_i = y_i + r_{i-1} x_{i-1}, one linear recurrence,
solved by a doubling scan in log2 N vector steps), and the next landing distribution is x J
(J the jump part). The rate is then sum(y) / sum(x) at the fixed point: one over the mean run.
A few tens of iterations suffice, since the embedded chain mixes in a few jumps; each costs
O(E log N) vector work, so a bisection over the selection temperature is cheap and exact.
"""
from __future__ import annotations

import numpy as np

from installation.texture.probabilities import JumpOptions, TransitionGraph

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


def stationary_jumps(graph: TransitionGraph, start: int = 0, fallback: int = 0,
                     max_iterations: int = 2000):
    """The long-run jumps per output frame of random play from ``start`` (exact to
    ``RATE_TOLERANCE``). The embedded chain is iterated lazily (half old, half new), so a
    periodic jump pattern converges too; from ``start``, a chain with several closed groups
    gives the mix that play from there would see.

    Returns (rate, src, dst, flow): the jumps per frame and each jump edge's share of them.
    """
    n = graph.n
    r, js, jd, jp = chain_parts(graph, fallback)
    y = np.zeros(n)
    y[min(start, n - 1)] = 1.0
    rate = prev = np.nan
    for _ in range(max_iterations):
        x = forward_runs(y, r)
        rate = float(y.sum() / x.sum())
        if np.isfinite(prev) and abs(rate - prev) <= RATE_TOLERANCE * rate:
            break
        prev = rate
        landed = np.bincount(jd, weights=x[js] * jp, minlength=n)
        y = 0.5 * y + 0.5 * landed / max(landed.sum(), 1e-300)
    flow = x[js] * jp
    return rate, js, jd, flow / max(flow.sum(), 1e-300)


def jump_rate_per_frame(graph: TransitionGraph, start: int = 0, fallback: int = 0) -> float:
    """The long-run jumps per output frame of random play from ``start``."""
    return stationary_jumps(graph, start, fallback)[0]


GRID = np.geomspace(1e-4, 10.0, 11)  # sigma in units of (mean C)^p, scanned before bisecting
PRICES = (1e-3, 1e2)  # the range of the jump price, in units of (mean C)^p
PRICE_SIGMA = 0.1  # with a price, sigma is this fraction of it: the rate then falls smoothly
STEPS = 16  # bisection steps at most (each one graph and one rate)


def fit_sigma(options: JumpOptions, threshold: float, target: float, unit: float,
              start: int = 0, fallback: int = 0, may_price: bool = True
              ) -> tuple[float, float, TransitionGraph, float]:
    """(sigma, price, graph, rate): the graph that jumps ``target`` times per frame.

    The rate is not monotone in sigma: a tiny sigma follows the cheapest policy (which jumps
    wherever a loop pays), a huge one spreads every row evenly. So a coarse log grid (``GRID``
    x ``unit``) brackets the target, and a log-bisection refines it to 2%. Where every sigma
    jumps more often than asked (the future cost keeps taking a cheap short loop), the sigma
    a price on jumping (:meth:`JumpOptions.graph`) is bisected instead, with sigma a tenth of
    it: jumps are then taken where playing on is worse than jumping by about the price (a
    threshold on the excess future cost), and the rate falls smoothly as the price rises (a
    sharper sigma switches the cheap loop off at once, a softer one keeps every option). Where no sigma jumps as often as asked, the grid's
    best is the answer: the clip cannot do better without worse jumps. ``may_price`` False
    (a control table, whose penalty must be free to make the chain jump) never prices jumps.
    """
    def evaluate(sigma: float, price: float = 0.0):
        g = options.graph(sigma, threshold, price)
        return sigma, price, g, jump_rate_per_frame(g, start, fallback)

    def close(e) -> bool:
        return abs(e[3] - target) <= 0.02 * target

    scan = [evaluate(float(m * unit)) for m in GRID]
    best = min(scan, key=lambda e: abs(e[3] - target))
    if close(best):
        return best
    if may_price and all(e[3] > target for e in scan):
        return bisect(lambda x: evaluate(PRICE_SIGMA * x, x), PRICES[0] * unit,
                      PRICES[1] * unit, target, best, close)
    for a, b in zip(scan, scan[1:]):
        if min(a[3], b[3]) < target < max(a[3], b[3]):
            return bisect(lambda x: evaluate(x), a[0], b[0], target, best, close)
    return best


def bisect(evaluate, x0: float, x1: float, target: float, best, close):
    """Log-bisection of ``evaluate(x)`` (its rate is entry 3) between x0 and x1 towards
    ``target``; the closest result seen (``best`` to begin with)."""
    lo_e, hi_e = evaluate(x0), evaluate(x1)
    for e in (lo_e, hi_e):
        if abs(e[3] - target) < abs(best[3] - target):
            best = e
    if not min(lo_e[3], hi_e[3]) <= target <= max(lo_e[3], hi_e[3]):
        return best
    lo, hi = np.log(x0), np.log(x1)
    rising = hi_e[3] > lo_e[3]
    for _ in range(STEPS):
        mid = 0.5 * (lo + hi)
        e = evaluate(float(np.exp(mid)))
        if abs(e[3] - target) < abs(best[3] - target):
            best = e
        if close(e):
            break
        if (e[3] > target) == rising:
            hi = mid
        else:
            lo = mid
    return best
