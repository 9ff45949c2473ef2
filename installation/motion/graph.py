"""The motion graph: every frame of every take a node, natural successors and blended
transitions the edges, pruned to its largest strongly connected component.

A transition ``(a, i) -> (b, j)`` replaces frames ``a[i .. i+k-1]`` by a k-frame blend into
``b[j .. j+k-1]`` and then plays ``b`` on from ``j + k``: the edge runs from node ``(a, i-1)``
(the last frame played as it is) to node ``(b, j+k)``. Candidates are the local minima of the
window distance under a threshold; each is then blended for real and kept only if no joint
steps further than 1.5 times that joint's largest ordinary step (99.9th percentile): a
transition that would pop, or move the root abruptly, never enters the graph.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from installation.motion.blend import Takes, blend_window
from installation.motion.window_distance import align, distance_matrix

STEP_PERCENTILE = 99.9
STEP_LIMIT = 1.5


@dataclass(frozen=True)
class Transition:
    src: int  # global node: the last frame of the take left, played as it is
    dst: int  # global node: the first frame of the take joined, played as it is
    theta: float  # the ground transform that maps the joined take onto the left one
    x0: float
    z0: float
    cost: float  # aligned squared window distance


@dataclass
class MotionGraph:
    takes: Takes
    window: int
    transitions: list[Transition]
    keep: np.ndarray  # bool per node: in the largest strongly connected component
    candidates: int  # local minima under the threshold, before the pop check

    def out_edges(self) -> list[list[int]]:
        """Per node, the transitions (indices) leaving it, within the kept component."""
        out: list[list[int]] = [[] for _ in range(self.takes.nodes)]
        for n, t in enumerate(self.transitions):
            out[t.src].append(n)
        return out

    def natural(self, node: int) -> bool:
        """Whether the node's natural successor is a kept node of the same take."""
        return self.takes.has_successor(node) and bool(self.keep[node + 1])

    @property
    def kept_fraction(self) -> float:
        return float(self.keep.mean())


def local_minima(d: np.ndarray, threshold: float) -> np.ndarray:
    """(i, j) pairs where ``d`` is at most each of its 8 neighbours and under ``threshold``."""
    pad = np.pad(d, 1, constant_values=np.inf)
    ok = d <= threshold
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di or dj:
                ok &= d <= pad[1 + di:1 + di + d.shape[0], 1 + dj:1 + dj + d.shape[1]]
    return np.argwhere(ok)


def build_graph(takes: Takes, window: int, threshold_steps: float = 4.0) -> MotionGraph:
    """Transitions between (and within) all takes, checked for pops, pruned to the largest
    strongly connected component. ``threshold_steps``: the largest RMS point distance of a
    candidate window pair, in units of the takes' 99.9th-percentile joint step."""
    k = window
    limit = takes.step_limit(STEP_PERCENTILE) * STEP_LIMIT
    scale = float(np.mean(takes.step_limit(STEP_PERCENTILE)))
    threshold = (threshold_steps * scale) ** 2 * k * takes.joints
    transitions, candidates = [], 0
    for a in range(len(takes.motions)):
        for b in range(len(takes.motions)):
            d = distance_matrix(takes.positions[a], takes.positions[b], k)
            for i, j in local_minima(d, threshold):
                if i < 1 or j + k >= takes.frames(b) or (a == b and abs(int(i) - int(j)) < 2 * k):
                    continue
                candidates += 1
                cost, theta, x0, z0 = align(takes.positions[a][i:i + k],
                                            takes.positions[b][j:j + k])
                t = Transition(takes.node(a, i - 1), takes.node(b, j + k), theta, x0, z0, cost)
                if _smooth(takes, t, k, limit):
                    transitions.append(t)
    keep = largest_component(takes, transitions)
    kept = [t for t in transitions if keep[t.src] and keep[t.dst]]
    return MotionGraph(takes, k, kept, keep, candidates)


def _smooth(takes: Takes, t: Transition, k: int, limit: np.ndarray) -> bool:
    """Whether every joint's step, from the frame before the blend to the frame after it,
    stays within ``limit`` (per joint)."""
    pos = blend_window(takes, t, k, with_ends=True)[2]
    steps = np.linalg.norm(np.diff(pos, axis=0), axis=-1)
    return bool(np.all(steps <= limit))


def largest_component(takes: Takes, transitions: list[Transition]) -> np.ndarray:
    """The nodes of the largest strongly connected component (scipy's csgraph)."""
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components
    n = takes.nodes
    succ = np.array([v for v in range(n) if takes.has_successor(v)], np.int64)
    src = np.concatenate([succ, np.array([t.src for t in transitions], np.int64)])
    dst = np.concatenate([succ + 1, np.array([t.dst for t in transitions], np.int64)])
    graph = sparse.csr_matrix((np.ones(src.size), (src, dst)), shape=(n, n))
    ncomp, comp = connected_components(graph, connection="strong")
    sizes = np.bincount(comp, minlength=ncomp)
    return comp == int(np.argmax(sizes))
