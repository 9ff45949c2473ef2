"""The Motion Graphs distance between two windows of frames, for all pairs at once.

A window is the point cloud of every joint over ``k`` frames. Two windows are compared after
the rigid 2D transform that best aligns them (a rotation ``theta`` about the vertical and a
translation ``(x0, z0)`` on the ground), which has a closed form: with per-joint weights w,
W = sum w, and bars for weighted sums of the first cloud's x, z (primes: the second's),

    A = sum w (x x' + z z') - (xb xb' + zb zb') / W
    B = sum w (x z' - z x') - (xb zb' - zb xb') / W
    theta = atan2(B, A),  x0 = (xb - xb' cos - zb' sin) / W,  z0 = (zb + xb' sin - zb' cos) / W

and the minimum itself is ``E + E' - 2 Y - 2 sqrt(A^2 + B^2)`` (E: the weighted squared norm
of a window less its horizontal centroid term, Y: the weighted sum of y y'). Every term is a
sum over the window's frames of a per-frame-pair product, and those products for all pairs
are matrix products of joint coordinate matrices; a window is a run of k consecutive pairs
along a diagonal of those matrices, so all windows come from running sums along the diagonals
(one pass, whatever k). Weights are per joint and uniform over the window: the running sums
need that. Rows are processed in blocks so memory stays O(block x N).
"""
from __future__ import annotations

import numpy as np


def _weights(joints: int, weights: np.ndarray | None) -> np.ndarray:
    return np.ones(joints) if weights is None else np.asarray(weights, np.float64)


def _diagonal_windows(g: np.ndarray, k: int) -> np.ndarray:
    """``out[..., i, j] = sum_{t<k} g[..., i + t, j + t]`` from running sums along each
    diagonal, started afresh at this block's first row (so blocks need no carried state).

    Row r is stored shifted left by r in a padded buffer, which turns every diagonal into a
    column; one cumulative sum down the columns is then the running sum of every diagonal,
    read back through the same shifted view.
    """
    rows, cols = g.shape[-2:]
    buf = np.zeros(g.shape[:-2] + (rows + 1, cols + rows + 1))  # row 0: the empty sum
    _skewed(buf[..., 1:, :], rows, cols, rows)[...] = g
    np.cumsum(buf, axis=-2, out=buf)
    run = _skewed(buf, rows + 1, cols + 1, rows)  # run[r + 1, c + 1]: g's rows <= r
    return run[..., k:, k:] - run[..., :rows + 1 - k, :cols + 1 - k]


def _skewed(base: np.ndarray, rows: int, cols: int, shift: int) -> np.ndarray:
    """The view ``v[..., r, c] = base[..., r, c - r + shift]``: a step down a diagonal of v
    stays in one column of ``base``."""
    rs, cs = base.strides[-2:]
    return np.lib.stride_tricks.as_strided(base[..., 0, shift:], base.shape[:-2] + (rows, cols),
                                           base.strides[:-2] + (rs - cs, cs), writeable=True)


def _window_sums(v: np.ndarray, k: int) -> np.ndarray:
    c = np.concatenate([np.zeros((1,) + v.shape[1:]), np.cumsum(v, axis=0)])
    return c[k:] - c[:-k]


