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
need that. The matrix is computed in tiles, on two threads, so scratch memory stays small.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from installation.errors import UserError


def _weights(joints: int, weights: np.ndarray | None) -> np.ndarray:
    return np.ones(joints) if weights is None else np.asarray(weights, np.float64)


def _window_sums(v: np.ndarray, k: int) -> np.ndarray:
    c = np.concatenate([np.zeros((1,) + v.shape[1:]), np.cumsum(v, axis=0)])
    return c[k:] - c[:-k]


class _Scratch:
    """The scratch memory of one worker, made once and reused for every block of rows.

    ``g`` holds a block's per-frame-pair products for all columns (one matrix product). For a
    tile of it with corner (i0, j0), ``run[c, r + 1, j + 1] = run[c, r, j] + g[r, c, j]`` is
    the running sum along each diagonal (started afresh at the corner, so tiles need no carried
    state); a window of k pairs along a diagonal is then ``run[c, i + k, j + k] - run[c, i,
    j]``: one add per row and one subtraction, whatever k. Tiles stay in a core's cache.
    """

    def __init__(self, rows: int, cols: int, tile_cols: int, k: int):
        self.k = k
        self.g = np.empty((rows + k - 1, 3, cols + k - 1))
        self._run = np.empty(3 * (rows + k) * (tile_cols + k))
        self._s = np.empty(3 * rows * tile_cols)
        self._t = np.empty(rows * tile_cols)

    def tile(self, rows: int, cols: int):
        """Contiguous run, s (3, rows, cols) and t (rows, cols) for one tile."""
        k = self.k
        run = self._run[:3 * (rows + k) * (cols + k)].reshape(3, rows + k, cols + k)
        run[:, 0] = 0.0  # the empty sums
        run[:, :, 0] = 0.0
        return run, self._s[:3 * rows * cols].reshape(3, rows, cols), \
            self._t[:rows * cols].reshape(rows, cols)


def distance_matrix(p: np.ndarray, q: np.ndarray, k: int, weights: np.ndarray | None = None,
                    block: int = 256, block_cols: int = 1024, workers: int = 2) -> np.ndarray:
    """Aligned squared distances between every k-frame window of ``p`` (frames, joints, 3) and
    of ``q``: shape (len(p) - k + 1, len(q) - k + 1), float32. Row i is the window that starts
    at frame i. Blocks of ``block`` rows go to ``workers`` threads (NumPy and BLAS release the
    GIL); each block is one matrix product (few BLAS calls: on a busy machine each call can
    wait for BLAS's own threads), then tiles of ``block_cols`` columns."""
    if len(p) < k or len(q) < k:
        raise UserError(f"a window of {k} frames needs at least {k} frames per take")
    w = _weights(p.shape[1], weights)
    big_w = k * w.sum()
    p, q = np.array(p, np.float64), np.array(q, np.float64)
    # the distance is the same for either cloud moved on the ground and both moved up or down
    # alike: centred, the sums that cancel below are smaller, and so are their rounding errors
    p[..., [0, 2]] -= p[..., [0, 2]].mean((0, 1))
    q[..., [0, 2]] -= q[..., [0, 2]].mean((0, 1))
    level = (p[..., 1].mean() + q[..., 1].mean()) / 2
    p[..., 1] -= level
    q[..., 1] -= level
    pxz, qxz = p[..., [0, 2]], q[..., [0, 2]]
    # per frame: weighted x, z sums and the squared norms, then over windows
    pb, qb = _window_sums(np.einsum("fjc,j->fc", pxz, w), k), \
        _window_sums(np.einsum("fjc,j->fc", qxz, w), k)
    pe = _window_sums(np.einsum("fjc,j->f", p * p, w), k) - (pb ** 2).sum(1) / big_w
    qe = _window_sums(np.einsum("fjc,j->f", q * q, w), k) - (qb ** 2).sum(1) / big_w
    # per-frame-pair products as matrices: [x z] . [x' z'], [x z] . [z' -x'], y . y'
    fq, jn = len(q), p.shape[1]
    left = np.concatenate([(pxz * w[None, :, None]).reshape(len(p), -1), p[..., 1] * w], axis=1)
    right = np.zeros((3 * jn, 3, fq))  # one product for all three: [x z | y] against blocks
    right[:2 * jn, 0] = qxz.reshape(fq, -1).T
    right[:2 * jn, 1] = np.stack([qxz[..., 1], -qxz[..., 0]], axis=-1).reshape(fq, -1).T
    right[2 * jn:, 2] = q[..., 1].T
    right = right.reshape(3 * jn, 3 * fq)
    # the centroid terms of A and B, per window pair: pb (x, z) times these, over W
    qb_a = np.ascontiguousarray(qb.T) / big_w
    qb_b = np.stack([qb[:, 1], -qb[:, 0]]) / big_w
    n, m = len(p) - k + 1, len(q) - k + 1
    out = np.empty((n, m), np.float32)

    def rows(r0: int, buf: _Scratch) -> None:
        r1 = min(n, r0 + block)
        rn, span = r1 - r0, slice(r0, r1 + k - 1)
        g = buf.g[:rn + k - 1]
        np.matmul(left[span], right, out=g.reshape(rn + k - 1, -1))
        bx, bz = pb[r0:r1, 0, None], pb[r0:r1, 1, None]
        for c0 in range(0, m, block_cols):
            c1 = min(m, c0 + block_cols)
            cn, cols = c1 - c0, slice(c0, c1 + k - 1)
            run, s, t = buf.tile(rn, cn)
            for r in range(rn + k - 1):
                np.add(run[:, r, :-1], g[r, :, cols], out=run[:, r + 1, 1:])
            np.subtract(run[:, k:, k:], run[:, :rn, :cn], out=s)
            a, b, yy = s
            a -= np.multiply(bx, qb_a[0, c0:c1], out=t)
            a -= np.multiply(bz, qb_a[1, c0:c1], out=t)
            b -= np.multiply(bx, qb_b[0, c0:c1], out=t)
            b -= np.multiply(bz, qb_b[1, c0:c1], out=t)
            d = np.hypot(a, b, out=a)
            d += yy
            d *= -2.0
            d += pe[r0:r1, None]
            d += qe[None, c0:c1]
            np.maximum(d, 0.0, out=out[r0:r1, c0:c1])

    starts = list(range(0, n, block))
    workers = max(1, min(workers, len(starts)))
    buffers = [_Scratch(min(block, n), m, min(block_cols, m), k) for _ in range(workers)]
    if workers == 1:
        for r0 in starts:
            rows(r0, buffers[0])
        return out
    with ThreadPoolExecutor(workers) as pool:
        list(pool.map(lambda i: [rows(r0, buffers[i]) for r0 in starts[i::workers]],
                      range(workers)))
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
