"""The 3D portrait's render rate at 1080p against the flat composite of the same texture, the
depth matte's time per frame, on this machine (llvmpipe here), all in the same run; and how the
portrait holds up off-axis, the torn depth mesh (the old code path, ``--outline depth``) beside
the matted portrait (the default).

    python benchmarks/portrait.py [--frames N] [--size WxH] [--sheet PNG]

The clip is the capture fixture (fixtures/depth_clip.py) at ``--size``, drawn into 1920x1080.
The portrait's figures: a crossfade (two colour and depth frames) and a cut, with the meshes
prepared once (what a texture's revisited frames cost) and prepared every frame (a new source
frame each output frame, the CPU's part included); each against the project's flat renderer
drawing the same frames into the same output, in alternating runs, best of a few. The matte's
floor is the same matte with the colour refinement left out (the depth trimap's own cost), so
the ratio is what deciding the edges by colour costs.

Off-axis, at yaw -30, -15, 0, 15 and 30 degrees, on frame 2 of a 6-frame clip of the fixture
(the new path's plate also takes the wall from the other 5), as it was and with stereo's
outliers (``outliers=0.3``: flying pixels along the edge, speckle): the outline's raggedness
(perimeter squared over area against the matte's at the front view; 1 is the matte's own),
detached specks and the share of hard black (``installation/depth/portrait_measures.py``), for
the old path and the new, and the new path's mesh preparation against the old one's.
``--sheet`` writes the contact sheet of those views: a row per path and per clip.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "fixtures")]

import cv2  # noqa: E402
import numpy as np  # noqa: E402

import render  # noqa: E402
from capture import load_clip  # noqa: E402
from capture.depth_frames import read_depth  # noqa: E402
from depth_clip import generate_depth_clip  # noqa: E402
from installation.depth import matte  # noqa: E402
from installation.depth import portrait_measures as measures  # noqa: E402
from installation.depth.background import clip_background  # noqa: E402
from installation.depth.box import subject_range  # noqa: E402
from render.portrait_mesh import PortraitRenderer  # noqa: E402

OUTPUT = (1920, 1080)
YAWS = (-30, -15, 0, 15, 30)
OUTLIERS = (0.0, 0.3)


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


def offaxis(context, size: tuple[int, int], outliers: float):
    """(rows of measures per yaw, old and new; ms to prepare a frame, old and new; the views
    drawn, old row and new row) on one frame of the fixture."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = generate_depth_clip(tmp, frames=6, size=size, seed=1, outliers=outliers)
        colours = load_clip(str(folder / "video.avi")).frames
        depths = [read_depth(folder, i) for i in range(len(colours))]
    colour, depth = colours[2], depths[2]
    alpha = matte.portrait_matte(colour, depth)
    flat = measures.painted(alpha)
    box = subject_range(depth)
    pivot = (box[0] + box[1]) / 2
    portrait = PortraitRenderer(context, size, size, pivot_mm=pivot)
    behind = clip_background(zip(colours, depths), pivot)
    paths = {"old": lambda c: portrait.prepare(depth),
             "new": lambda c: portrait.prepare(depth, alpha, c)}
    # the painted picture's plate must not take the real one's colour from behind: none there
    backgrounds = {"old": (None,), "new": behind}
    try:
        cost, figures, views = {}, {}, {}
        for name, prepare in paths.items():
            portrait.set_behind(*backgrounds[name])
            cost[name] = np.inf
            for _ in range(3):  # best of three
                t0 = time.perf_counter()
                mesh = prepare(colour)
                cost[name] = min(cost[name], 1e3 * (time.perf_counter() - t0))
            portrait.set_behind(None)
            mesh_painted = prepare(flat)
            for yaw in YAWS:
                portrait.draw(colour, mesh, view=(yaw, 0.0))
                views[name, yaw] = drawn = portrait.read()
                portrait.draw(flat, mesh_painted, view=(yaw, 0.0))
                figures[name, yaw] = measures.view_measures(portrait.read(), drawn, alpha)
    finally:
        portrait.release()
    return figures, cost, views


def offaxis_table(context, size: tuple[int, int], sheet: str | None) -> None:
    print(f"\noff-axis on the fixture at {size[0]}x{size[1]} (frame 2, seed 1): old = the torn "
          "depth mesh (--outline depth), new = the matted portrait (--outline matte)")
    print(f"{'outliers':>8} {'yaw':>4}  {'raggedness old':>14} {'new':>5}  {'specks old':>10} "
          f"{'new':>4}  {'black old':>9} {'new':>5}")
    rows = []
    for outliers in OUTLIERS:
        figures, cost, views = offaxis(context, size, outliers)
        for yaw in YAWS:
            old, new = figures["old", yaw], figures["new", yaw]
            print(f"{outliers:8.1f} {yaw:4d}  {old['raggedness']:14.2f} {new['raggedness']:5.2f}"
                  f"  {old['specks']:10d} {new['specks']:4d}  {old['black']:9.1%} "
                  f"{new['black']:5.1%}")
        print(f"{outliers:8.1f} mesh preparation per source frame: new {cost['new']:.1f} ms, "
              f"floor (old) {cost['old']:.1f} ms, ratio {cost['new'] / cost['old']:.1f}")
        for name in ("old", "new"):
            tiles = []
            for yaw in YAWS:
                tile = views[name, yaw].copy()
                cv2.putText(tile, f"{name} yaw {yaw:+d} outliers {outliers}", (8, 24),
                            cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2, cv2.LINE_AA)
                tiles.append(tile)
            rows.append(np.hstack(tiles))
    if sheet:
        cv2.imwrite(sheet, np.vstack(rows))
        print(f"wrote the contact sheet to {sheet}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20, help="frames per timed run")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per figure (best)")
    parser.add_argument("--size", default="640x360", help="the clip's size, WxH")
    parser.add_argument("--sheet", default=None, metavar="PNG",
                        help="write the off-axis views, old and new, as a contact sheet")
    parser.add_argument("--offaxis-only", action="store_true",
                        help="only the off-axis measures (no timing)")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    with tempfile.TemporaryDirectory() as tmp:
        folder = generate_depth_clip(tmp, frames=12, size=size, seed=1)
        colours = list(load_clip(str(folder / "video.avi")).frames)
        depths = [read_depth(folder, i) for i in range(len(colours))]
    with render.create_context(headless=True, size=OUTPUT) as context:
        print(f"GL renderer: {context.renderer_name}; clip {size[0]}x{size[1]} drawn at "
              f"{OUTPUT[0]}x{OUTPUT[1]}")
        if not args.offaxis_only:
            rows = render_rows(context, colours, depths, args.frames, args.repeat)
            rows += matte_rows(colours, depths, args.repeat)
            width = max(len(r[0]) for r in rows)
            print(f"{'figure':<{width}}  {'value':>8}  {'floor':>8}  {'ratio':>5}")
            for name, value, floor, ratio in rows:
                tail = f"  {floor:8.1f}  {ratio:5.2f}" if floor is not None else ""
                print(f"{name:<{width}}  {value:8.1f}{tail}")
        offaxis_table(context, size, args.sheet)


if __name__ == "__main__":
    main()
