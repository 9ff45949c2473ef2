"""How varied random play is, as a viewer sees it over minutes.

Measured on the steady state: the second half of a long run of output frames (the first half
lets play settle from wherever it started).

- *coverage*: distinct source frames shown / the clip's frames;
- *evenness*: exp(entropy of the frames' shares of the output) / the clip's frames. Play that
  parks on one loop and visits the rest once in a while has a high coverage and a low evenness;
- *top-jump share*: the share of the jumps that are the single most used (from, to);
- *period*: the shortest L with which the output repeats exactly (0: it never does within the
  half measured; a period counts only where it repeats at least twice).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class PlayVariety:
    coverage: float
    evenness: float
    top_jump_share: float
    period: int
    jump_rate: float  # jumps per output frame over the half measured

    def to_dict(self) -> dict:
        return asdict(self)


def shortest_period(seq: np.ndarray) -> int:
    """The shortest L with seq[t] == seq[t + L] for every t (the prefix function of the
    sequence: linear time); 0 where no L repeats the sequence at least twice."""
    values = np.asarray(seq).tolist()
    m = len(values)
    if m < 2:
        return 0
    pi = [0] * m
    for t in range(1, m):
        k = pi[t - 1]
        while k and values[t] != values[k]:
            k = pi[k - 1]
        if values[t] == values[k]:
            k += 1
        pi[t] = k
    period = m - pi[-1]
    return period if 2 * period <= m else 0


def play_variety(frames, jumps, n: int) -> PlayVariety:
    """The variety of a played sequence: ``frames`` the source frame shown at each output
    frame, ``jumps`` (t, from, to) triples, ``n`` the clip's frames."""
    frames = np.asarray(frames, np.int64)
    half = frames.size // 2
    steady = frames[half:]
    shares = np.bincount(steady, minlength=n) / max(steady.size, 1)
    nz = shares[shares > 0]
    evenness = float(np.exp(-np.sum(nz * np.log(nz)))) / n if nz.size else 0.0
    late = np.array([(a, b) for t, a, b in jumps if t >= half], np.int64).reshape(-1, 2)
    if late.size:
        _, counts = np.unique(late[:, 0] * n + late[:, 1], return_counts=True)
        top = float(counts.max() / counts.sum())
    else:
        top = 0.0
    return PlayVariety(coverage=float(np.count_nonzero(shares)) / n, evenness=evenness,
                       top_jump_share=top, period=shortest_period(steady),
                       jump_rate=late.shape[0] / max(steady.size, 1))
