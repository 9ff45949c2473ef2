"""Binary min cuts and alpha-expansion on a 4-connected grid, through scipy's max flow.

The well-kept graph-cut libraries are out for licence reasons (PyMaxflow is GPL, gco is for
research only); ``scipy.sparse.csgraph.maximum_flow`` is BSD and fast enough for the coarse
grids the loop labels are solved on (a few thousand nodes a move). Each expansion move is the
Kolmogorov-Zabih construction; a pair term that is not submodular (squared colour differences
break the triangle inequality) is truncated to the nearest submodular one (Rother et al. 2005),
and a move is kept only if it lowers the true energy, so the energy never rises."""
from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, maximum_flow

SCALE = 1 << 20  # integer capacity of the largest term: max flow needs integers


def grid_edges(shape: tuple[int, int]) -> np.ndarray:
    """(E, 2) flat indices of each 4-neighbour pair of a (rows, cols) grid, each pair once."""
    idx = np.arange(shape[0] * shape[1]).reshape(shape)
    right = np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1)
    down = np.stack([idx[:-1].ravel(), idx[1:].ravel()], 1)
    return np.concatenate([right, down])


def binary_cut(unary0: np.ndarray, unary1: np.ndarray, edges: np.ndarray,
               pair: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """The 0/1 labelling minimising sum U_i(x_i) + sum V_ij(x_i, x_j), ``pair`` = (V00, V01,
    V10, V11) per edge. V01 + V10 < V00 + V11 is truncated (V11 lowered) to stay submodular."""
    n = unary0.size
    v00, v01, v10, v11 = (np.asarray(v, np.float64) for v in pair)
    v11 = np.minimum(v11, v01 + v10 - v00)
    i, j = edges[:, 0], edges[:, 1]
    # E = V00 + (V10 - V00) x_i + (V11 - V10) x_j + (V01 + V10 - V00 - V11) (1 - x_i) x_j
    cost1 = (unary1 - unary0).astype(np.float64)
    np.add.at(cost1, i, v10 - v00)
    np.add.at(cost1, j, v11 - v10)
    between = v01 + v10 - v00 - v11
    top = max(np.abs(cost1).max(initial=0.0), between.max(initial=0.0), 1e-12)
    scale = SCALE / top
    src, sink = n, n + 1
    # x = 1 is the sink side: the source's edge to i is cut when x_i = 1, i's to the sink when 0
    rows = np.concatenate([np.full(n, src), np.arange(n), i])
    cols = np.concatenate([np.arange(n), np.full(n, sink), j])
    caps = np.concatenate([np.maximum(cost1, 0), np.maximum(-cost1, 0), between]) * scale
    caps = np.rint(caps).astype(np.int64)
    keep = caps > 0
    graph = coo_matrix((caps[keep].astype(np.int32), (rows[keep], cols[keep])),
                       shape=(n + 2, n + 2)).tocsr()
    graph.sum_duplicates()
    if graph.nnz == 0:
        return np.zeros(n, bool)
    flow = maximum_flow(graph, src, sink, method="dinic").flow
    residual = (graph - flow).tocsr()  # the reverse edges' residual is the flow sent forward
    residual.data[residual.data < 0] = 0
    residual.eliminate_zeros()
    reached = breadth_first_order(residual, src, directed=True, return_predecessors=False)
    x = np.ones(n + 2, bool)
    x[reached] = False
    return x[:n]


PairCost = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def alpha_expansion(unary: np.ndarray, edges: np.ndarray, pair_cost: PairCost,
                    labels: np.ndarray, sweeps: int = 4) -> tuple[np.ndarray, float]:
    """Boykov-Veksler-Zabih expansion moves from ``labels`` until a sweep over every label
    changes nothing (or ``sweeps`` run). ``unary`` is (L, n); ``pair_cost(a, b, e)`` the cost
    of labels a and b on edges e (arrays of the same length). Returns (labels, energy)."""
    labels = labels.copy()
    n_labels, n = unary.shape
    nodes = np.arange(n)
    edge_ids = np.arange(len(edges))
    i, j = edges[:, 0], edges[:, 1]

    def energy(lab: np.ndarray) -> float:
        return float(unary[lab, nodes].sum() + pair_cost(lab[i], lab[j], edge_ids).sum())

    best = energy(labels)
    for _ in range(sweeps):
        improved = False
        for alpha in range(n_labels):
            a = np.full(len(edges), alpha)
            fi, fj = labels[i], labels[j]
            pair = (pair_cost(fi, fj, edge_ids), pair_cost(fi, a, edge_ids),
                    pair_cost(a, fj, edge_ids), pair_cost(a, a, edge_ids))
            switch = binary_cut(unary[labels, nodes], unary[alpha], edges, pair)
            if not switch.any():
                continue
            trial = np.where(switch, alpha, labels)
            e = energy(trial)
            if e < best - 1e-12 * max(1.0, abs(best)):
                labels, best, improved = trial, e, True
        if not improved:
            break
    return labels, best
