"""Path fitting and steering on the motion graph: both search walks that follow a ground path.

Path fitting minimises the sum over output frames of the squared ground distance between the
root and the path point at the root's arc length (the walk is first placed on the path's start,
facing along it). Branch and bound searches the walks of the next ``horizon`` frames, commits
the first ``commit`` frames of the best, and searches again; the rest of that best walk is the
next search's first bound. Steering (:class:`StickDriver`) fits, before each commit, a
straight path the way the stick points. Both play their moves through
:meth:`~installation.motion.synthesis.Walker.play`.
"""
from __future__ import annotations

import bisect
import math
import time
from typing import Callable

import numpy as np

from installation.motion.synthesis import Walker
from installation.texture.markov import sample_next


class Path:
    """A polyline on the ground, parametrised by arc length."""

    def __init__(self, points):
        self.points = np.asarray(points, np.float64)
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self.cum[-1])
        self._end = self.end_direction()
        self._cum, self._xz = self.cum.tolist(), self.points.tolist()

    def point(self, s: float) -> tuple[float, float]:
        """:meth:`at` for one arc length, in plain floats (the search's inner loop)."""
        if s >= self.length:
            x, z = self._xz[-1]
            return x + (s - self.length) * self._end[0], z + (s - self.length) * self._end[1]
        if s <= 0.0:
            return tuple(self._xz[0])
        k = bisect.bisect_right(self._cum, s) - 1
        span = self._cum[k + 1] - self._cum[k]
        f = (s - self._cum[k]) / span if span > 0 else 0.0
        (x0, z0), (x1, z1) = self._xz[k], self._xz[k + 1]
        return x0 + f * (x1 - x0), z0 + f * (z1 - z0)

    def direction(self) -> np.ndarray:
        """The unit direction of the first segment of non-zero length."""
        seg = np.diff(self.points, axis=0)
        norm = np.linalg.norm(seg, axis=1)
        first = int(np.argmax(norm > 0)) if (norm > 0).any() else 0
        return seg[first] / norm[first] if norm[first] > 0 else np.array([0.0, 1.0])

    def at(self, s: np.ndarray) -> np.ndarray:
        """The point at arc length ``s``; past the end, the last segment goes on straight (a
        search that looks beyond the end scores walking on, not turning back to the end)."""
        s = np.asarray(s, np.float64)
        inside = np.clip(s, 0.0, self.length)
        out = np.column_stack([np.interp(inside, self.cum, self.points[:, 0]),
                               np.interp(inside, self.cum, self.points[:, 1])])
        return out + np.maximum(s - self.length, 0.0)[:, None] * self._end

    def end_direction(self) -> np.ndarray:
        """The unit direction of the last segment of non-zero length."""
        seg = np.diff(self.points, axis=0)
        norm = np.linalg.norm(seg, axis=1)
        last = len(norm) - 1 - int(np.argmax(norm[::-1] > 0))
        return seg[last] / norm[last] if norm[last] > 0 else np.zeros(2)


def search(walker: Walker, path: Path, s0: float, horizon: int, budget: int = 60_000,
           seed: list[int] | tuple = ()) -> list[int]:
    """The moves of the walk of ``horizon`` frames whose root follows ``path`` (from arc length
    ``s0``) best, by depth-first branch and bound.

    The first bound is a complete walk: ``seed`` (moves legal from the walker's node, such as
    the uncommitted rest of the previous search's best walk) extended greedily to the horizon.
    A partial walk is dropped as soon as its error reaches the best complete one, and also when
    another partial walk has already reached the same node after the same number of frames with
    the same placement (to a tenth of a frame's travel and a degree) for no more error: the two
    have the same futures. Children are tried cheapest error per frame first. At most
    ``budget`` partial walks are expanded; the best found by then is used."""
    start = (walker.node, walker.place, walker.last, s0)
    quantum = 0.1 * max(walker.takes.mean_speed(), 1e-9)

    roots_of, options = walker.roots_of, walker.options

    def step(state, used, move):
        node, place, (lx, lz), s = state
        points, nxt, after = roots_of(node, place, move)
        err, arc = 0.0, s
        for f, (wx, wz) in enumerate(points):
            arc += math.hypot(wx - lx, wz - lz)
            lx, lz = wx, wz
            if used + f < horizon:  # frames past the horizon are not scored
                px, pz = path.point(arc)
                err += (wx - px) ** 2 + (wz - pz) ** 2
        return err, len(points), (nxt, after, (lx, lz), arc)

    # the incumbent: the seed, then the cheapest next move until the horizon
    state, used, cost, moves = start, 0, 0.0, []
    for move in seed:
        if used >= horizon or move not in walker.options(state[0]):
            break
        err, n, state = step(state, used, move)
        cost, used = cost + err, used + n
        moves.append(move)
    while used < horizon and walker.options(state[0]):
        err, n, state, move = min((step(state, used, m) + (m,) for m in walker.options(state[0])),
                                  key=lambda c: c[0] / c[1])
        cost, used = cost + err, used + n
        moves.append(move)
    best = [cost, moves]
    seen: dict[tuple, float] = {}
    expanded = [0]

    def visit(state, used, cost, moves):
        if used >= horizon or not options(state[0]):
            if cost < best[0]:
                best[0], best[1] = cost, list(moves)
            return
        node, place = state[0], state[1]
        key = (node, used, round(place[1] / quantum), round(place[2] / quantum),
               round(math.degrees(place[0])))
        if seen.get(key, math.inf) <= cost:
            return
        seen[key] = cost
        children = [step(state, used, m) + (m,) for m in options(node)]
        for err, n, nxt, move in sorted(children, key=lambda c: c[0] / c[1]):
            if cost + err >= best[0] or expanded[0] >= budget:
                continue
            expanded[0] += 1
            moves.append(move)
            visit(nxt, used + n, cost + err, moves)
            moves.pop()

    visit(start, 0, 0.0, [])
    return best[1]


