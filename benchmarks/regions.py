"""Region textures: per-region analysis time against the global analysis of the same clip, and
render frames per second with 1, 4 and 8 regions at 1080p.

    python benchmarks/regions.py

Analysis runs on the two-pendulum fixture (2 regions) and on the real tree clip
(fixtures/real/tree.avi); the global analysis of the same clip is printed beside it for
comparison (it has no floor: nothing bounds what analysing regions must cost from below). Rendering
draws 1, 4 or 8 feathered regions of a 1920x1080 source, each crossfading, as the runtime does,
without readback; the floor is one full-picture region (the cost of drawing the picture once at
all).

Live regions: the gallery records a 12 s visitor clip of the two-pendulum fixture with
``texture.regions = "auto"``, and the figure is the time from the recording's start to the first
frame that plays it region by region (tests/test_runtime_regions.py asserts that it does, not
how soon: that depends on the machine). Floor: ``LiveClip.REGION_SECONDS``, the video the
region search waits for; a figure past the 12 s means the regions only came after the recording.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[0] = str(ROOT)  # this folder holds render.py, which would shadow the package

import render  # noqa: E402
from capture import load_clip  # noqa: E402
from installation.regions.detect import find_regions  # noqa: E402
from installation.regions.textures import analyze_regions  # noqa: E402
from installation.texture.analysis import TextureParams, analyze_features  # noqa: E402
from installation.texture.features import frame_features  # noqa: E402


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def analysis_rows(path: Path) -> list[tuple[str, str, str, str]]:
    frames = load_clip(str(path)).frames
    params = TextureParams()
    _, whole = timed(lambda: analyze_features(frame_features(frames), params))
    regions, find = timed(lambda: find_regions(frames))
    _, per = timed(lambda: analyze_regions(frames, regions, params))
    # the global analysis is another product (one texture for the whole picture), not a
    # bound on the per-region one: it is shown beside it, not as its floor
    return [(f"{path.name}: {len(regions)} regions found", f"{find * 1e3:.0f} ms", "", ""),
            (f"{path.name}: per-region analysis", f"{per * 1e3:.0f} ms", "",
             f"{per / whole:.2f}x global"),
            (f"{path.name}: global analysis (comparison)", f"{whole * 1e3:.0f} ms", "", "")]


def region_masks(count: int, w: int, h: int) -> list[np.ndarray]:
    masks = [np.ones((h, w), np.float32)]
    cols = int(np.ceil(np.sqrt(count)))
    rows = int(np.ceil(count / cols))
    for k in range(count):
        m = np.zeros((h, w), np.float32)
        r, c = divmod(k, cols)
        m[r * h // rows + 20:(r + 1) * h // rows - 20,
          c * w // cols + 20:(c + 1) * w // cols - 20] = 1
        masks.append(m)
    return masks


def render_fps(count: int, seconds: float = 3.0) -> float:
    w, h = 1920, 1080
    frames = [np.full((h, w, 3), 40 * k, np.uint8) for k in range(4)]
    with render.create_context(headless=True, size=(w, h)) as ctx, \
            render.Renderer(ctx, source_size=(w, h), output_size=(w, h),
                            frame_provider=lambda c, i: frames[i]) as r:
        if count:
            r.set_regions(region_masks(count, w, h), feather_px=8)
        layers = [render.RegionLayer(k, ("c", k % 4), ("c", (k + 1) % 4), 0.5)
                  for k in range(count + 1 if count else 1)]
        r.draw(layers)
        r.ctx.finish()
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            r.draw(layers)
            r.ctx.finish()  # as a swap would: the frame is really drawn before the next
            n += 1
        r.ctx.finish()
        return n / (time.perf_counter() - t0)


def live_region_delay(seconds: float = 12.0) -> float | None:
    """Seconds from a recording's start to its first frame played region by region."""
    from installation.runtime.config import parse_config
    from installation.runtime.gallery import Gallery
    clip = ROOT / "fixtures" / "clips" / "two_pendulums.avi"
    started: list[float] = []
    first: list[float] = []

    def on_frame(g):
        now = time.monotonic()
        if g.parts.camera.recording and not started:
            started.append(now)
        show = g.show
        if (show is not None and show.clip_id.startswith("live-") and show.region_ids
                and started and not first):
            first.append(now)
    with tempfile.TemporaryDirectory() as tmp:
        cfg = parse_config(f"""
[camera]
source = "replay:{clip}"
[library]
store = "{Path(tmp) / 'library'}"
[recording]
seconds = {seconds}
trigger = "motion"
motion_threshold = 0.005
cooldown_seconds = 600
[texture]
regions = "auto"
[display]
output = "headless"
size = [160, 120]
[controller]
device = "none"
[status]
listen = "127.0.0.1:0"
""", "<benchmark>")
        Gallery(cfg, seconds=seconds + 2.0, on_frame=on_frame).run()
    return first[0] - started[0] if first else None


def main() -> None:
    rows = [("figure", "measured", "floor", "ratio")]
    from installation.runtime.parts.live_clip import LiveClip
    delay, floor = live_region_delay(), LiveClip.REGION_SECONDS
    rows.append(("live regions: recording start to first region frame",
                 f"{delay:.1f} s" if delay is not None else "never", f"{floor:.1f} s",
                 f"{delay / floor:.1f}x" if delay is not None else ""))
    rows += analysis_rows(ROOT / "fixtures" / "clips" / "two_pendulums.avi")
    rows += analysis_rows(ROOT / "fixtures" / "real" / "tree.avi")
    floor = render_fps(0)
    for count in (1, 4, 8):
        fps = render_fps(count)
        rows.append((f"1080p render, {count} regions + background", f"{fps:.0f} fps",
                     f"{floor:.0f} fps (one region)", f"{fps / floor:.2f}"))
    widths = [max(len(r[k]) for r in rows) for k in range(4)]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))


if __name__ == "__main__":
    main()
