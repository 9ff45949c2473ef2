"""Walking the motion graph: random walks, path fitting by branch and bound, steering.

A :class:`Walker` holds where the output is (a node, the ground transform that places the
current take in the world, the root's arc length) and plays moves: ``-1`` is the natural
successor, ``n >= 0`` transition n of the graph (its k blended frames, then its target
frame). Every way of choosing moves (a random draw, a path search, a stick) goes through
:meth:`Walker.play`, so the output motion, its SEQ.json and the search's prediction of the
root agree frame for frame.

Path fitting minimises the sum over output frames of the squared ground distance between the
root and the path point at the root's arc length (the walk is first placed on the path's start,
facing along it). Branch and bound searches the walks of the next ``horizon`` frames, commits
the first ``commit`` frames of the best, and searches again; the rest of that best walk is the
next search's first bound.
"""
from __future__ import annotations

import bisect
import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from installation.motion.blend import blend_window, ease
from installation.motion.bvh import Motion
from installation.motion.graph import MotionGraph
from installation.motion.rotations import axis_matrix, matrix_to_euler
from installation.motion.window_distance import apply_ground
from installation.texture.markov import sample_next


def compose(outer: tuple[float, float, float], inner: tuple[float, float, float]):
    """The ground transform ``outer(inner(p))`` as (theta, x0, z0)."""
    x, _, z = apply_ground(np.array([inner[1], 0.0, inner[2]]), *outer)
    return outer[0] + inner[0], float(x), float(z)