def distance_matrix(p: np.ndarray, q: np.ndarray, k: int, weights: np.ndarray | None = None,
                    block: int = 256) -> np.ndarray:
    """Aligned squared distances between every k-frame window of ``p`` (frames, joints, 3) and
    of ``q``: shape (len(p) - k + 1, len(q) - k + 1), float32. Row i is the window that starts
    at frame i."""
    if len(p) < k or len(q) < k:
        raise ValueError(f"a window of {k} frames needs at least {k} frames per take")
    w = _weights(p.shape[1], weights)
    big_w = k * w.sum()
    p, q = np.asarray(p, np.float64), np.asarray(q, np.float64)
    pxz, qxz = p[..., [0, 2]], q[..., [0, 2]]
    # per frame: weighted x, z sums and the squared norms, then over windows
    pb, qb = _window_sums(np.einsum("fjc,j->fc", pxz, w), k), \
        _window_sums(np.einsum("fjc,j->fc", qxz, w), k)
    pe = _window_sums(np.einsum("fjc,j->f", p * p, w), k) - (pb ** 2).sum(1) / big_w
    qe = _window_sums(np.einsum("fjc,j->f", q * q, w), k) - (qb ** 2).sum(1) / big_w
    # per-frame-pair products as matrices: [x z] . [x' z'], [x z] . [z' -x'], y . y'
    a_left = (pxz * w[None, :, None]).reshape(len(p), -1)
    a_same = qxz.reshape(len(q), -1)
    a_cross = np.stack([qxz[..., 1], -qxz[..., 0]], axis=-1).reshape(len(q), -1)
    py, qy = p[..., 1] * w, q[..., 1]
    n, m = len(p) - k + 1, len(q) - k + 1
    out = np.empty((n, m), np.float32)
    for r0 in range(0, n, block):
        r1 = min(n, r0 + block)
        rows = slice(r0, r1 + k - 1)
        g = np.stack([a_left[rows] @ a_same.T, a_left[rows] @ a_cross.T, py[rows] @ qy.T])
        s = _diagonal_windows(g, k)
        bx, bz = pb[r0:r1, 0, None], pb[r0:r1, 1, None]
        a = s[0] - (bx * qb[:, 0] + bz * qb[:, 1]) / big_w
        b = s[1] - (bx * qb[:, 1] - bz * qb[:, 0]) / big_w
        d = pe[r0:r1, None] + qe[None, :] - 2 * s[2] - 2 * np.hypot(a, b)
        out[r0:r1] = np.maximum(d, 0.0)
    return out


def align(p: np.ndarray, q: np.ndarray, weights: np.ndarray | None = None
          ) -> tuple[float, float, float, float]:
    """For two windows (k, joints, 3): (distance, theta, x0, z0), the transform that maps
    ``q`` onto ``p`` (rotate by theta about +y, then translate on the ground) and the aligned
    squared distance, directly from the windows' points."""
    w = np.broadcast_to(_weights(p.shape[1], weights), p.shape[:2]).ravel()
    p, q = p.reshape(-1, 3).astype(np.float64), q.reshape(-1, 3).astype(np.float64)
    big_w = w.sum()
    x, z, x2, z2 = p[:, 0], p[:, 2], q[:, 0], q[:, 2]
    xb, zb, xb2, zb2 = w @ x, w @ z, w @ x2, w @ z2
    theta = np.arctan2(w @ (x * z2 - x2 * z) - (xb * zb2 - xb2 * zb) / big_w,
                       w @ (x * x2 + z * z2) - (xb * xb2 + zb * zb2) / big_w)
    c, s = np.cos(theta), np.sin(theta)
    x0 = (xb - xb2 * c - zb2 * s) / big_w
    z0 = (zb + xb2 * s - zb2 * c) / big_w
    moved = apply_ground(q, theta, x0, z0)
    return float(w @ ((p - moved) ** 2).sum(1)), float(theta), float(x0), float(z0)


def apply_ground(points: np.ndarray, theta: float, x0: float, z0: float) -> np.ndarray:
    """Rotate points (..., 3) by theta about +y, then move them by (x0, z0) on the ground."""
    c, s = np.cos(theta), np.sin(theta)
    out = np.array(points, np.float64, copy=True)
    out[..., 0] = c * points[..., 0] + s * points[..., 2] + x0
    out[..., 2] = -s * points[..., 0] + c * points[..., 2] + z0
    return out


def distance_matrix_direct(p: np.ndarray, q: np.ndarray, k: int,
                           weights: np.ndarray | None = None) -> np.ndarray:
    """The same matrix pair by pair from the windows' points: the reference the running sums
    are tested and benchmarked against (O(N^2 k J), for small N only)."""
    n, m = len(p) - k + 1, len(q) - k + 1
    out = np.empty((n, m), np.float32)
    for i in range(n):
        for j in range(m):
            out[i, j] = align(p[i:i + k], q[j:j + k], weights)[0]
    return out
