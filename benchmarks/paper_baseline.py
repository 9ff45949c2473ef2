"""The paper's method in plain numpy, as a reader of Schoedl et al. 2000 would write it: the
baseline ``benchmarks/analyze.py`` measures the installation against.

    python benchmarks/paper_baseline.py CLIP

Frames decoded one by one and shrunk to about 64 px wide (INTER_AREA) as they come; L2
distances from the Gram matrix; the dynamics-preserving filter
(2m binomial weights, m = 2: 1 3 3 1 / 8, eq. 4); the future cost F = D'^p + alpha min_k F
(p = 2, alpha = 0.995) iterated to convergence
(section 3.3); P ~ exp(-F / sigma), sigma a tenth of the mean non-zero cost; pruned to each row's
local maxima above 1% (section 3.4). Prints N and the kept transitions.
"""
from __future__ import annotations

import math
import sys

import cv2
import numpy as np


def features(path: str, width: int = 64) -> np.ndarray:
    cap, rows = cv2.VideoCapture(path), []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        f = max(1, round(img.shape[1] / width))
        rows.append(cv2.resize(img, (img.shape[1] // f, img.shape[0] // f),
                               interpolation=cv2.INTER_AREA).reshape(-1))
    return np.asarray(rows, np.float32) / 255.0


def texture(x: np.ndarray, m: int = 2, p: float = 2.0, alpha: float = 0.995,
            tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    x = (x - x[0]).astype(np.float64)
    sq = np.einsum("ij,ij->i", x, x)
    d = np.sqrt(np.maximum(sq[:, None] + sq[None, :] - 2.0 * (x @ x.T), 0.0))
    n = len(d)
    w = np.array([math.comb(2 * m - 1, k) for k in range(2 * m)], float) / 2 ** (2 * m - 1)
    inner = n - 2 * m + 1  # frames with m neighbours before and m - 1 after
    dp = sum(w[k] * d[k:k + inner, k:k + inner] for k in range(2 * m))
    cost = dp[1:, :-1] ** p  # the jump i -> j shows j where i + 1 was expected
    f = cost.copy()
    for _ in range(10000):
        new = cost + alpha * f.min(axis=1)[None, :]  # then the best way on from j
        done = np.max(np.abs(new - f)) <= tol * np.max(np.abs(new))
        f = new
        if done:
            break
    sigma = 0.1 * cost[cost > 0].mean()
    prob = np.exp(-(f - f.min(axis=1, keepdims=True)) / sigma)
    prob /= prob.sum(axis=1, keepdims=True)
    left = np.pad(prob, ((0, 0), (1, 0)), constant_values=-1)[:, :-1]
    right = np.pad(prob, ((0, 0), (0, 1)), constant_values=-1)[:, 1:]
    keep = (prob >= left) & (prob >= right) & (prob >= 0.01)
    prob = np.where(keep, prob, 0.0)
    return prob / prob.sum(axis=1, keepdims=True), f


def main(path: str) -> None:
    x = features(path)
    prob, _ = texture(x)
    print(f"{len(x)} frames, {int(np.count_nonzero(prob))} transitions kept")


if __name__ == "__main__":
    main(sys.argv[1])