def fit_path(walker: Walker, path: Path, frames: int, horizon: int, commit: int,
             timings: list | None = None) -> None:
    """Follow ``path`` until its end is reached (by arc length) or ``frames`` are out. The
    character is first placed on the path's start, facing along it. The output ends at the
    frame that reaches the path's end: the commit that got there may have played on past it
    (the walker's own state is then past the output's end; the fit is over)."""
    walker.face(path.points[0], path.direction())
    rest: list[int] = []
    while len(walker.out.frames) < frames and walker.s < path.length:
        t0 = time.perf_counter()
        moves = search(walker, path, walker.s, horizon, seed=rest)
        if timings is not None:
            timings.append(time.perf_counter() - t0)
        if not moves:  # a dead end: nothing more can be played
            break
        done = played = 0
        for move in moves:
            done += walker.play(move)
            played += 1
            if done >= commit or len(walker.out.frames) >= frames or walker.s >= path.length:
                break
        rest = moves[played:]
    walker.out.truncate(min(frames, walker.out.frames_within(path.length)))


class StickDriver:
    """Live steering, one commit at a time: before each commit the stick ((right, forward),
    or None at rest) turns the character: its angle off forward, taken clockwise seen from
    above (to the character's right, +y up), turns the current heading, and a straight path
    that way from the root is fitted as above. Held right, the character keeps turning right.
    With the stick at rest the walk takes one random branch. Offline (:func:`steer_walk`) and
    live playback step it the same way, so what a test steers is what a visitor steers."""

    def __init__(self, walker: Walker, horizon: int, commit: int, rng: np.random.Generator):
        self.walker, self.horizon, self.commit, self.rng = walker, horizon, commit, rng
        self.reach = 2.0 * horizon * walker.takes.mean_speed()
        self.rest: list[int] = []

    def step(self, stick: tuple | None) -> bool:
        """Play at least one frame more, steered by ``stick``; False at a dead end."""
        w = self.walker
        if stick is None:
            options = w.options(w.node)
            w.play(sample_next(np.array(options), np.ones(len(options)), self.rng))
            self.rest = []
            return True
        yaw = w.heading() - float(np.arctan2(stick[0], stick[1]))
        path = Path([w.last, w.last + self.reach * np.array([np.sin(yaw), np.cos(yaw)])])
        moves = search(w, path, 0.0, self.horizon, seed=self.rest)
        if not moves:
            return False
        done = played = 0
        for move in moves:
            done += w.play(move)
            played += 1
            if done >= self.commit:
                break
        self.rest = moves[played:]
        return True


def steer_walk(walker: Walker, frames: int, stick: Callable[[int], tuple | None],
               horizon: int, commit: int, rng: np.random.Generator) -> None:
    """Offline steering: ``stick(output frame)`` is read before each :class:`StickDriver` step."""
    driver = StickDriver(walker, horizon, commit, rng)
    while len(walker.out.frames) < frames and driver.step(stick(len(walker.out.frames))):
        pass
    del walker.out.frames[frames:], walker.out.trans[frames:], walker.out.rot[frames:]
