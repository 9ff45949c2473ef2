"""Video loops: primitive loops, compound loops by dynamic programming, and their schedule.

A primitive loop is one backward jump i -> j (j <= i): play j..i, jump back to j. Its length is
i - j + 1 frames and its cost C[i -> j]. Primitive loops whose frame ranges overlap can be joined
into a compound loop that plays as one continuous sequence; the dynamic programme finds, for every
length up to L, the cheapest compound loop (Schödl et al. 2000, section 4).
"""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from installation.errors import UserError


@dataclass(frozen=True)
class PrimitiveLoop:
    src: int  # i, the frame the jump leaves
    dst: int  # j <= i, the frame it lands on
    cost: float

    @property
    def length(self) -> int:
        return self.src - self.dst + 1


@dataclass(frozen=True)
class CompoundLoop:
    transitions: tuple[PrimitiveLoop, ...]  # a multiset: one primitive may appear several times
    cost: float

    @property
    def length(self) -> int:
        return sum(t.length for t in self.transitions)


def primitive_loops(cost: np.ndarray, limit: int, min_length: int = 1) -> list[PrimitiveLoop]:
    """The ``limit`` cheapest finite backward transitions of at least ``min_length`` frames."""
    n = cost.shape[0]
    rows, cols = np.indices((n, n), sparse=True)
    back = np.where(rows - cols + 1 >= min_length, cost, np.inf).ravel()
    limit = min(limit, back.size)
    top = np.argpartition(back, limit - 1)[:limit] if limit < back.size else np.arange(back.size)
    top = top[np.isfinite(back[top])]
    top = top[np.lexsort((top, back[top]))]
    return [PrimitiveLoop(int(k // n), int(k % n), float(back[k])) for k in top]


def compound_loops(prims: list[PrimitiveLoop], max_length: int) -> dict[int, CompoundLoop]:
    """The cheapest compound loop of every length 1..max_length that can be built.

    Table T[l][k]: the cheapest loop of length l that uses primitive k, with its frame range. It
    grows by adding a primitive whose range overlaps the loop's range, so the result always plays
    as one connected sequence.
    """
    table: list[dict[int, tuple[float, tuple[int, ...], int, int]]] = [
        {} for _ in range(max_length + 1)]
    for k, p in enumerate(prims):
        if p.length <= max_length:
            cur = table[p.length].get(k)
            if cur is None or p.cost < cur[0]:
                table[p.length][k] = (p.cost, (k,), p.dst, p.src)
    # plain lists: this loop runs length x entries x primitives times, in Python
    spec = [(k2, p.length, p.dst, p.src, p.cost) for k2, p in enumerate(prims)]
    for length in range(1, max_length + 1):
        for k, (cost, members, lo, hi) in list(table[length].items()):
            for k2, plen, pdst, psrc, pcost in spec:
                new_len = length + plen
                if new_len > max_length or pdst > hi or psrc < lo:
                    continue  # too long, or the ranges do not overlap
                total = cost + pcost
                row = table[new_len]
                a, b = row.get(k), row.get(k2)
                if (a is not None and a[0] <= total) and (b is not None and b[0] <= total):
                    continue
                cand = (total, tuple(sorted(members + (k2,))), min(lo, pdst), max(hi, psrc))
                if a is None or total < a[0]:
                    row[k] = cand
                if b is None or total < b[0]:
                    row[k2] = cand
    best: dict[int, CompoundLoop] = {}
    for length in range(1, max_length + 1):
        if table[length]:
            cost, members, _, _ = min(table[length].values(), key=lambda e: e[0])
            best[length] = CompoundLoop(tuple(prims[k] for k in members), cost)
    return best


def schedule(loop: CompoundLoop) -> list[int]:
    """One period of the frames that plays ``loop`` as a continuous sequence.

    Every backward jump i -> j is taken once; between jumps the clip plays forward. A closed walk
    that takes each jump once must walk the step k -> k+1 exactly as many times as there are
    jumps spanning it (j <= k < i), so the schedule is an Euler circuit of that multigraph,
    found with Hierholzer's algorithm. Overlapping ranges make the multigraph connected.
    """
    edges: dict[int, list[int]] = defaultdict(list)
    span = defaultdict(int)
    for t in loop.transitions:
        edges[t.src].append(t.dst)
        for k in range(t.dst, t.src):
            span[k] += 1
    for k, count in span.items():
        edges[k].extend([k + 1] * count)
    for k in edges:
        edges[k].sort()  # take jumps (smaller targets) before walking on: deterministic order
    start = max(t.src for t in loop.transitions)
    stack, circuit = [start], []
    while stack:
        v = stack[-1]
        if edges[v]:
            stack.append(edges[v].pop(0))
        else:
            circuit.append(stack.pop())
    circuit.reverse()
    frames = circuit[:-1]  # the circuit returns to its start; one period leaves that out
    if len(frames) != loop.length:
        raise ValueError("compound loop ranges do not overlap; it cannot be scheduled")
    # Start the period on the frame after the first jump, so it reads j, j+1, ... naturally.
    return frames[1:] + frames[:1]


def best_loop(loops: dict[int, CompoundLoop], min_length: int, max_length: int) -> CompoundLoop:
    """The cheapest loop with a length in [min_length, max_length]."""
    fitting = [lp for length, lp in loops.items() if min_length <= length <= max_length]
    if not fitting:
        raise UserError(f"no loop of {min_length} to {max_length} frames exists in this clip; "
                        f"widen --loop-range")
    return min(fitting, key=lambda lp: (lp.cost, lp.length))
