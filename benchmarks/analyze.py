"""Batch analysis speed against the machine's own floor.

    python benchmarks/analyze.py [N ...]        (default: 1000 4000)

For N frames of the default feature size (64x48 colour = 9216 values, what a 4:3 camera gives)
it prints the distance stage against its floor, measured in the same run: the float64 product
X @ X.T alone (one dsyrk on a float64 copy made before timing), the arithmetic the distance stage
does, as it accumulates the Gram matrix in float64. Then the whole analysis, the future-cost
sweeps and peak memory.
"""
from __future__ import annotations

import resource
import sys
import time
import tracemalloc

import numpy as np

from installation.texture.analysis import TextureParams, analyze_features
from installation.texture.distance import pairwise_distances

DIMS = 64 * 48 * 3


def synthetic_features(n: int, seed: int = 0) -> np.ndarray:
    """Features of a clip with some periodic motion and sensor noise, so loops exist."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None]
    basis = rng.normal(size=(8, DIMS)).astype(np.float32)
    phases = np.concatenate([np.sin(2 * np.pi * t / p) for p in (37, 53, 91, 140, 211, 317,
                                                                   450, 700)], axis=1)
    x = phases.astype(np.float32) @ basis * 0.05 + 0.5
    x += rng.normal(0, 0.01, x.shape).astype(np.float32)
    return x


def best_of(fn, repeat=3):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench(n: int) -> list[tuple[str, str, str, str]]:
    x = synthetic_features(n)
    x64 = x.astype(np.float64)
    floor = best_of(lambda: x64 @ x64.T)
    flops = n * n * DIMS  # syrk: half of 2 n^2 d
    del x64
    dist = best_of(lambda: pairwise_distances(x))
    tracemalloc.start()
    t0 = time.perf_counter()
    a = analyze_features(x, TextureParams())
    whole = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return [
        (f"N={n} distance stage", f"{dist * 1e3:.1f} ms",
         f"float64 syrk {floor * 1e3:.1f} ms ({flops / floor / 1e9:.0f} GFLOP/s)", f"{dist / floor:.2f}x"),
        (f"N={n} whole analysis", f"{whole:.2f} s", "", ""),
        (f"N={n} future-cost sweeps", f"{a.future.sweeps}", f"tolerance {a.future.tolerance:g}",
         ""),
        (f"N={n} peak traced memory", f"{peak / 2**20:.0f} MiB",
         f"N^2 float32 = {n * n * 4 / 2**20:.0f} MiB", f"{peak / (n * n * 4):.1f}x"),
    ]


def main(argv: list[str]) -> None:
    sizes = [int(v) for v in argv] or [1000, 4000]
    rows = [("figure", "measured", "floor", "ratio")]
    for n in sizes:
        rows += bench(n)
    widths = [max(len(r[k]) for r in rows) for k in range(4)]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"max resident set size: {rss:.0f} MiB")


if __name__ == "__main__":
    main(sys.argv[1:])
