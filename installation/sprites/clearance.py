"""How much room each frame of a repertoire needs from each canvas wall, given the ways the
sprite can play on from it: what a wandering sprite plans its turns from the walls by.

A wandering sprite jumps only where the jump turns it no faster than the subject turns, and
no sooner than ``DWELL`` frames after its last jump, so where it can go next is not any
heading: it is what its frames and their candidates make of it. A creature swimming straight
runs joined by turns heads only a few ways, may turn only one way at a given heading, and its
clip may never turn it back down once it heads up (the turns at the top were cut by the
picture's edge); a big one turning swings its picture far to the side. A look-ahead that
assumes the sprite can turn either way at its turn rate sends it to a wall it has no turn
away from, where it hops along it. Here the question is asked of the repertoire itself, one
wall at a time: shown with its centroid ``room`` pixels from a wall, is there a way of
playing on from frame k (its successor, or a jump within the turn limit once the dwell is
over) that keeps every picture off that wall for ``horizon`` frames? The least such room is

    need[k, s] = max(reach_k, step_k + min over the ways on (j, s') of need[j, s'])

where s counts the frames since the last jump (the successor's s + 1, a jump's 0, only from
s = ``dwell``), reach_k is how far frame k's picture lies out towards the wall from its
centroid and step_k how far frame k moves towards it; solved forwards from ``need = reach``,
one horizon a sweep. A frame with no way on (a dead end) needs infinite room. The walls are
taken one at a time, so the room asked is what each needs alone: a frame short of it will
meet a wall (or jump further than the limit) within the horizon whatever it does.
"""
from __future__ import annotations

import numpy as np

DWELL = 8  # frames a wandering sprite plays on after a jump before it may jump again
NEAR = 60  # frames: a sprite whose own way on meets a wall this soon jumps to one that does
# not (at 30 a large slow creature came too close to a wall to turn from it)
FAR = 240  # frames: where nothing within the limit keeps it off the walls that long, the
# sprite lands on a frame that does (at 120 the creature snapped twice as often)
OUTWARD = np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 0.0], [0.0, 1.0]])  # left, top, right,
# bottom: each wall's normal, pointing out


def wall_needs(dst: np.ndarray, ways: np.ndarray, velocity: np.ndarray, extents: np.ndarray,
               present: np.ndarray, horizons: tuple[int, ...], dwell: int = DWELL
               ) -> list[np.ndarray]:
    """For each of ``horizons`` (frames), R x (dwell + 1) x 4: ``need[k, s]`` (above) per
    wall (left, top, right, bottom), in pixels from the centroid. ``dst`` are the candidate
    lists (the successor first), ``ways`` (same shape) the ones the sprite may take,
    ``extents`` each frame's (left, top, right, bottom) around its centroid."""
    reach = np.stack([-extents[:, 0], -extents[:, 1], extents[:, 2], extents[:, 3]], axis=1)
    reach = np.where(present[:, None], reach, np.inf).astype(np.float32)[:, None, :]
    step = (velocity @ OUTWARD.T).astype(np.float32)[:, None, :]
    src, k = np.nonzero(ways[:, 1:])  # the jumps, grouped by the frame they leave
    to = dst[src, k + 1]
    leaves, first = np.unique(src, return_index=True)
    succ = np.flatnonzero(ways[:, 0])
    ahead = dst[succ, 0]
    need = np.repeat(reach, dwell + 1, axis=1)
    best = np.empty_like(need)
    out = []
    for h in range(1, max(horizons) + 1):
        best.fill(np.inf)
        after = need[ahead]
        best[succ, :dwell] = after[:, 1:]  # the successor, a frame further from the jump
        best[succ, dwell] = after[:, dwell]
        if len(to):
            jump = np.minimum.reduceat(need[to, 0], first, axis=0)
            best[leaves, dwell] = np.minimum(best[leaves, dwell], jump)
        np.add(step, best, out=best)
        np.maximum(reach, best, out=need)
        if h in horizons:
            out.append(need.copy())
    return out


def shortfall(need: np.ndarray, frames: np.ndarray, after, pos: np.ndarray,
              size: tuple[int, int]) -> np.ndarray:
    """Pixels (summed over the walls) by which ``frames``, shown at ``pos`` on a canvas of
    ``size`` ``after`` frames after a jump (one count, or one per frame), lack the room
    ``need`` asks; 0 where they have it."""
    here = np.array([pos[0], pos[1], size[0] - pos[0], size[1] - pos[1]])
    n = need[frames, np.minimum(after, need.shape[1] - 1)]
    return np.maximum(n - here, 0.0).sum(axis=1)
