"""Players: walk a transition graph (random play) or a loop schedule, frame by frame.

A player yields source frame indices; a :class:`Crossfader` turns that stream into what the
renderer draws: two frames and a blend weight. Players are deterministic for a given seed, and
the graph can be swapped between frames (a new snapshot, another control table) atomically: the
swap is a single reference assignment read once per step.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterator

import numpy as np

from installation.texture.markov import sample_next
from installation.texture.probabilities import TransitionGraph


@dataclass(frozen=True, slots=True)
class Step:
    """One output frame: show ``a`` blended towards ``b`` by ``weight`` (0 = all a).

    ``fade`` identifies the jump a blended step belongs to: the (a, b) of the first step of its
    fade (None outside fades). Every step of one fade carries the same pair, so a morph computes
    the optical flow of that pair once per jump and warps each later (a, b) along it. It is not
    part of the step's equality.
    """

    a: int
    b: int
    weight: float
    fade: tuple[int, int] | None = field(default=None, compare=False)

    @property
    def shown(self) -> int:
        """The frame with the larger weight (what a sequence file records)."""
        return self.b if self.weight > 0.5 else self.a


class RandomPlayer:
    """A seeded Markov chain over a pruned transition graph.

    A frame with an empty row (the dead end) jumps to its recovery frame: the picture never
    freezes, and since the future cost makes the dead end expensive, this is rare. After a jump,
    play runs on for the graph's ``dwell`` frames before it may jump again (the clip's last
    frame aside, which has nowhere to run on to). With ``beat`` set (a
    :class:`~installation.texture.beat_play.BeatGate`) it jumps on the music's beats only.
    """

    JUMP_BOOST = 8.0  # at jump_rate 1 the natural successor weighs 1/(1 + 8) of its probability

    def __init__(self, graph: TransitionGraph, seed: int = 0, start: int = 0,
                 min_cost: np.ndarray | None = None):
        self.graph = graph
        self.rng = np.random.default_rng(seed)
        self.frame = start
        self.jump_rate = 0.0  # 0..1, from the controller's trigger: how much more often to jump
        self._fallback = int(np.argmin(min_cost)) if min_cost is not None else 0
        self._held = 0  # frames left to run on after the last jump
        self.beat = None  # a BeatGate: jumps on the music's beats only

    def step(self) -> tuple[int, bool]:
        """Advance one frame; returns (new frame, whether it was a jump)."""
        g = self.graph
        i = min(self.frame, g.n - 1)
        if self._held > 0 and i < g.n - 1:
            self._held -= 1
            self.frame = i + 1
            return i + 1, False
        dst, prob = g.row(i)
        if self.beat is not None and dst.size:
            dst, prob = self.beat.restrict(g, i, dst, prob)
        if dst.size:
            if self.jump_rate > 0 and dst.size > 1:
                prob = np.where(dst == i + 1, prob / (1 + self.JUMP_BOOST * self.jump_rate), prob)
            nxt = sample_next(dst, prob, self.rng)
        elif g.recovery[i] >= 0:
            nxt = int(g.recovery[i])
        else:
            nxt = self._fallback
        self.frame = nxt
        jumped = nxt != i + 1
        self._held = g.dwell if jumped else 0
        return nxt, jumped


class SteeredPlayer:
    """Random play whose graph follows the steering: a table per control setting.

    After the table changes, the next ``settle`` frames follow the unconstrained graph: a few
    free transitions smooth the switch instead of forcing the cheapest jump at once.
    """

    def __init__(self, tables, seed: int = 0, start: int = 0, settle: int = 3):
        self.tables = tables
        self.key, self.analysis = "free", tables.base
        self.inner = RandomPlayer(tables.base.graph, seed=seed, start=start,
                                  min_cost=tables.base.future.min_cost)
        self.settle = settle
        self._left = 0
        self._steering: tuple[str, tuple[float, float] | None] = ("direction", None)

    @property
    def frame(self) -> int:
        return self.inner.frame

    def set_tables(self, tables) -> None:
        """Newer tables of the same clip (it grew): keep the current steering on them."""
        self.tables = tables
        self.key, self.analysis = tables.select(*self._steering)
        self.inner._fallback = int(np.argmin(tables.base.future.min_cost))

    def steer(self, mode: str, vector: tuple[float, float] | None, jump_rate: float = 0.0) -> None:
        self._steering = (mode, vector)
        key, analysis = self.tables.select(mode, vector)
        if key != self.key:
            self.key, self.analysis = key, analysis
            self._left = self.settle
        self.inner.jump_rate = jump_rate

    def step(self) -> tuple[int, bool]:
        playing = self.tables.base if self._left > 0 else self.analysis
        self._left = max(self._left - 1, 0)
        self.inner.graph = playing.graph
        if self.inner.beat is not None:  # beat mode's good jumps follow the table played
            self.inner.beat.analysis = playing
        return self.inner.step()


def held_play(tables, vector: tuple[float, float] | None, frames: int,
              seed: int = 0) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """The frames shown and the jumps taken (from, to) over the second half of ``frames``
    output frames of a :class:`SteeredPlayer` with the stick held at ``vector`` (None: free
    play): the steady state over which a held stick's variety is measured."""
    player = SteeredPlayer(tables, seed=seed)
    player.steer("direction", vector)
    shown, jumps = [], []
    for t in range(frames):
        prev = player.frame
        frame, jumped = player.step()
        if t >= frames // 2:
            shown.append(frame)
            if jumped:
                jumps.append((prev, frame))
    return np.array(shown), jumps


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

    ``within`` (a target range A..B of the clip): a jump from inside it fades out on frames up
    to B only (the old sequence holds B), so a fade never shows what lies past the range.

    ``fades`` (optional): the fade length of each jump (from, to), at most K: a dissolve
    between two unlike pictures is a double exposure, so such a jump fades shorter or cuts
    (:func:`installation.texture.fades.jump_fades`).
    """

    def __init__(self, frames: int, n: int, within: tuple[int, int] | None = None,
                 fades: Callable[[int, int], int] | None = None):
        self.k = frames
        self.n = n
        self.within = within
        self.fades = fades
        self.old = -1  # next frame of the old sequence, -1 when no fade runs
        self.last = n - 1  # the last frame the old sequence may show
        self.left = 0
        self.length = frames  # the running fade's length
        self.start: tuple[int, int] | None = None  # (a, b) of the running fade's first step

    def feed(self, frame: int, jumped: bool, previous: int) -> Step:
        if jumped and self.k > 0 and previous + 1 < self.n:
            length = self.k if self.fades is None else min(self.k, self.fades(previous, frame))
            lo, hi = self.within or (0, self.n - 1)
            self.last = hi if lo <= previous <= hi else self.n - 1
            self.old, self.left, self.length = min(previous + 1, self.last), length, length
            self.start = (self.old, frame)
        if self.left > 0 and self.old < self.n:
            weight = (self.length - self.left + 1) / (self.length + 1)
            step = Step(a=self.old, b=frame, weight=weight, fade=self.start)
            self.old = min(self.old + 1, self.last)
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


class Stepper:
    """A player and its crossfader, one output frame per call. ``player`` may be replaced
    between calls (loop mode on and off); the fade continues from where the picture was."""

    def __init__(self, player, crossfade: int, n: int, within: tuple[int, int] | None = None,
                 fades: Callable[[int, int], int] | None = None):
        self.player = player
        self.fader = Crossfader(crossfade, n, within, fades)
        self._started = False

    def next(self) -> tuple[Step, tuple[int, int] | None]:
        """(step, jump): ``jump`` is (from, to) on the output frame where a jump lands."""
        if not self._started:
            self._started = True
            f = self.player.frame
            return Step(f, f, 0.0), None
        prev = self.player.frame
        frame, jumped = self.player.step()
        return self.fader.feed(frame, jumped, prev), ((prev, frame) if jumped else None)


def iterate_steps(player, crossfade: int, n: int,
                  before_step: Callable[[int], None] | None = None,
                  within: tuple[int, int] | None = None,
                  fades: Callable[[int, int], int] | None = None
                  ) -> Iterator[tuple[Step, tuple[int, int] | None]]:
    """Endless (step, jump) pairs from ``player``, starting with its current frame.
    ``before_step(t)`` runs before output frame t is chosen (steering reads the controller);
    ``within``: the target range fades stay in; ``fades``: each jump's fade length
    (:class:`Crossfader`).
    """
    stepper = Stepper(player, crossfade, n, within, fades)
    yield stepper.next()
    t = 1
    while True:
        if before_step is not None:
            before_step(t)
        t += 1
        yield stepper.next()


def synthesize(player, count: int, crossfade: int, n: int,
               before_step: Callable[[int], None] | None = None,
               within: tuple[int, int] | None = None,
               fades: Callable[[int, int], int] | None = None) -> Sequence:
    """The first ``count`` output frames of ``player``."""
    steps, jumps = [], []
    for t, (step, jump) in zip(range(count), iterate_steps(player, crossfade, n, before_step,
                                                           within, fades)):
        steps.append(step)
        if jump:
            jumps.append((t, *jump))
    return Sequence(steps=steps, jumps=jumps)
