"""Motion Graphs: the distance matrix against N (running sums beside the direct windowed
implementation, same run); path fitting on the paths of fixtures/mocap/paths.py: RMS, worst
and arrival error against the path's length, the time taken against the path's length at the
capture's median pace, and the search time per commit.

    .venv/bin/python benchmarks/motion.py [--max-n 10000]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "fixtures" / "mocap"))
from paths import SHAPES, shape  # noqa: E402
from walker import walker  # noqa: E402

from installation.motion.blend import Takes  # noqa: E402
from installation.motion.bvh import joint_positions, parse_bvh, read_bvh  # noqa: E402
from installation.motion.graph import build_graph  # noqa: E402
from installation.motion.path import Path as GroundPath  # noqa: E402
from installation.motion.path import fit_path  # noqa: E402
from installation.motion.synthesis import Walker  # noqa: E402
from installation.motion.window_distance import distance_matrix, distance_matrix_direct  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--max-n", type=int, default=10000)
    args = ap.parse_args()
    base = joint_positions(read_bvh(ROOT / "fixtures" / "mocap" / "mocapbank.bvh"))
    rng = np.random.default_rng(0)
    print("| N | running sums, 2 threads | 1 thread | direct windowed (same run) |")
    print("| --- | --- | --- | --- |")
    for n in [n for n in (200, 1000, 4000, 10000) if n <= args.max_n]:
        p = (np.tile(base, (n // len(base) + 1, 1, 1))[:n]
             + rng.normal(0, 0.5, (n,) + base.shape[1:]))
        t0 = time.perf_counter()
        distance_matrix(p, p, 10)
        fast = time.perf_counter() - t0
        t0 = time.perf_counter()
        distance_matrix(p, p, 10, workers=1)
        one = time.perf_counter() - t0
        m = 60  # the direct one pair by pair on a slice, scaled to N x N
        t0 = time.perf_counter()
        distance_matrix_direct(p[:m + 9], p[:m + 9], 10)
        direct = (time.perf_counter() - t0) * (n / m) ** 2
        print(f"| {n:,} | {fast:.2f} s | {one:.2f} s | {direct:.0f} s (from {m} x {m}) |")
    text, truth = walker()
    takes = Takes.load([parse_bvh(text)])
    graph = build_graph(takes, 10)
    pace = takes.median_speed() * takes.motions[0].fps
    print(f"\npath fitting on the walker fixture (median pace {pace:.0f} cm/s; horizon 60, "
          f"commit 15 frames; --frames 9000): errors as % of the path's length")
    print("| path | length | RMS | worst | arrival | taken | at the median pace | "
          "search per commit, median / max |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in SHAPES:
        path = GroundPath(shape(name, 2400.0, truth[::5]))
        w = Walker(graph, 0)
        timings: list[float] = []
        fit_path(w, path, 9000, 60, 15, timings)
        root = np.array([t[0][[0, 2]] for t in w.out.trans])
        err = path.errors(root)[1]
        pct = 100 / path.length
        print(f"| {name} | {path.length:.0f} cm | {np.sqrt((err ** 2).mean()) * pct:.1f}% | "
              f"{err.max() * pct:.1f}% | {np.linalg.norm(root[-1] - path.points[-1]) * pct:.1f}% | "
              f"{len(root) / takes.motions[0].fps:.1f} s | {path.length / pace:.1f} s | "
              f"{np.median(timings) * 1000:.0f} / {max(timings) * 1000:.0f} ms |", flush=True)

if __name__ == "__main__":
    main()
