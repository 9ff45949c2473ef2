"""Batch analysis against the machine's own floors, whole processes, in one run.

    python benchmarks/analyze.py [--quick] [--frames N,N] [--sizes WxH,WxH]
        clips: 300, 800, 3000 frames at 768x576 and 1920x1080 (--quick: 300 and 800 at
        768x576; --frames and --sizes choose others)
    python benchmarks/analyze.py --distance [N ...]   the distance stage (default: 1000 4000)

For each generated clip (periodic motion over a texture with sensor noise, mp4v, 10 fps, made
in a temporary folder) it runs three processes and prints the wall time, the CPU time (user +
system) and the peak resident set size of each: the floor (decoding the clip alone, nothing
kept), ``installation analyze --json`` and the paper's method written plainly in numpy
(``paper_baseline.py``). The analysis streams the clip, so its memory should grow with N^2 and
N x F (features), not with N x pixels; the last column says what the analysis needs by
``installation.clip_stream.analysis_bytes``.

``--distance``: for N frames of the default feature size (64x48 colour = 9216 values) the
distance stage against its floor, measured in the same run: the float64 product X @ X.T alone
(one dsyrk on a float64 copy made before timing), the arithmetic the distance stage does, as it
accumulates the Gram matrix in float64. Then the whole analysis, the future-cost sweeps and
peak memory.
"""
from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc

import cv2
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[0] = ROOT  # this folder holds capture.py, which would shadow the package

from capture.clip_file import open_clip  # noqa: E402
from installation.clip_stream import analysis_bytes  # noqa: E402
from installation.texture.analysis import TextureParams, analyze_features  # noqa: E402
from installation.texture.distance import pairwise_distances  # noqa: E402
from installation.texture.features import FeatureMaker  # noqa: E402

DECODE = "import cv2, sys\ncap = cv2.VideoCapture(sys.argv[1])\nwhile cap.read()[0]: pass"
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
    floor = best_of(lambda x64=x64: x64 @ x64.T)  # bound now: x64 is deleted below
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
         f"float64 syrk {floor * 1e3:.1f} ms ({flops / floor / 1e9:.0f} GFLOP/s)",
         f"{dist / floor:.2f}x"),
        (f"N={n} whole analysis", f"{whole:.2f} s", "", ""),
        (f"N={n} future-cost sweeps", f"{a.future.sweeps}", f"tolerance {a.future.tolerance:g}",
         ""),
        (f"N={n} peak traced memory", f"{peak / 2**20:.0f} MiB",
         f"N^2 float32 = {n * n * 4 / 2**20:.0f} MiB", f"{peak / (n * n * 4):.1f}x"),
    ]


def print_table(rows: list[tuple[str, ...]]) -> None:
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)), flush=True)


def distance_main(argv: list[str]) -> None:
    rows = [("figure", "measured", "floor", "ratio")]
    for n in [int(v) for v in argv] or [1000, 4000]:
        rows += bench(n)
    print_table(rows)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"max resident set size: {rss:.0f} MiB")


