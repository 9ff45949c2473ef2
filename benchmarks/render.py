"""Renderer speed on this machine's GL (llvmpipe here) against a floor measured in the same run.

    python benchmarks/render.py [--frames N]

For 1280x720 and 1920x1080 (source = output: one pass) and 1280x720 shown at 1920x1080 (both
passes) it times one crossfading region and four crossfading regions (feathered quadrants),
each with and without readback, plus a morph.
The floor of each figure is a second renderer whose pass-1 shader is render/shaders/floor.frag.glsl:
the same texture reads (mask, frames, flow), the same tiles, blending and readback, no blend
arithmetic. Real and floor runs alternate and each figure is the best of a few, to steady the
numbers on a shared machine. Also: upload time per frame (BGR ->
RGBA8 in the cache, against a direct RGB8 upload) and the DIS flow time per morph pair.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

# This file is called render.py: take its folder off the path so "import render" is the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import cv2  # noqa: E402
import numpy as np  # noqa: E402

import render  # noqa: E402

CASES = [((1280, 720), (1280, 720)), ((1920, 1080), (1920, 1080)), ((1280, 720), (1920, 1080))]
CLIP_FRAMES = 8


def textured(w: int, h: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 256, (h // 8, w // 8, 3), np.uint8)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def quadrant_masks(w: int, h: int) -> list[np.ndarray]:
    masks = []
    for y0, x0 in ((0, 0), (0, w // 2), (h // 2, 0), (h // 2, w // 2)):
        m = np.zeros((h, w), np.float32)
        m[y0:y0 + h // 2, x0:x0 + w // 2] = 1.0
        masks.append(m)
    return masks


MORPH_PAIR = (("c", 0), ("c", 3))  # the jump every morph frame warps along (one DIS flow)


def layers(frame: int, regions: int, transition: str = "crossfade") -> list[render.RegionLayer]:
    return [render.RegionLayer(r, ("c", (frame + r) % CLIP_FRAMES),
                               ("c", (frame + r + 3) % CLIP_FRAMES),
                               0.25 + 0.5 * ((frame + r) % 5) / 4, transition,
                               MORPH_PAIR if transition == "morph" else None)
            for r in range(regions)]


def frame_rate(renderer: render.Renderer, regions: int, transition: str, readback: bool,
               frames: int) -> float:
    """Frames per second drawing ``frames`` frames (GL finished, or read back, each frame)."""
    t0 = time.perf_counter()
    for i in range(frames):
        renderer.draw(layers(i, regions, transition))
        renderer.read() if readback else renderer.ctx.finish()
    return frames / (time.perf_counter() - t0)


def best_of(renderers, repeat: int, **figure) -> list[float]:
    """Best frame rate of each renderer over ``repeat`` alternating runs (after a warm-up)."""
    best = [0.0] * len(renderers)
    for r in renderers:
        frame_rate(r, **{**figure, "frames": 3})
    for _ in range(repeat):
        for k, r in enumerate(renderers):
            best[k] = max(best[k], frame_rate(r, **figure))
    return best


def upload_ms(context, size, frames: list[np.ndarray]) -> tuple[float, float]:
    """Milliseconds per frame: cache upload (BGR -> RGBA8) and a direct RGB8 texture write."""
    cache = render.FrameCache(context.ctx, size, cache_bytes=len(frames) * size[0] * size[1] * 4)
    rgb = context.ctx.texture(size, 3)
    try:
        t0 = time.perf_counter()
        for i, image in enumerate(frames):
            cache.upload(("u", i), image)
        context.ctx.finish()
        t1 = time.perf_counter()
        for image in frames:
            rgb.write(image)
        context.ctx.finish()
        t2 = time.perf_counter()
    finally:
        cache.release()
        rgb.release()
    return 1e3 * (t1 - t0) / len(frames), 1e3 * (t2 - t1) / len(frames)


FIGURES = [(1, "crossfade", False), (1, "crossfade", True), (4, "crossfade", False),
           (4, "crossfade", True), (1, "morph", False)]  # (regions, transition, readback)


def run_case(context, source, output, frames: int, repeat: int, rows: list, notes: list) -> None:
    """Time every figure for one (source, output) size against its floor."""
    w, h = source
    label = f"{w}x{h}" + (f"->{output[0]}x{output[1]}" if output != source else "")
    clip = {("c", i): textured(w, h, i) for i in range(CLIP_FRAMES)}
    pair = [render.Renderer(context, source, output, shader=shader,
                            frame_provider=lambda c, i: clip[c, i],
                            cache_bytes=CLIP_FRAMES * w * h * 4)
            for shader in ("composite.frag.glsl", "floor.frag.glsl")]
    try:
        for regions, transition, readback in FIGURES:
            masks = quadrant_masks(w, h) if regions == 4 else [np.ones((h, w), np.float32)]
            for r in pair:
                r.set_regions(masks, feather_px=16)
            if transition == "morph":
                t0 = time.perf_counter()
                pair[0].flows.texture(MORPH_PAIR, lambda: (clip["c", 0], clip["c", 3]))
                notes.append(f"{label} DIS flow per morph pair (medium, at 1/2 size): "
                             f"{1e3 * (time.perf_counter() - t0):.1f} ms")
            real, floor = best_of(pair, repeat, regions=regions, transition=transition,
                                  readback=readback, frames=frames)
            rows.append((f"{label} {regions} region{'s' * (regions > 1)} {transition}"
                         f"{' + readback' if readback else ''}", real, floor))
    finally:
        for r in pair:
            r.release()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=30, help="frames per timed run")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per figure (best)")
    args = parser.parse_args()
    rows, notes = [], []
    with render.create_context(headless=True) as context:
        notes.append(f"GL renderer: {context.renderer_name}")
        for source, output in CASES:
            run_case(context, source, output, args.frames, args.repeat, rows, notes)
        for size in sorted({source for source, _ in CASES}):
            fresh = [textured(*size, 100 + i) for i in range(16)]
            rgba_ms, rgb_ms = upload_ms(context, size, fresh)
            notes.append(f"{size[0]}x{size[1]} upload per frame: {rgba_ms:.2f} ms BGR->RGBA8 "
                         f"into the cache (RGB8 direct: {rgb_ms:.2f} ms, {rgb_ms / rgba_ms:.1f}x)")
    width = max(len(r[0]) for r in rows)
    print(f"{'figure':<{width}}  {'fps':>7}  {'floor':>7}  {'ratio':>5}")
    for name, value, base in rows:
        print(f"{name:<{width}}  {value:7.1f}  {base:7.1f}  {value / base:5.2f}")
    print()
    print("\n".join(notes))


if __name__ == "__main__":
    main()
