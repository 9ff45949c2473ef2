"""How fast the gallery's portrait matte part catches up with a clip, on this machine.

    python benchmarks/portrait_mattes.py [--size WxH] [--frames N]

The part (``installation/runtime/parts/portrait_mattes.py``) is stepped here, in this thread, over
every frame of an ``--frames`` clip of the capture fixture (with stereo's outliers) at
``--size``: the clip's background first (frames spread through it), then one matted frame a
step. Printed: the seconds per matted frame (process CPU time, all threads, and wall time), the
floor measured in the same run (the same frames' soft matte alone, ``portrait_matte``: what no
preparation can skip) and the ratio, and how long the whole clip takes to catch up against
its own playing time at 30 fps. The drawing never waits for any of it; until a frame is ready
the gallery draws it as the torn mesh.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "fixtures")]

from capture.depth_frames import read_depth  # noqa: E402
from depth_clip import generate_depth_clip  # noqa: E402
from installation.depth.matte import portrait_matte  # noqa: E402
from installation.runtime.frames import FileFrames  # noqa: E402
from installation.runtime.parts.portrait_mattes import PortraitMattes  # noqa: E402


def timed(run) -> tuple[float, float]:
    cpu, wall = time.process_time(), time.perf_counter()
    run()
    return time.process_time() - cpu, time.perf_counter() - wall


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", default="640x360", help="the clip's size, WxH")
    parser.add_argument("--frames", type=int, default=12, help="the clip's frames")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.lower().split("x"))
    with tempfile.TemporaryDirectory() as tmp:
        clip = generate_depth_clip(tmp, frames=args.frames, size=size, seed=3, outliers=0.3)
        store = FileFrames(str(clip / "video.avi"))
        colours = [store.get(i) for i in range(args.frames)]
        depths = [read_depth(clip, i) for i in range(args.frames)]
        floor = timed(lambda: [portrait_matte(c, d) for c, d in zip(colours, depths)])
        part = PortraitMattes({"portrait": store}, size)
        part.show({"portrait"})
        background = timed(part.step)  # the background, then frame 0
        frames = timed(lambda: [part.step() for _ in range(args.frames - 1)])
        assert part.prepared == args.frames and not part.step()
        part.teardown()
        store.close()
    n = args.frames
    print(f"portrait matte part, {n} frames of {size[0]}x{size[1]} (fixture, outliers 0.3)")
    print(f"{'figure':<34}{'cpu s':>9}{'wall s':>9}")
    print(f"{'matted frame (part step)':<34}{frames[0] / (n - 1):>9.3f}{frames[1] / (n - 1):>9.3f}")
    print(f"{'floor: soft matte alone':<34}{floor[0] / n:>9.3f}{floor[1] / n:>9.3f}")
    print(f"{'ratio':<34}{frames[0] / (n - 1) / (floor[0] / n):>9.2f}"
          f"{frames[1] / (n - 1) / (floor[1] / n):>9.2f}")
    print(f"{'first step (background + frame 0)':<34}{background[0]:>9.3f}{background[1]:>9.3f}")
    total = background[1] + frames[1]
    print(f"caught up after {total:.2f} s wall for {n / 30:.2f} s of clip at 30 fps "
          f"({total / (n / 30):.1f}x its playing time)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
