"""Players: walk a transition graph (random play) or a loop schedule, frame by frame.

A player yields source frame indices; a :class:`Crossfader` turns that stream into what the
renderer draws: two frames and a blend weight. Players are deterministic for a given seed, and
the graph can be swapped between frames (a new snapshot, another control table) atomically: the
swap is a single reference assignment read once per step.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np

from installation.texture.probabilities import TransitionGraph


@dataclass(frozen=True, slots=True)
class Step:
    """One output frame: show ``a`` blended towards ``b`` by ``weight`` (0 = all a)."""

    a: int
    b: int
    weight: float

    @property
    def shown(self) -> int:
        """The frame with the larger weight (what a sequence file records)."""
        return self.b if self.weight > 0.5 else self.a


class RandomPlayer:
    """A seeded Markov chain over a pruned transition graph.

    A frame with an empty row (the dead end) jumps to its recovery frame: the picture never
    freezes, and since the future cost makes the dead end expensive, this is rare.
    """

    def __init__(self, graph: TransitionGraph, seed: int = 0, start: int = 0,
                 min_cost: np.ndarray | None = None):
        self.graph = graph
        self.rng = np.random.default_rng(seed)
        self.frame = start
        self._fallback = int(np.argmin(min_cost)) if min_cost is not None else 0

    def step(self) -> tuple[int, bool]:
        """Advance one frame; returns (new frame, whether it was a jump)."""
        g = self.graph
        i = min(self.frame, g.n - 1)
        dst, prob = g.row(i)
        if dst.size:
            nxt = int(dst[np.searchsorted(np.cumsum(prob), self.rng.random() * prob.sum())
                          .clip(0, dst.size - 1)])
        elif g.recovery[i] >= 0:
            nxt = int(g.recovery[i])
        else:
            nxt = self._fallback
        self.frame = nxt
        return nxt, nxt != i + 1


class LoopPlayer:
    """Plays one period of a scheduled video loop forever."""

    def __init__(self, frames: list[int]):
        if not frames:
            raise ValueError("an empty loop cannot be played")
        self.frames = frames
        self.pos = 0

    @property
    def frame(self) -> int:
        return self.frames[self.pos]

    def step(self) -> tuple[int, bool]:
        prev = self.frame
        self.pos = (self.pos + 1) % len(self.frames)
        return self.frame, self.frame != prev + 1


class Crossfader:
    """Blends K frames after each jump: the old sequence continues (i+1, i+2, ...) while the new
    one (j, j+1, ...) fades in, so the jump shows as a short dissolve instead of a cut.
    K = 0 gives plain cuts. A second jump during a fade starts a new fade from what was shown.
    """

    def __init__(self, frames: int, n: int):
        self.k = frames
        self.n = n
        self.old = -1  # next frame of the old sequence, -1 when no fade runs
        self.left = 0

    def feed(self, frame: int, jumped: bool, previous: int) -> Step:
        if jumped and self.k > 0 and previous + 1 < self.n:
            self.old, self.left = previous + 1, self.k
        if self.left > 0 and self.old < self.n:
            weight = (self.k - self.left + 1) / (self.k + 1)
            step = Step(a=self.old, b=frame, weight=weight)
            self.old += 1
            self.left -= 1
            return step
        self.left = 0
        return Step(a=frame, b=frame, weight=0.0)


@dataclass
class Sequence:
    """A synthesized sequence: what each output frame draws, and where it jumped."""

    steps: list[Step]
    jumps: list[tuple[int, int, int]]  # (output t, from, to)

    @property
    def frames(self) -> list[int]:
        return [s.shown for s in self.steps]


def iterate_steps(player, crossfade: int, n: int) -> Iterator[tuple[Step, tuple[int, int] | None]]:
    """Endless (step, jump) pairs from ``player``, starting with its current frame; ``jump`` is
    (from, to) on the output frame where a jump lands, else None.
    """
    fader = Crossfader(crossfade, n)
    prev = player.frame
    yield Step(prev, prev, 0.0), None
    while True:
        frame, jumped = player.step()
        yield fader.feed(frame, jumped, prev), ((prev, frame) if jumped else None)
        prev = frame


def synthesize(player, count: int, crossfade: int, n: int) -> Sequence:
    """The first ``count`` output frames of ``player``."""
    steps, jumps = [], []
    for t, (step, jump) in zip(range(count), iterate_steps(player, crossfade, n)):
        steps.append(step)
        if jump:
            jumps.append((t, *jump))
    return Sequence(steps=steps, jumps=jumps)
