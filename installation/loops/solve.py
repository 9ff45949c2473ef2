"""Choose every pixel's (period, start): alpha-expansion on the coarse grid, nearest-neighbour
refinement to full resolution, and the nested cuts of progressive dynamism.

Progressive dynamism (Liao 2013, section 5): one ordering makes pixels loop as the slider
rises. Here the static cost is lowered level by level (``LEVELS``, each a third of a decade
below the last); at each level one binary cut lets a pixel keep its full-dynamism loop or go
still at its own start, and only pixels looping at the level above may loop, so the sets nest.
``--dynamism d`` plays the level whose moving area is nearest d times the full loop's."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from installation.errors import UserError
from installation.loops.energy import Energy, Labels, build_energy, make_labels
from installation.loops.graphcut import alpha_expansion, binary_cut
from installation.loops.periods import (
    MOVING,
    candidate_periods,
    coarse_clip,
    loop_length,
    motion,
    moving_cells,
)

LEVELS = 12


@dataclass
class LoopPlan:
    """The solved labels: ``cells`` (h, w) label per coarse cell, ``factor`` pixels a cell."""
    labels: Labels
    cells: np.ndarray
    factor: int
    energy: float
    candidates: list[int]

    def full(self, shape: tuple[int, int]) -> np.ndarray:
        """(rows, cols) label per pixel: each pixel takes its cell's (edge pixels past the last
        whole cell take the last)."""
        h, w = self.cells.shape
        r = np.minimum(np.arange(shape[0]) // self.factor, h - 1)
        c = np.minimum(np.arange(shape[1]) // self.factor, w - 1)
        return self.cells[r[:, None], c[None]]

    def moving_share(self) -> float:
        return float((self.labels.period[self.cells] > 1).mean())


def solve_loop(frames: np.ndarray, period: int | None = None,
               dynamism: float = 1.0) -> LoopPlan:
    """The loop of ``frames`` (N, H, W, 3) uint8. ``period`` forces every looping pixel's
    period (the output loop is then that long); default: the clip's dominant periods."""
    n = frames.shape[0]
    video, factor = coarse_clip(frames)
    if not moving_cells(video).any():
        raise NothingMoves(frames, float(motion(video).max()))
    if period is not None:
        candidates = [period]
    else:
        candidates = candidate_periods(video)
        if not candidates:
            raise UserError(f"the clip's motion repeats at no period of {n} frames or fewer; "
                            "give --period FRAMES")
    labels = make_labels(candidates, n, loop_length(candidates))
    energy = build_energy(video, labels)
    start = np.argmin(energy.unary, axis=0)
    cells, total = alpha_expansion(energy.unary, energy.edges, energy.pair_cost, start)
    used = sorted({int(p) for p in labels.period[cells] if p > 1})
    if used and loop_length(used) != labels.length:  # re-fit the output to the periods used
        labels = Labels(labels.period, labels.start, loop_length(used))
        energy = build_energy(video, labels)
        cells, total = alpha_expansion(energy.unary, energy.edges, energy.pair_cost, cells)
    cells = cells.reshape(video.shape[1:3])
    plan = LoopPlan(labels, cells, factor, total, candidates)
    if dynamism < 1.0:
        plan.cells = dynamism_levels(energy, labels, plan.cells, dynamism)
    return plan


def dynamism_levels(energy: Energy, labels: Labels, cells: np.ndarray,
                    dynamism: float) -> np.ndarray:
    """The nested level whose moving share is nearest ``dynamism`` times the full loop's."""
    flat = cells.ravel()
    still = labels.still(flat)
    full = labels.period[flat] > 1
    goal = dynamism * full.mean()
    best, best_gap = np.where(full, flat, still), abs(full.mean() - goal)
    allowed = full
    nodes, e = np.arange(flat.size), np.arange(len(energy.edges))
    i, j = energy.edges[:, 0], energy.edges[:, 1]
    for level in range(1, LEVELS + 1):
        # x = 1 keeps the full label (only where it looped a level above), x = 0 goes still
        scale = 10.0 ** (-level / 3)
        u0 = scale * energy.static
        u1 = np.where(allowed, energy.temporal[flat, nodes], 10 * energy.static.max() + 1.0)
        pair = (energy.pair_cost(still[i], still[j], e), energy.pair_cost(still[i], flat[j], e),
                energy.pair_cost(flat[i], still[j], e), energy.pair_cost(flat[i], flat[j], e))
        loops = binary_cut(u0, u1, energy.edges, pair) & allowed
        allowed = loops
        gap = abs(loops.mean() - goal)
        if gap < best_gap:
            best, best_gap = np.where(loops, flat, still), gap
        if not loops.any():
            break
    if goal < best_gap:  # the slider's low end: the still photo
        best = still
    return best.reshape(cells.shape)


class NothingMoves(UserError):
    """A clip with no motion: there is no loop to make, its still frame is what it offers."""

    def __init__(self, frames: np.ndarray, most: float):
        self.still = np.median(frames, axis=0).astype(np.uint8)
        super().__init__(f"nothing in the clip moves (its cells' frame steps are "
                         f"{most * 255:.1f} grey levels at most, under {MOVING * 255:.0f}): "
                         "there is no loop to make, only its still frame")
