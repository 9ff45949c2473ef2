"""Future-cost tables of a sprite: free play, stillness and K directions at two paces, blended
per frame.

The animation cost of landing on frame j while the wanted direction is u is the paper's
``alpha C + beta angle(v_j, u)``: the texture core's direction term (``direction_penalty``)
added to C^p before the future cost is solved. One table per direction u_k = 2 pi k / K, solved
once; a wanted direction between two of them blends the two nearest tables linearly in angle,
so the sprite turns smoothly rather than in K steps. The stick's magnitude gates the pace: each
direction has a full-pace table, which charges frames slower than the clip's median speed a
little (up to ``SLOW_WEIGHT``: the angle term alone finds a slow frame heading the right way as
good as a fast one), and a gentle one, which charges frames faster than half the median speed
(so slow frames, or still ones, heading that way); the magnitude blends the two. A still table
(penalty growing with speed) serves a wanted vector of zero.

The tables are solved by the core's policy iteration with a sweep over each frame's candidate
jumps only (:mod:`installation.sprites.sprite_distance`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from installation.errors import UserError
from installation.sprites.sprite_distance import SpriteCosts
from installation.texture.future_cost import evaluate_policy, policy_iteration
from installation.texture.steering import direction_penalty

DEFAULT_DIRECTIONS = 16
DIRECTION_WEIGHT = 6.0  # beta, in mean costs per (angle / pi)
STILL_WEIGHT = 8.0  # the still table's penalty per median speed, in mean costs
GENTLE_WEIGHT = 2.0  # a gentle table's, per median speed above GENTLE_SPEED: less than the
# angle term's, so a gentle push picks slow frames that head its way, never ones that do not
SLOW_WEIGHT = 1.0  # a direction table's penalty on a still frame, in mean costs (see below)
GENTLE_SPEED = 0.5  # a gentle table charges frames faster than this share of the median speed


def sparse_sweep(costs: SpriteCosts, penalty: np.ndarray):
    """A Bellman sweep over the candidates, for :func:`policy_iteration`: (best destination,
    min_j (C^p + penalty_j + discounted_j), the C^p + penalty of that jump) per frame."""
    step_cost = costs.cost_p + penalty[costs.dst]
    rows = np.arange(costs.frames)

    def sweep(discounted: np.ndarray):
        q = step_cost + discounted[costs.dst]
        k = np.argmin(q, axis=1)
        return costs.dst[rows, k], q[rows, k], step_cost[rows, k]
    return sweep, step_cost


def start_policy(costs: SpriteCosts, segments: list[tuple[int, int]]) -> np.ndarray:
    """A policy with finite cost where one is easy to see: in each stretch, play to the source
    of its cheapest backward candidate and take it; later frames take their cheapest candidate
    into a stretch's loop. Policy iteration improves it from there."""
    r = costs.frames
    rows = np.arange(r)
    policy = costs.dst[:, 0].copy()
    loops = []
    for a0, a1 in segments:
        seg = slice(a0, a1)
        back = (costs.dst[seg] <= rows[seg, None]) & (costs.dst[seg] >= a0)
        c = np.where(back, costs.cost_p[seg], np.inf)
        flat = int(np.argmin(c))
        s, k = divmod(flat, c.shape[1])
        if np.isfinite(c[s, k]):
            policy[a0 + s] = costs.dst[a0 + s, k]
            loops.append((int(costs.dst[a0 + s, k]), a0 + s))
    if not loops:
        return policy
    inside = np.zeros(r, bool)
    for d, s in loops:
        inside[d:s + 1] = True
    for a0, a1 in segments:
        ends = [s for d, s in loops if a0 <= s < a1]
        after = ends[0] + 1 if ends else a0
        for i in range(after, a1):
            c = np.where(inside[costs.dst[i]], costs.cost_p[i], np.inf)
            k = int(np.argmin(c))
            if np.isfinite(c[k]):
                policy[i] = costs.dst[i, k]
    return policy


