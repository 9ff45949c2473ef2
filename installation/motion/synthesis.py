"""Walking the motion graph: random walks, path fitting by branch and bound, steering.

A :class:`Walker` holds where the output is (a node, the ground transform that places the
current take in the world, the root's arc length) and plays moves: ``-1`` is the natural
successor, ``n >= 0`` transition n of the graph (its k blended frames, then its target
frame). Every way of choosing moves (a random draw, a path search, a stick) goes through
:meth:`Walker.play`, so the output motion, its SEQ.json and the search's prediction of the
root agree frame for frame.

Path fitting minimises the sum over output frames of the squared ground distance between the
root and the path point at the root's arc length. Branch and bound searches the walks of the
next ``horizon`` frames (a partial walk is dropped as soon as its error reaches the best
complete one), commits the first ``commit`` frames of the best, and searches again.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from installation.motion.blend import blend_window, ease
from installation.motion.window_distance import apply_ground
from installation.motion.graph import MotionGraph
from installation.motion.bvh import Motion
from installation.motion.rotations import axis_matrix, matrix_to_euler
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
        self._emit_plain()
        self.s = 0.0  # the root's arc length on the ground
        self.last = self.root_world(self.node)

    def options(self, node: int) -> list[int]:
        return ([-1] if self.g.natural(node) else []) + self.out_edges[node]

    def root_world(self, node: int, place=None) -> np.ndarray:
        take, frame = self.takes.locate(node)
        x, z = self.root_xz[take][frame]
        p = apply_ground(np.array([x, 0.0, z]), *(place or self.place))
        return p[[0, 2]]

    def roots_of(self, node: int, place, move: int):
        """What ``move`` from ``node`` under ``place`` shows of the root: the ground points of
        its frames, the node and placement after it."""
        if move < 0:
            return self.root_world(node + 1, place)[None], node + 1, place
        t = self.g.transitions[move]
        b = self.blend_roots[move]
        blend = apply_ground(np.column_stack([b[:, 0], np.zeros(len(b)), b[:, 1]]), *place)
        after = compose(place, (t.theta, t.x0, t.z0))
        return np.vstack([blend[:, [0, 2]], self.root_world(t.dst, after)[None]]), t.dst, after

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

    def at(self, s: np.ndarray) -> np.ndarray:
        s = np.clip(s, 0.0, self.length)
        return np.column_stack([np.interp(s, self.cum, self.points[:, 0]),
                                np.interp(s, self.cum, self.points[:, 1])])


def search(walker: Walker, path: Path, s0: float, horizon: int, budget: int = 4000
           ) -> list[int]:
    """The moves of the walk of about ``horizon`` frames whose root follows ``path`` (from arc
    length ``s0``) best, by depth-first branch and bound; at most ``budget`` partial walks are
    expanded (the best found by then is used)."""
    best = [np.inf, []]
    expanded = [0]

    def visit(node, place, last, s, used, cost, moves):
        if used >= horizon or not walker.options(node):
            if cost < best[0]:
                best[0], best[1] = cost, list(moves)
            return
        children = []
        for move in walker.options(node):
            roots, nxt, after = walker.roots_of(node, place, move)
            steps = np.linalg.norm(np.diff(np.vstack([last, roots]), axis=0), axis=1)
            arc = s + np.cumsum(steps)
            err = float(((roots - path.at(arc)) ** 2).sum())
            children.append((err, move, nxt, after, roots[-1], arc[-1], len(roots)))
        for err, move, nxt, after, end, arc, n in sorted(children, key=lambda c: c[0]):
            if cost + err >= best[0] or expanded[0] >= budget:
                continue
            expanded[0] += 1
            moves.append(move)
            visit(nxt, after, end, arc, used + n, cost + err, moves)
            moves.pop()

    visit(walker.node, walker.place, walker.last, s0, 0, 0.0, [])
    return best[1]


def fit_path(walker: Walker, path: Path, frames: int, horizon: int, commit: int,
             timings: list | None = None) -> None:
    """Follow ``path`` until its end is reached (by arc length) or ``frames`` are out."""
    while len(walker.out.frames) < frames and walker.s < path.length:
        t0 = time.perf_counter()
        moves = search(walker, path, walker.s, horizon) or walker.options(walker.node)[:1]
        if timings is not None:
            timings.append(time.perf_counter() - t0)
        done = 0
        for move in moves:
            done += walker.play(move)
            if done >= commit or len(walker.out.frames) >= frames:
                break
    del walker.out.frames[frames:], walker.out.trans[frames:], walker.out.rot[frames:]


def steer_walk(walker: Walker, frames: int, heading: Callable[[int], tuple | None],
               horizon: int, commit: int, rng: np.random.Generator) -> None:
    """Live steering: before each commit the stick (``heading(output frame)``, a ground
    direction or None) becomes a straight path ahead of the root, fitted as above; with the
    stick at rest the walk is random."""
    reach = 2.0 * horizon * walker.takes.mean_speed()
    while len(walker.out.frames) < frames:
        d = heading(len(walker.out.frames))
        if d is None:
            options = walker.options(walker.node)
            walker.play(sample_next(np.array(options), np.ones(len(options)), rng))
            continue
        path = Path([walker.last, walker.last + reach * np.asarray(d, np.float64)])
        done = 0
        for move in search(walker, path, 0.0, horizon) or walker.options(walker.node)[:1]:
            done += walker.play(move)
            if done >= commit:
                break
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
