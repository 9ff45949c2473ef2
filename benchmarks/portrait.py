"""The 3D portrait's render rate at 1080p against the flat composite of the same texture, and
the depth matte's time per frame, on this machine (llvmpipe here), all in the same run.

    python benchmarks/portrait.py [--frames N] [--size WxH]

The clip is the capture fixture (fixtures/depth_clip.py) at ``--size``, drawn into 1920x1080.
The portrait's figures: a crossfade (two colour and depth frames) and a cut, with the meshes
prepared once (what a texture's revisited frames cost) and prepared every frame (a new source
frame each output frame, the CPU's part included); each against the project's flat renderer
drawing the same frames into the same output, in alternating runs, best of a few. The matte's
floor is the same matte with the colour refinement left out (the depth trimap's own cost), so
the ratio is what deciding the edges by colour costs.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "fixtures")]

import numpy as np  # noqa: E402

import render  # noqa: E402
from capture import load_clip  # noqa: E402
from capture.depth_frames import read_depth  # noqa: E402
from depth_clip import generate_depth_clip  # noqa: E402
from installation.depth import matte  # noqa: E402
from render.portrait_mesh import PortraitRenderer  # noqa: E402

OUTPUT = (1920, 1080)


def best_fps(runs, frames: int, repeat: int) -> list[float]:
    """Best frames per second of each ``run(i)`` over ``repeat`` alternating timed runs."""
    best = [0.0] * len(runs)
    for run in runs:  # warm-up: shaders compiled, caches filled
        for i in range(3):
            run(i)
    for _ in range(repeat):
        for k, run in enumerate(runs):
            t0 = time.perf_counter()
            for i in range(frames):
                run(i)
            best[k] = max(best[k], frames / (time.perf_counter() - t0))
    return best


def render_rows(context, colours, depths, frames: int, repeat: int) -> list[tuple]:
    h, w = colours[0].shape[:2]
    n = len(colours)
    flat = render.Renderer(context, (w, h), OUTPUT, frame_provider=lambda c, i: colours[i],
                           cache_bytes=(n + 1) * w * h * 4)
    portrait = PortraitRenderer(context, (w, h), OUTPUT)
    try:
        meshes = [portrait.prepare(d) for d in depths]

        def flat_draw(fade: bool):
            def draw(i: int) -> None:
                a, b = i % n, (i + 3) % n
                flat.draw([render.RegionLayer(0, ("c", a), ("c", b) if fade else None,
                                              0.5 if fade else 0.0)])
                context.ctx.finish()
            return draw

        def portrait_draw(fade: bool, prepared: bool):
            def mesh(k: int):
                return meshes[k] if prepared else portrait.prepare(depths[k])

            def draw(i: int) -> None:
                a, b = i % n, (i + 3) % n
                portrait.draw(colours[a], mesh(a), colours[b] if fade else None,
                              mesh(b) if fade else None, 0.5 if fade else 0.0, view=(8.0, 3.0))
                context.ctx.finish()
            return draw

        rows = []
        for fade in (False, True):
            kind = "crossfade" if fade else "cut"
            for prepared in (True, False):
                real, floor = best_fps([portrait_draw(fade, prepared), flat_draw(fade)], frames,
                                       repeat)
                rows.append((f"portrait {kind}, mesh {'kept' if prepared else 'made each frame'}"
                             f" (fps; floor: flat {kind})", real, floor, real / floor))
        t0 = time.perf_counter()
        for d in depths:
            portrait.prepare(d)
        rows.append(("mesh preparation per source frame (ms, CPU)",
                     1e3 * (time.perf_counter() - t0) / n, None, None))
    finally:
        portrait.release()
        flat.release()
    return rows


def matte_rows(colours, depths, repeat: int) -> list[tuple]:
    """ms per frame of the whole matte, and of the matte without the colour refinement."""
    def timed(fn) -> float:
        best = np.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - t0)
        return 1e3 * best / len(colours)

    full = timed(lambda: matte.depth_mattes(colours, depths))
    refine = matte.refine
    matte.refine = lambda colour, trimap: np.where(trimap % 2 == 1, 255, 0).astype(np.uint8)
    try:
        depth_only = timed(lambda: matte.depth_mattes(colours, depths))
    finally:
        matte.refine = refine
    return [("depth matte per frame (ms; floor: without the colour refinement)", full,
             depth_only, full / depth_only)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20, help="frames per timed run")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per figure (best)")
    parser.add_argument("--size", default="640x360", help="the clip's size, WxH")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    with tempfile.TemporaryDirectory() as tmp:
        folder = generate_depth_clip(tmp, frames=12, size=size, seed=1)
        colours = list(load_clip(str(folder / "video.avi")).frames)
        depths = [read_depth(folder, i) for i in range(len(colours))]
    with render.create_context(headless=True, size=OUTPUT) as context:
        print(f"GL renderer: {context.renderer_name}; clip {size[0]}x{size[1]} drawn at "
              f"{OUTPUT[0]}x{OUTPUT[1]}")
        rows = render_rows(context, colours, depths, args.frames, args.repeat)
    rows += matte_rows(colours, depths, args.repeat)
    width = max(len(r[0]) for r in rows)
    print(f"{'figure':<{width}}  {'value':>8}  {'floor':>8}  {'ratio':>5}")
    for name, value, floor, ratio in rows:
        tail = f"  {floor:8.1f}  {ratio:5.2f}" if floor is not None else ""
        print(f"{name:<{width}}  {value:8.1f}{tail}")


if __name__ == "__main__":
    main()
