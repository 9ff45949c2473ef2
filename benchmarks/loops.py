"""How fast a clip is looped per pixel (issue 30: a 5 s 720p clip in 10 s on 2 cores).

    python benchmarks/loops.py [--size WxH] [--frames N] [--play N]

The three-motion fixture (``fixtures/periodic_clip.py``, periods 23, 37, 50 over a still
background) resized to ``--size``, ``--frames`` long. Printed, each as process CPU and wall
seconds: the solve (candidate periods, labels, alpha-expansion) against its floor in the same
run (reading every pixel once into the coarse grid, ``coarse_clip``), and playback per frame
(numpy, ``loop_frames``) against a frame copy; then the whole pass (solve + every frame of the
loop) against the clip's own playing time at 25 fps.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "fixtures")]

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from installation.loops.periods import coarse_clip  # noqa: E402
from installation.loops.play import loop_frames  # noqa: E402
from installation.loops.solve import solve_loop  # noqa: E402
from periodic_clip import three_motions  # noqa: E402


def timed(run) -> tuple[float, float, object]:
    cpu, wall = time.process_time(), time.perf_counter()
    out = run()
    return time.process_time() - cpu, time.perf_counter() - wall, out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", default="1280x720", help="the clip's size, WxH")
    parser.add_argument("--frames", type=int, default=125, help="clip frames (5 s at 25 fps)")
    parser.add_argument("--play", type=int, default=50, help="output frames timed")
    args = parser.parse_args()
    cols, rows = (int(v) for v in args.size.split("x"))
    small = three_motions(frames=args.frames)
    frames = np.stack([cv2.resize(f, (cols, rows), interpolation=cv2.INTER_LINEAR)
                       for f in small])
    floor_cpu, floor_wall, _ = timed(lambda: coarse_clip(frames))
    cpu, wall, plan = timed(lambda: solve_loop(frames))
    it = loop_frames(frames, plan)
    play_cpu, play_wall, _ = timed(lambda: [next(it) for _ in range(args.play)])
    copy_cpu, copy_wall, _ = timed(lambda: [frames[k % len(frames)].copy()
                                            for k in range(args.play)])
    length = plan.labels.length
    per = play_wall / args.play
    print(f"{args.size}, {args.frames} frames; loop {length} frames, "
          f"{plan.moving_share():.0%} moving")
    print(f"{'figure':<28}{'CPU s':>10}{'wall s':>10}{'floor wall':>12}{'ratio':>8}")
    print(f"{'solve':<28}{cpu:>10.2f}{wall:>10.2f}{floor_wall:>12.2f}"
          f"{wall / floor_wall:>8.1f}")
    print(f"{'playback, per frame':<28}{play_cpu / args.play:>10.4f}{per:>10.4f}"
          f"{copy_wall / args.play:>12.4f}{per / (copy_wall / args.play):>8.1f}")
    total = wall + per * length
    print(f"{'solve + the whole loop':<28}{'':>10}{total:>10.1f}"
          f"{args.frames / 25:>12.1f}{total / (args.frames / 25):>8.1f}  (floor: the clip's "
          "playing time)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
