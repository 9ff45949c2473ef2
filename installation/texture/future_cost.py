"""Future cost: F[i -> j] = C[i -> j]^p + alpha * min_k F[j -> k], solved to convergence.

F only depends on the per-frame minimum m_j = min_k F[j -> k], so we solve the Bellman equation

    m_i = min_j ( C^p[i, j] + alpha * m_j )

for the vector m and form F = C^p + alpha * m[None, :] once at the end. With alpha = 0.995 plain
simultaneous sweeps contract by only 0.5% each and need thousands of sweeps. We use policy
iteration instead: the policy pi(i) = argmin_j is evaluated *exactly* (on the functional graph
i -> pi(i), by pointer doubling over 2^k steps), then improved by one full sweep. It converges in a
handful of sweeps, and every sweep updates every row from a fresh m (no aliased copy).

Frames whose every path runs into the dead end (the last frame) keep m = +inf, so nothing jumps
towards them.

With a dwell of K frames (play runs on K frames after each jump before it may jump again), a
jump i -> j commits to the K plain steps after it: its future is the landing value
H_j = sum_{a<K} alpha^a s_{j+a} + alpha^K m_{j+K} (s_t: the cost of the step t -> t+1, the
control penalty of t+1), while playing on to i+1 keeps m_{i+1}. So F[i -> j] = C^p[i, j] +
alpha H_j for jumps and C^p[i, i+1] + alpha m_{i+1} for the successor; a policy's jump is one
step of K+1 frames (discount alpha^(K+1)) in the evaluation. A steered table solved so plans
around the dwell instead of jumping every frame.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from installation.errors import UserError

DEFAULT_TOLERANCE = 1e-7  # max relative change of m between two sweeps


@dataclass(frozen=True)
class FutureCost:
    min_cost: np.ndarray  # m_i = min_k F[i -> k], float64, +inf for doomed frames
    sweeps: int  # full Bellman sweeps (policy improvements) it took
    residual: float  # max relative Bellman residual at the end
    tolerance: float
    policy: np.ndarray | None = None  # the final policy pi(i) (a warm start for a later solve)
    landing: np.ndarray | None = None  # H_j, the value of landing at j with a dwell (None: m)

    @property
    def converged(self) -> bool:
        """False when the sweep limit ran out first (the costs are then only approximate)."""
        return self.residual <= self.tolerance

    def matrix(self, cost_p: np.ndarray, alpha: float) -> np.ndarray:
        """F[i -> j] = C^p[i, j] + alpha * m_j as float64 (inf stays inf); with a dwell, alpha
        * H_j for the jumps (see the module)."""
        with np.errstate(invalid="ignore"):
            if self.landing is None:
                return cost_p + alpha * self.min_cost[None, :]
            f = cost_p + alpha * self.landing[None, :]
            i = np.arange(cost_p.shape[0] - 1)
            f[i, i + 1] = cost_p[i, i + 1] + alpha * self.min_cost[i + 1]
            return f


def evaluate_policy(step_cost: np.ndarray, policy: np.ndarray, alpha: float,
                    horizon_bits: int | None = None,
                    discount: np.ndarray | None = None) -> np.ndarray:
    """sum_t alpha^t step_cost[pi^t(i)] for every i, by pointer doubling; with ``discount``
    (per node: the discount of its one step, a dwell's jump spanning several frames), the
    discounts multiply along the path instead.

    After k doublings the sum covers 2^k steps; we stop when alpha^(2^k) is below float64
    resolution relative to the sum, so the result is exact to rounding.
    """
    if horizon_bits is None:
        # alpha^(2^k) < 1e-17  <=>  2^k > 17 ln 10 / -ln alpha; and 2^k > N, so that every path
        # has reached its final cycle (see below)
        steps = max(17 * np.log(10) / max(-np.log(alpha), 1e-300), 2.0 * policy.size)
        horizon_bits = int(np.ceil(np.log2(max(steps, 2.0))))
    total = step_cost.astype(np.float64).copy()
    jump = policy.copy()
    discount = alpha if discount is None else discount.astype(np.float64).copy()
    for _ in range(horizon_bits):
        with np.errstate(invalid="ignore"):
            total = total + discount * total[jump]
        discount = discount * (discount if np.ndim(discount) == 0 else discount[jump])
        jump = jump[jump]
    # A path that reaches the dead end only after the horizon is still doomed: after 2^k > N
    # steps it sits on its final cycle, whose value is +inf if the cycle is the dead end.
    total[~np.isfinite(total[jump])] = np.inf
    return total


def bellman_sweep(cost_p: np.ndarray, discounted: np.ndarray,
                  rows_per_block: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """argmin_j and min_j of C^p[i, j] + discounted[j] for every row i.

    Done in blocks of rows so the temporary stays in cache: the sweep is bound by reading C^p
    once, not by writing and re-reading an N x N temporary.
    """
    n = cost_p.shape[0]
    best = np.empty(n, dtype=np.int64)
    value = np.empty(n, dtype=np.float64)
    for lo in range(0, n, rows_per_block):
        q = cost_p[lo:lo + rows_per_block] + discounted[None, :]
        b = np.argmin(q, axis=1)
        best[lo:lo + b.size] = b
        value[lo:lo + b.size] = q[np.arange(b.size), b]
    return best, value


def initial_policy(cost_p: np.ndarray) -> np.ndarray:
    """A policy with finite cost wherever one is easy to see, to start policy iteration from.

    Plain playback runs into the dead end (infinite cost everywhere), and improvement cannot
    start from all-infinite values. So: play forward to the source s of the cheapest backward
    jump, take it, and from frames after s take the cheapest transition back to s or earlier.
    Frames for which that is infinite too get finite values in later sweeps if any path exists.
    """
    n = cost_p.shape[0]
    rows = np.arange(n)
    policy = np.minimum(rows + 1, n - 1)
    back = np.where(np.tri(n, dtype=bool), cost_p, np.inf)  # j <= i: the backward jumps
    flat = int(np.argmin(back))
    s, d = divmod(flat, n)
    if not np.isfinite(back[s, d]):
        return policy
    policy[s] = d
    if s + 1 < n:
        policy[s + 1:] = np.argmin(cost_p[s + 1:, : s + 1], axis=1)
    return policy


def policy_iteration(sweep: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]],
                     policy: np.ndarray, step: np.ndarray, alpha: float,
                     tolerance: float = DEFAULT_TOLERANCE, max_sweeps: int = 200) -> FutureCost:
    """Policy iteration from ``policy`` (with ``step[i]``, the cost of i -> policy[i]).

    ``sweep(discounted)`` returns, for every row i, the best destination, min_j (C^p[i, j] +
    discounted[j]) and the C^p of that best transition. The dense solver passes a sweep over the
    N x N matrix, the incremental analyzer's sparse mode one over each frame's kept candidates.
    """
    residual = np.inf
    policy = np.asarray(policy, dtype=np.int64).copy()
    step = np.asarray(step, dtype=np.float64).copy()
    m = evaluate_policy(step, policy, alpha)
    if not np.all(np.isfinite(m)):
        policy, step = seed_closed_groups(sweep, policy, step, m, alpha)
        m = evaluate_policy(step, policy, alpha)  # the first sweep must see the seeded values
    for count in range(1, max_sweeps + 1):
        if count > 1:
            m = evaluate_policy(step, policy, alpha)
        best, m_new, best_step = sweep(alpha * m)
        finite = np.isfinite(m_new) & np.isfinite(m)
        scale = np.maximum(np.abs(m_new[finite]), 1e-300)
        residual = float(np.max(np.abs(m_new[finite] - m[finite]) / scale)) if finite.any() else 0.0
        changed = (m_new < m * (1 - 1e-12)) & np.isfinite(m_new)
        if not changed.any() and residual <= tolerance:
            return FutureCost(min_cost=m, sweeps=count, residual=residual, tolerance=tolerance,
                              policy=policy)
        policy = np.where(changed, best, policy)
        step = np.where(changed, best_step, step)
    return FutureCost(min_cost=m, sweeps=max_sweeps, residual=residual, tolerance=tolerance,
                      policy=policy)


SEED_SWEEPS = 3  # value-iteration sweeps from zero, at least, that seed rows stuck at +inf


def seed_closed_groups(sweep, policy: np.ndarray, step: np.ndarray, m: np.ndarray,
                       alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """A finite policy for rows whose start policy has infinite cost, where one exists.

    Improvement only moves a row to a destination with a finite value, so a closed group of
    frames that all start at +inf (in sparse mode, a scene whose kept jumps all stay inside it
    while the start policy plays it into the dead end) would never leave +inf. Value-iteration
    sweeps from m = 0 give every row that can avoid the dead end for that many steps a finite
    value; they run until the set of finite rows stops shrinking (a doomed stretch of L frames
    before the dead end takes L sweeps to be seen as doomed), so the greedy choices then only
    point at finite-cost transitions into rows that can avoid the dead end for good, and a
    group with a finite cycle ends on one.
    """
    v = np.zeros_like(m)
    finite = np.isfinite(v)
    for count in range(1, m.size + SEED_SWEEPS + 1):
        best, v, best_step = sweep(alpha * v)
        now = np.isfinite(v)
        if count >= SEED_SWEEPS and np.array_equal(now, finite):
            break
        finite = now
    stuck = ~np.isfinite(m) & np.isfinite(v)
    return np.where(stuck, best, policy), np.where(stuck, best_step, step)


def solve_future_cost(cost_p: np.ndarray, alpha: float, tolerance: float = DEFAULT_TOLERANCE,
                      max_sweeps: int = 200, policy: np.ndarray | None = None,
                      dwell: int = 0) -> FutureCost:
    """Solve m_i = min_j(C^p[i, j] + alpha m_j) by policy iteration (with a ``dwell``, the
    jumps' continuation is the landing value H_j: see the module).

    ``cost_p`` is C^p with +inf for forbidden transitions (and the whole last row). ``policy``
    (optional) is where to start from, e.g. the previous solution of a clip that has grown;
    :func:`initial_policy` otherwise.
    """
    if not 0.0 < alpha < 1.0:
        raise UserError(f"alpha must lie in (0, 1), got {alpha}")
    n = cost_p.shape[0]
    rows = np.arange(n)
    if policy is None:
        policy = initial_policy(cost_p)
    if dwell <= 0 or n <= dwell + 1:
        def sweep(discounted):
            best, value = bellman_sweep(cost_p, discounted)
            return best, value, cost_p[rows, best]

        return policy_iteration(sweep, policy, cost_p[rows, policy], alpha, tolerance, max_sweeps)
    return solve_with_dwell(cost_p, alpha, tolerance, max_sweeps, policy, dwell)


def held_steps(cost_p: np.ndarray, alpha: float, dwell: int) -> np.ndarray:
    """h_j = sum_{a<K} alpha^a s_{j+a}: the discounted cost of the K plain steps after landing
    at j (s_t = C^p[t, t+1]); +inf where they would run past the last frame."""
    n = cost_p.shape[0]
    s = np.full(n, np.inf)
    s[:-1] = np.diagonal(cost_p, 1)
    h = np.full(n, np.inf)
    ok = np.arange(n) + dwell <= n - 1
    acc = np.zeros(int(ok.sum()))
    for a in range(dwell):
        acc = acc + alpha ** a * s[np.flatnonzero(ok) + a]
    h[ok] = acc
    return h


def solve_with_dwell(cost_p: np.ndarray, alpha: float, tolerance: float, max_sweeps: int,
                     policy: np.ndarray, dwell: int) -> FutureCost:
    """Policy iteration where a jump commits to ``dwell`` plain steps (see the module)."""
    n = cost_p.shape[0]
    rows = np.arange(n)
    held = held_steps(cost_p, alpha, dwell)
    land = np.minimum(rows + dwell, n - 1)  # where play from a landing may first jump
    tail = alpha ** dwell

    def landing(m):
        with np.errstate(invalid="ignore"):
            return np.where(np.isfinite(held), held + tail * m[land], np.inf)

    def sweep(m):
        value_jump = landing(m)
        best, value = bellman_sweep(cost_p, alpha * value_jump)
        # the successor continues from m, not from the landing value
        on = np.full(n, np.inf)
        on[:-1] = np.diagonal(cost_p, 1) + alpha * m[1:]
        take = on <= value
        best = np.where(take, np.minimum(rows + 1, n - 1), best)
        value = np.where(take, on, value)
        return best, value

    def evaluate(pol):
        is_succ = pol == rows + 1
        step = np.where(is_succ, cost_p[rows, pol],
                        cost_p[rows, pol] + alpha * held[pol])
        nxt = np.where(is_succ, pol, land[pol])
        disc = np.where(is_succ, alpha, alpha ** (dwell + 1))
        return evaluate_policy(step, nxt, alpha, discount=disc)

    pol = np.asarray(policy, dtype=np.int64).copy()
    m = evaluate(pol)
    if not np.all(np.isfinite(m)):  # rows stuck at +inf: seeded by value sweeps from zero
        unused = np.zeros(n)  # the evaluation forms each policy's step costs itself
        pol, _ = seed_closed_groups(lambda discounted: (*sweep(discounted / alpha), unused),
                                    pol, unused, m, alpha)
        m = evaluate(pol)
    residual = np.inf
    for count in range(1, max_sweeps + 1):
        if count > 1:
            m = evaluate(pol)
        best, m_new = sweep(m)
        finite = np.isfinite(m_new) & np.isfinite(m)
        scale = np.maximum(np.abs(m_new[finite]), 1e-300)
        residual = float(np.max(np.abs(m_new[finite] - m[finite]) / scale)) if finite.any() \
            else 0.0
        changed = (m_new < m * (1 - 1e-12)) & np.isfinite(m_new)
        if not changed.any() and residual <= tolerance:
            break
        pol = np.where(changed, best, pol)
    return FutureCost(min_cost=m, sweeps=count, residual=residual, tolerance=tolerance,
                      policy=pol, landing=landing(m))