def finite_policy(costs: SpriteCosts, policy: np.ndarray, alpha: float) -> np.ndarray:
    """``policy`` with every row that can play on forever set to a choice that does.

    Frames where the subject is cut by the picture's edge, or absent, are never landed on, so
    a stretch of them is a dead end inside the clip; ``start_policy`` may play into it (or
    take a loop that runs through it) from every frame, and improvement only moves a row to a
    destination already finite, so a policy infinite everywhere would stay so. Value
    iteration from zero until the set of rows that survive stops changing finds the rows that
    can avoid every dead end forever; their greedy choices stay inside that set, so they are
    finite, and the dead stretch is routed around as the method routes around its dead end.
    """
    rows = np.arange(costs.frames)
    step = costs.cost_p[rows, np.argmax(costs.dst == policy[:, None], axis=1)]
    m = evaluate_policy(step, policy, alpha)
    if np.isfinite(m).all():
        return policy
    sweep, _ = sparse_sweep(costs, np.zeros(costs.frames))
    v, alive = np.zeros(costs.frames), None
    for _ in range(costs.frames + 1):
        best, v, _ = sweep(alpha * v)
        now = np.isfinite(v)
        if alive is not None and np.array_equal(now, alive):
            break
        alive = now
    return np.where(~np.isfinite(m) & alive, best, policy)


@dataclass(frozen=True)
class Table:
    """One solved table: ``landing[j]`` = penalty_j + alpha m_j, what choosing j adds to the
    C^p of the jump."""

    landing: np.ndarray
    min_cost: np.ndarray


class SpriteTables:
    """The free and still tables and the 2K direction tables of one repertoire."""

    def __init__(self, costs: SpriteCosts, velocity: np.ndarray, segments, alpha: float,
                 directions: int = DEFAULT_DIRECTIONS, direction_weight: float = DIRECTION_WEIGHT,
                 still_weight: float = STILL_WEIGHT, beat: Callable[[], None] = lambda: None):
        if directions < 4:
            raise UserError(f"at least 4 directions are needed, got {directions}")
        self.costs, self.alpha, self.directions = costs, alpha, directions
        self.velocity = np.asarray(velocity, np.float64)
        policy = finite_policy(costs, start_policy(costs, segments), alpha)
        speed = np.hypot(self.velocity[:, 0], self.velocity[:, 1])
        moving = speed[speed > 0]
        median = float(np.median(moving)) if moving.size else 1.0

        def solve(penalty: np.ndarray) -> Table:
            nonlocal policy
            sweep, step_cost = sparse_sweep(costs, penalty)
            where = np.argmax(costs.dst == policy[:, None], axis=1)
            step = step_cost[np.arange(costs.frames), where]
            fut = policy_iteration(sweep, policy, step, alpha)
            policy = fut.policy  # a warm start for the next table
            beat()
            return Table(landing=penalty + alpha * fut.min_cost, min_cost=fut.min_cost)

        zero = np.zeros(costs.frames)
        self.free = solve(zero)
        self.still = solve(still_weight * costs.unit * speed / max(median, 1e-9))
        relative = speed / max(median, 1e-9)
        too_slow = SLOW_WEIGHT * costs.unit * np.clip(1.0 - relative, 0.0, 1.0)
        too_fast = GENTLE_WEIGHT * costs.unit * np.clip(relative - GENTLE_SPEED, 0.0, None)
        angle = [direction_penalty(self.velocity, self.direction(k), direction_weight,
                                   costs.unit) for k in range(directions)]
        self.by_direction = [solve(too_slow + a) for a in angle]
        self.gentle = [solve(too_fast + a) for a in angle]

    def direction(self, k: int) -> tuple[float, float]:
        a = 2 * math.pi * k / self.directions
        return (math.cos(a), math.sin(a))

    def blend(self, u: tuple[float, float] | None, magnitude: float = 1.0
              ) -> list[tuple[float, Table]]:
        """(weight, table) pairs for a wanted direction ``u`` (None: free play) at stick
        magnitude 0..1: the two nearest directions, linearly in angle, each its full-pace
        table times the magnitude and its gentle table for the rest."""
        if u is None:
            return [(1.0, self.free)]
        pos = (math.atan2(u[1], u[0]) / (2 * math.pi) * self.directions) % self.directions
        k0 = int(math.floor(pos)) % self.directions
        f = pos - math.floor(pos)
        m = min(max(magnitude, 0.0), 1.0)
        k1 = (k0 + 1) % self.directions
        out = [(m * (1 - f), self.by_direction[k0]), (m * f, self.by_direction[k1]),
               ((1 - m) * (1 - f), self.gentle[k0]), ((1 - m) * f, self.gentle[k1])]
        return [(w, t) for w, t in out if w > 0]

    def landing(self, blend: list[tuple[float, Table]], dst: np.ndarray) -> np.ndarray:
        """The blended landing cost of frames ``dst`` (+inf where a table has it infinite)."""
        out = np.zeros(dst.shape)
        for w, t in blend:
            out += w * t.landing[dst]
        return out