@dataclass
class Output:
    trans: list[np.ndarray] = field(default_factory=list)  # per frame (J, 3) local translations
    rot: list[np.ndarray] = field(default_factory=list)  # per frame (J, 3, 3)
    frames: list[tuple[int, int]] = field(default_factory=list)  # (take, frame) shown
    transitions: list[tuple[int, tuple[int, int], tuple[int, int]]] = field(default_factory=list)

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` frames (and the transitions that start among them)."""
        del self.trans[n:], self.rot[n:], self.frames[n:]
        self.transitions = [t for t in self.transitions if t[0] < n]

    def frames_within(self, length: float) -> int:
        """How many frames it takes the root to travel ``length`` along the ground (all of
        them where it travels less): the frame that reaches it is the last one counted."""
        roots = np.array([t[0][[0, 2]] for t in self.trans])
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(roots, axis=0), axis=1))])
        return int(min(np.searchsorted(arc, length) + 1, len(roots)))


class Walker:
    def __init__(self, graph: MotionGraph, start: int):
        """``start``: a node of the kept component (else its first node after ``start``)."""
        self.g, self.takes = graph, graph.takes
        kept = np.flatnonzero(graph.keep)
        start = int(kept[min(np.searchsorted(kept, start), len(kept) - 1)])
        self.out_edges = graph.out_edges()
        self.node = start
        self.place = (0.0, 0.0, 0.0)
        self.out = Output()
        self.root_xz = [t[:, 0][:, [0, 2]] for t in self.takes.trans]
        self.blend_roots = [blend_window(self.takes, t, graph.window)[0][:, 0][:, [0, 2]]
                            for t in graph.transitions]
        self._options = [([-1] if graph.natural(v) else []) + self.out_edges[v]
                         for v in range(self.takes.nodes)]
        self.node_xz = np.concatenate(self.root_xz).tolist()  # per global node, for the search
        # per transition, the ground points of the root it shows in the left take's
        # coordinates (the blend, then its target frame) and its transform, in plain floats
        self.move_xz = []
        for t, b in zip(graph.transitions, self.blend_roots):
            end = apply_ground(np.array([*self.node_xz[t.dst][:1], 0.0, self.node_xz[t.dst][1]]),
                               t.theta, t.x0, t.z0)[[0, 2]]
            self.move_xz.append((np.vstack([b, end]).tolist(), (t.theta, t.x0, t.z0)))
        self._emit_plain()
        self.s = 0.0  # the root's arc length on the ground
        self.last = self.root_world(self.node)

    def _take_travel(self, node: int) -> np.ndarray | None:
        """The root's ground travel over the next second of its own take from ``node``, in the
        take's coordinates; None where it barely moves."""
        take, frame = self.takes.locate(node)
        xz = self.root_xz[take]
        ahead = xz[min(frame + max(1, int(round(self.takes.motions[take].fps))), len(xz) - 1)]
        travel = ahead - xz[frame]
        return travel if np.hypot(*travel) > 1e-6 * (1.0 + np.abs(xz).max()) else None

    def heading(self) -> float:
        """Where the character is headed now, as a ground angle: 0 along +z, positive towards
        +x (anticlockwise seen from above, +y up); the take's travel over the next second."""
        travel = self._take_travel(self.node)
        local = float(np.arctan2(*travel)) if travel is not None else 0.0
        return local + self.place[0]

    def face(self, point, direction) -> None:
        """Before anything but the first frame is out: place the take so the root stands on
        ``point`` and travels (over the next second of its take) along ``direction``."""
        assert len(self.out.frames) == 1, "face() places the walk before it starts"
        take, frame = self.takes.locate(self.node)
        xz = self.root_xz[take]
        travel = self._take_travel(self.node)
        theta = 0.0
        if travel is not None and np.hypot(*direction) > 0:
            theta = float(np.arctan2(direction[0], direction[1]) - np.arctan2(*travel))
        here = apply_ground(np.array([xz[frame][0], 0.0, xz[frame][1]]), theta, 0.0, 0.0)
        self.place = (theta, float(point[0] - here[0]), float(point[1] - here[2]))
        self.out = Output()
        self._emit_plain()
        self.s, self.last = 0.0, self.root_world(self.node)

    def options(self, node: int) -> list[int]:
        """The moves from ``node`` (a shared list: do not change it)."""
        return self._options[node]

    def root_world(self, node: int, place=None) -> np.ndarray:
        take, frame = self.takes.locate(node)
        x, z = self.root_xz[take][frame]
        p = apply_ground(np.array([x, 0.0, z]), *(place or self.place))
        return p[[0, 2]]

    def roots_of(self, node: int, place, move: int):
        """What ``move`` from ``node`` under ``place`` shows of the root, as the search sees it
        (plain floats): the ground points of its frames, the node and placement after it."""
        c, si = math.cos(place[0]), math.sin(place[0])
        if move < 0:
            points, nxt, after = (self.node_xz[node + 1],), node + 1, place
        else:
            points, (theta, tx, tz) = self.move_xz[move]
            nxt = self.g.transitions[move].dst
            after = (place[0] + theta, c * tx + si * tz + place[1],
                     -si * tx + c * tz + place[2])
        return [(c * x + si * z + place[1], -si * x + c * z + place[2]) for x, z in points], \
            nxt, after

    def play(self, move: int) -> int:
        """Emit the frames of one move; returns how many."""
        if move < 0:
            self.node += 1
            self._emit_plain()
            n = 1
        else:
            t = self.g.transitions[move]
            trans, rot, _ = blend_window(self.takes, t, self.g.window)
            a, i0 = self.takes.locate(t.src)
            b, j_end = self.takes.locate(t.dst)
            j = j_end - self.g.window
            self.out.transitions.append((len(self.out.frames), (a, i0 + 1), (b, j)))
            for f, w in enumerate(ease(self.g.window)):
                self._emit(trans[f], rot[f], (a, i0 + 1 + f) if w < 0.5 else (b, j + f))
            self.place = compose(self.place, (t.theta, t.x0, t.z0))
            self.node = t.dst
            self._emit_plain()
            n = self.g.window + 1
        for p in self.out_roots(n):
            self.s += float(np.linalg.norm(p - self.last))
            self.last = p
        return n

    def out_roots(self, n: int) -> list[np.ndarray]:
        return [self.out.trans[-n + f][0][[0, 2]] for f in range(n)]

    def _emit_plain(self) -> None:
        take, frame = self.takes.locate(self.node)
        self._emit(self.takes.trans[take][frame], self.takes.rot[take][frame], (take, frame))

    def _emit(self, trans: np.ndarray, rot: np.ndarray, shown: tuple[int, int]) -> None:
        theta, x0, z0 = self.place
        trans = trans.copy()
        rot = rot.copy()
        trans[0] = apply_ground(trans[0], theta, x0, z0)
        rot[0] = axis_matrix("Y", np.float64(theta)) @ rot[0]
        self.out.trans.append(trans)
        self.out.rot.append(rot)
        self.out.frames.append(shown)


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


def random_walk(walker: Walker, frames: int, rng: np.random.Generator) -> None:
    """Each branch drawn uniformly among the natural successor and the transitions."""
    while len(walker.out.frames) < frames:
        options = walker.options(walker.node)
        walker.play(sample_next(np.array(options), np.ones(len(options)), rng))
    del walker.out.frames[frames:], walker.out.trans[frames:], walker.out.rot[frames:]


def output_motion(walker: Walker) -> Motion:
    """The output as a BVH motion: the source skeleton, channel layout and frame time."""
    sk = walker.takes.skeleton
    trans, rot = np.array(walker.out.trans), np.array(walker.out.rot)
    cols = []
    for k, j in enumerate(sk.joints):
        order = iter(matrix_to_euler(rot[:, k], j.rotation_order).T) if j.channels else None
        for c in j.channels:
            if c.endswith("position"):
                axis = "XYZ".index(c[0])
                cols.append(trans[:, k, axis] - j.offset[axis])
            else:
                cols.append(next(order))
    first = walker.takes.motions[0]
    return Motion(sk, first.frame_time, np.column_stack(cols), "synthesized")