def make_clip(path: str, n: int, w: int, h: int, fps: float = 10.0, seed: int = 0) -> None:
    """Three discs on periodic paths (37, 53 and 91 frames) over a fixed texture, with noise
    (from a bank of eight patterns: generating fresh noise would take longer than the
    analysis); mp4v, as a camera's export would be."""
    rng = np.random.default_rng(seed)
    tex = cv2.resize(rng.integers(40, 200, (h // 8, w // 8, 3), dtype=np.uint8), (w, h),
                     interpolation=cv2.INTER_CUBIC)
    noise = [rng.normal(0, 2, (h, w, 3)).astype(np.int16) for _ in range(8)]
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    for t in range(n):
        img = tex.copy()
        for k, period in enumerate((37, 53, 91)):
            phase = 2 * np.pi * t / period
            centre = (int(w * (0.25 + 0.25 * k + 0.1 * np.sin(phase))),
                      int(h * (0.5 + 0.3 * np.cos(phase))))
            cv2.circle(img, centre, int((0.06 + 0.02 * k) * h), (60 * k + 40, 200 - 50 * k, 120),
                       -1)
        writer.write(np.clip(img + noise[t % 8], 0, 255).astype(np.uint8))
    writer.release()


# A child's peak RSS counts its parent's at the fork (Linux keeps the larger of the two across
# exec), so each process is started by this small launcher, not by the benchmark itself (which
# holds clips and OpenCV): it forks, execs, and prints the child's wall, CPU and peak RSS.
LAUNCH = """import os, sys, time
t0 = time.perf_counter()
pid = os.fork()
if pid == 0:
    fd = os.open(os.devnull, os.O_WRONLY)
    os.dup2(fd, 1)
    os.execv(sys.argv[1], sys.argv[1:])
_, status, use = os.wait4(pid, 0)
print(time.perf_counter() - t0, use.ru_utime + use.ru_stime, use.ru_maxrss,
      os.waitstatus_to_exitcode(status))"""


def measured(argv: list[str]) -> tuple[float, float, float]:
    """(wall s, CPU s, peak RSS MiB) of one process running ``argv``, its output dropped."""
    res = subprocess.run([sys.executable, "-c", LAUNCH, *argv], cwd=ROOT, capture_output=True,
                         text=True)
    wall, cpu, rss, rc = res.stdout.split()
    if int(rc) != 0:
        raise SystemExit(f"{' '.join(argv)} failed: {res.stderr.strip().splitlines()[-1:]}")
    return float(wall), float(cpu), int(rss) / 1024


def needed_mib(path: str) -> float:
    """What the analysis of ``path`` needs by the estimate the refusal uses."""
    with open_clip(path) as reader:
        head = reader.header
    fw, fh = FeatureMaker(head.width, head.height).size
    thumbs = 0 if (fw, fh) == (64, 48) else 64 * 48 * 3
    return sum(analysis_bytes(head.declared_frames, head, fw * fh * 3, thumbs, 0).values()) / 2**20


def option(argv: list[str], name: str) -> str | None:
    return argv[argv.index(name) + 1] if name in argv[:-1] else None


def clips_main(argv: list[str]) -> None:
    quick = "--quick" in argv
    sizes = [(768, 576)] if quick else [(768, 576), (1920, 1080)]
    counts = [300, 800] if quick else [300, 800, 3000]
    if option(argv, "--sizes"):
        sizes = [tuple(int(v) for v in s.split("x")) for s in option(argv, "--sizes").split(",")]
    if option(argv, "--frames"):
        counts = [int(v) for v in option(argv, "--frames").split(",")]
    py = sys.executable
    widths = (26, 24, 8, 8, 13, 12, 14)  # rows print as they are measured: a long run shows
    # its first clips at once

    def show(*row: str) -> None:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)), flush=True)

    show("clip", "process", "wall s", "CPU s", "peak RSS MiB", "CPU / floor", "RSS / baseline")
    with tempfile.TemporaryDirectory() as tmp:
        for w, h in sizes:
            for n in counts:
                path = os.path.join(tmp, f"{w}x{h}-{n}.mp4")
                make_clip(path, n, w, h)
                name = f"{n} x {w}x{h} ({os.path.getsize(path) / 2**20:.0f} MB)"
                floor = measured([py, "-c", DECODE, path])
                ours = measured([py, "-m", "installation.cli", "analyze", path, "--json"])
                base = measured([py, os.path.join("benchmarks", "paper_baseline.py"), path])
                for label, (wall, cpu, rss) in (("floor: decode alone", floor),
                                                ("installation analyze", ours),
                                                ("paper baseline (numpy)", base)):
                    show(name, label, f"{wall:.2f}", f"{cpu:.2f}", f"{rss:.0f}",
                         f"{cpu / floor[1]:.2f}x", f"{rss / base[2]:.2f}x")
                show(name, "estimate (clip_stream)", "", "", f"{needed_mib(path):.0f}", "", "")
                os.remove(path)
    held = counts[-1] * sizes[-1][0] * sizes[-1][1] * 3 / 2**20
    print(f"the largest clip's full-size frames: {held:,.0f} MiB (what holding it would cost)")


def main(argv: list[str]) -> None:
    if argv[:1] == ["--distance"]:
        distance_main(argv[1:])
    else:
        clips_main(argv)


if __name__ == "__main__":
    main(sys.argv[1:])
