"""The gallery's sprite pond: what a visitor's clip costs the analysis part, and what the pond
costs each output frame.

    python benchmarks/gallery_sprites.py [--quick]

Analysis: a 10 s fish clip (fixtures/sprite_clip.py, 480x360, 300 frames) as the part gets a
finished recording: decode, background matte, sprites (mirrored), 16-direction tables; its
floor is decoding the clip alone. Per frame, at 1920x1080: the gallery's picture (one texture
layer) with the pond of 1 and 6 sprites drawn over its output texture, against the picture
plus one full-frame copy of it (the least any layer drawn over it costs without touching the
renderer's own output); and the same pond fed by reading the picture back and uploading it
(what a background image would cost), to show what drawing over the texture saves. The picture
alone is a row too. Every figure waits for the GPU
(``finish``), none reads the result back.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[0] = str(ROOT)  # this folder holds render.py, which would shadow the package
sys.path.insert(1, str(ROOT / "fixtures"))

import sprite_clip  # noqa: E402
from capture import ClipInfo  # noqa: E402
from capture.partial import VIDEO  # noqa: E402
from installation.runtime.config import SpritesSection  # noqa: E402
from installation.runtime.parts.prepare import decode_small  # noqa: E402
from installation.runtime.parts.sprite_pond import PondLayer, analyze_clip  # noqa: E402

HD = (1920, 1080)
SPEC = sprite_clip.SpriteClipSpec(size=(480, 360), frames=300, body=(40, 14), seed=7)


def timed(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def analysis_row(folder: Path, rows: list, repeat: int):
    sprite_clip.write_sprite_clip(folder, SPEC).rename(folder / VIDEO)
    info = ClipInfo(name="fish", folder=str(folder), source="bench", width=SPEC.size[0],
                    height=SPEC.size[1], fps=sprite_clip.FPS, frames=SPEC.frames,
                    timestamps=(), created="", recovered=False, size_bytes=0)
    cfg = SpritesSection(enabled=True)
    result = []
    took = timed(lambda: result.append(analyze_clip(info, cfg, SPEC.size[0], lambda: None)),
                 repeat)
    floor = timed(lambda: decode_small(info.video, SPEC.size[0]), repeat)
    rows.append(("analysis of a 10 s 480x360 clip (mirrored, 16 directions), s", took, floor,
                 "decoding it, s"))
    return info, cfg


def frame_rows(info, cfg, rows: list, frames: int) -> None:
    import render
    rng = np.random.default_rng(0)
    picture = sprite_clip.background(HD, rng)
    with render.create_context(headless=True, size=HD) as context:
        with render.Renderer(context, HD, HD, frame_provider=lambda c, i: picture) as flat:
            layer = [render.RegionLayer(0, ("other", 0), None, 0.0, "cut")]
            show = SimpleNamespace(clip_id="other")

            def per_frame(draw) -> float:
                draw()
                context.ctx.finish()
                t0 = time.perf_counter()
                for _ in range(frames):
                    draw()
                context.ctx.finish()
                return (time.perf_counter() - t0) / frames * 1e3

            alone = per_frame(lambda: flat.draw(layer))
            rows.append(("the picture alone (one texture layer), ms/frame", alone, alone,
                         "itself"))
            floor = copy_floor(context, flat, layer, per_frame)
            for count in (1, 6):
                pond_cfg = cfg.model_copy(update={"capacity": count})
                with PondLayer(pond_cfg, HD).start(context, SPEC.size[0]) as pond:
                    for _ in range(count):
                        pond.recorded(info)
                    while pond.part.step():
                        pass

                    def over_texture():
                        flat.draw(layer)
                        pond.frame(flat, (1.0, 0.0), show)

                    def read_back():
                        flat.draw(layer)
                        pond.canvas.over_still(flat.read())
                        pond.frame(flat, (1.0, 0.0), None)

                    rows.append((f"picture + pond of {count} over its texture, ms/frame",
                                 per_frame(over_texture), floor, "picture + one 1080p copy"))
                    rows.append((f"picture + pond of {count} via read-back + upload, ms/frame",
                                 per_frame(read_back), floor, "picture + one 1080p copy"))


def copy_floor(context, flat, layer, per_frame) -> float:
    """The picture and one full-frame copy of it into another framebuffer: drawing anything
    over the picture without touching the renderer's own output costs at least this."""
    from render.blit import Blit
    from render.geometry import place
    ctx = context.ctx
    target = ctx.texture(HD, 4)
    fbo = ctx.framebuffer(color_attachments=[target])
    blit = Blit(ctx)
    try:
        def draw():
            flat.draw(layer)
            blit.draw(flat.output_texture, fbo, place(HD, HD))
        return per_frame(draw)
    finally:
        ctx.detect_framebuffer(0).use()  # never leave a deleted framebuffer bound
        for obj in (blit, fbo, target):
            obj.release()


def main() -> None:
    import tempfile
    quick = "--quick" in sys.argv
    rows: list = []
    with tempfile.TemporaryDirectory() as tmp:
        info, cfg = analysis_row(Path(tmp) / "fish", rows, 1 if quick else 2)
        frame_rows(info, cfg, rows, 20 if quick else 60)
    width = max(len(r[0]) for r in rows)
    print(f"{'figure':<{width}}  {'value':>9}  {'floor':>9}  {'ratio':>6}  floor is")
    for name, value, floor, what in rows:
        print(f"{name:<{width}}  {value:9.3f}  {floor:9.3f}  {value / floor:6.2f}  {what}")


if __name__ == "__main__":
    main()
