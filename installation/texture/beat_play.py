"""Jumps on the beat: random play that jumps where the music does, and plays on between beats.

Gondry's "Star Guitar" video changes its picture in time with the music. Here beats arrive from
outside (OSC ``/vt/beat``, MIDI clock, an onset tracker on the sound card) as positions on the
output's frame axis; a :class:`BeatClock` keeps the recent ones, predicts the next from their
period, and every player of a show reads it. A player in beat mode (:class:`BeatGate`):

- between beats takes no jump the graph does not force: its row keeps only the natural
  successor. A row without a successor (play would run into the dead end) jumps as before;
- at a beat B, it jumps where a *good* jump lies nearest to B, among the landings B - reach ..
  B + reach along the frames it will play (a good jump is one of the graph's, from a row that
  could also play on, at most :data:`GOOD_JUMP` mean frame steps of filtered cost: the
  selection's own visibility limit). It jumps at the first landing no later landing beats, so
  a beat is served by one jump; where no good jump lies in reach, it plays on.

Which good jump is taken is the graph's choice, by its probabilities restricted to the good
jumps, so the texture keeps its variety; the dwell after a landing still holds.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from installation.texture.analysis import Analysis
from installation.texture.probabilities import TransitionGraph, choose_sigma
from installation.texture.selection import WORST_JUMP

GOOD_JUMP = WORST_JUMP  # a good jump costs at most this many mean frame steps
REACH = 3  # frames either side of a beat where its jump may land
HISTORY = 8  # beats the period is estimated from
STEADY = 0.15  # beat intervals within this share of their median make a steady period
PREDICT = 4  # beats predicted past the last one heard (music that stops stops the jumps)


class BeatClock:
    """Beats on the output's frame axis, shared by every player of a show.

    ``frame`` is the output frame being chosen now: the runtime sets it each tick before the
    players step. :meth:`mark` adds a beat heard at a position (fractional frames: a beat between
    two frames); :meth:`near` gives the beats around a frame, heard and predicted."""

    def __init__(self, history: int = HISTORY):
        self.frame = 0
        self._heard: deque[float] = deque(maxlen=history)

    def mark(self, position: float) -> None:
        """A beat at output-frame ``position`` (may lie a little in the past: a late message)."""
        if self._heard and position <= self._heard[-1]:
            return  # a repeat or an out-of-order message: the beat is already known
        self._heard.append(float(position))

    def period(self) -> float | None:
        """Frames between beats, where the recent intervals agree (None: not steady yet)."""
        if len(self._heard) < 3:
            return None
        gaps = np.diff(np.asarray(self._heard))
        mid = float(np.median(gaps))
        return mid if mid > 0 and np.all(np.abs(gaps - mid) <= STEADY * mid) else None

    def near(self, frame: int, reach: int) -> list[int]:
        """The beats (rounded to frames) within ``reach`` of ``frame``: heard, then predicted
        from the last one heard by the steady period (at most :data:`PREDICT` ahead)."""
        beats = [round(b) for b in self._heard if abs(b - frame) <= reach + 0.5]
        period = self.period()
        if period is not None and period > 2 * reach:
            last = self._heard[-1]
            for k in range(1, PREDICT + 1):
                b = last + k * period
                if abs(b - frame) <= reach + 0.5:
                    beats.append(round(b))
        return sorted(set(beats))


class BeatGate:
    """One player's beat mode: which rows may jump now and where to (see the module).
    ``analysis`` is what the player plays (a steered player sets its table's each step)."""

    def __init__(self, clock: BeatClock, analysis: Analysis, reach: int = REACH):
        self.clock, self.reach, self.analysis = clock, reach, analysis
        self._landed = -10 ** 9  # the output frame of the last jump made for a beat
        self._cache: tuple[Analysis, BeatJumps] | None = None

    def jumps(self) -> "BeatJumps":
        if self._cache is None or self._cache[0] is not self.analysis:
            self._cache = (self.analysis, BeatJumps(self.analysis))
        return self._cache[1]

    def restrict(self, graph: TransitionGraph, i: int, dst: np.ndarray,
                 prob: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Row ``i`` as beat mode plays it this frame: its good jumps at a beat, else the
        successor alone; a row of the graph without its successor (a forced jump) unchanged."""
        succ = dst == i + 1
        if not succ.any():
            return dst, prob
        jumps = self.jumps()
        if i < jumps.rows.size and jumps.rows[i] and self._jump_now(jumps.rows, i):
            self._landed = self.clock.frame
            return jumps.of(i)
        return dst[succ], prob[succ]

    def _jump_now(self, rows: np.ndarray, i: int) -> bool:
        """Whether landing on the clock's frame is the best landing left for a beat in reach:
        no later landing along plain play from ``i`` lies nearer to it."""
        now, reach = self.clock.frame, self.reach
        for beat in self.clock.near(now, reach):
            if abs(self._landed - beat) <= reach:
                continue  # served already
            here = abs(now - beat)
            later = [k for k in range(1, beat + reach - now + 1)
                     if i + k < rows.size and abs(now + k - beat) < here]
            if not any(rows[i + k] for k in later):
                return True
        return False


class BeatJumps:
    """The good jumps of one analysis: i -> j (j not i + 1) whose filtered cost C is at most
    :data:`GOOD_JUMP` mean frame steps and whose future cost F is no worse than playing on by
    more than one mean frame step costs (never into a stretch that runs into the dead end).
    The chances among a row's good jumps are the paper's, P ~ exp(-F / sigma)."""

    def __init__(self, analysis: Analysis):
        a = analysis
        step = float(np.mean(np.diagonal(a.distance, 1))) if a.n > 1 else 1.0
        self.limit = GOOD_JUMP * max(step, 1e-12)
        self.future_row = lambda i: a.cost_p[i] + a.params.alpha * a.future.min_cost
        self.sigma = beat_sigma(a)
        n = a.n
        future = a.cost_p + a.params.alpha * a.future.min_cost[None, :]
        idx = np.arange(n - 1)
        on = np.full(n, -np.inf)
        on[:-1] = future[idx, idx + 1]
        good = (a.cost <= self.limit) & (future <= on[:, None] + step ** a.params.p)
        good[idx, idx + 1] = False
        self.good = good
        self.rows = good.any(axis=1)

    def of(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Row ``i``'s good jumps and their (unnormalised) chances."""
        dst = np.flatnonzero(self.good[i])
        f = self.future_row(i)[dst]
        return dst, np.exp(-(f - f.min()) / self.sigma)


def beat_sigma(analysis: Analysis) -> float:
    """The temperature of a row's good jumps: the analysis' own sigma, the paper's reference
    where the selection rule chose its graph, else the paper's default multiple."""
    if analysis.sigma is not None:
        return analysis.sigma
    if analysis.selection is not None:
        return analysis.selection.reference_sigma
    p = analysis.params
    return choose_sigma(analysis.cost, p.sigma_multiple, p.p)
