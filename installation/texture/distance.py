"""Frame distances, the dynamics-preserving filter and the transition cost."""
from __future__ import annotations

import numpy as np


def pairwise_distances(features: np.ndarray) -> np.ndarray:
    """D[i, j] = ||f_i - f_j||_2 from the Gram matrix.

    ``X @ X.T`` runs as one syrk call (about 1.6x the speed of a general product), and the rest is
    done in place so the N x N matrix exists once.
    """
    x = np.ascontiguousarray(features, dtype=np.float32)
    d = x @ x.T
    sq = np.diagonal(d).copy()
    d *= -2.0
    d += sq[:, None]
    d += sq[None, :]
    np.maximum(d, 0.0, out=d)
    np.sqrt(d, out=d)
    np.fill_diagonal(d, 0.0)  # exact zero despite rounding in sq_i + sq_i - 2 G_ii
    return d


def binomial_weights(m: int) -> np.ndarray:
    """The 2m binomial taps w_{-m}..w_{m-1} (m=2: [1, 3, 3, 1] / 8)."""
    if m < 0:
        raise ValueError(f"taps must be >= 0, got {m}")
    if m == 0:
        return np.ones(1)
    w = np.array([1.0])
    for _ in range(2 * m - 1):
        w = np.convolve(w, [1.0, 1.0])
    return w / w.sum()


def filter_dynamics(d: np.ndarray, m: int) -> np.ndarray:
    """D'[i, j] = sum_{k=-m}^{m-1} w_k D[i+k, j+k]; +inf where the window leaves the clip.

    Matching short windows instead of single frames keeps the direction of motion: a pendulum
    swinging left and the same pendulum swinging right look alike frame by frame but not as
    sequences. m = 0 returns D unchanged.
    """
    n = d.shape[0]
    if m == 0:
        return d.copy()
    w = binomial_weights(m)
    out = np.full_like(d, np.inf)
    lo, hi = m, n - m + 1  # rows/cols whose whole window i-m .. i+m-1 lies inside the clip
    if hi <= lo:
        return out
    acc = out[lo:hi, lo:hi]
    acc[...] = 0.0
    for tap, k in zip(w, range(-m, m)):
        acc += np.float32(tap) * d[lo + k:hi + k, lo + k:hi + k]
    return out


def transition_cost(dp: np.ndarray, min_gap: int) -> np.ndarray:
    """C[i -> j] = D'[i+1, j]: jumping from i to j costs how unlike j is to i's successor.

    The natural successor i -> i+1 costs 0. The last frame has no successor: its row is +inf (a
    dead end). Jumps that land within ``min_gap`` frames of the successor are forbidden (+inf):
    they show as a frozen picture (j = i) or a tiny loop circling a few frames, never as motion.
    """
    n = dp.shape[0]
    c = np.full_like(dp, np.inf)
    c[:-1] = dp[1:]
    if min_gap > 0:
        idx = np.arange(n)
        near = np.abs(idx[None, :] - (idx[:-1, None] + 1)) < min_gap
        c[:-1][near] = np.inf
    c[np.arange(n - 1), np.arange(1, n)] = 0.0
    return c
