"""The NDI output's cost to the show: frame rate with and without it, and its latency.

    python benchmarks/ndi.py [--frames N] [--repeat R]

For 1280x720 and 1920x1080 (one crossfading region, the renderer at the output's size) it
times the show's frame without an output (drawn, GL finished: what a window's frame costs
before its swap), with the NDI output (no receiver, then a cyndilib receiver on loopback
taking every frame), and with a plain synchronous readback. The floor of the output's added
time is the copy it cannot avoid: reading the frame's bytes out of GL and into the send
buffer (a ``read_into`` of the frame and one memcpy of it), timed in the same run. Then the
latency: frames paced at 30 fps, each a flat grey whose level names it, from ``write()`` to
the receiver holding that frame (the readback ring's one frame of delay included).
Each figure is the best of R alternating runs, to steady the numbers on a shared machine.
"""
from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from pathlib import Path

# benchmarks/render.py would shadow the render package: take this folder off the path
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
os.environ.setdefault("NDI_CONFIG_DIR", str(Path(__file__).parents[1] / "tests" / "ndi"))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

import render  # noqa: E402
from render.ndi import NdiOutput  # noqa: E402

SIZES = [(1280, 720), (1920, 1080)]
CLIP = 8


def textured(w: int, h: int, seed: int) -> np.ndarray:
    small = np.random.default_rng(seed).integers(0, 256, (h // 8, w // 8, 3), np.uint8)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def layer(i: int) -> list:
    return [render.RegionLayer(0, ("c", i % CLIP), ("c", (i + 3) % CLIP), 0.5)]


class Receiver:
    """A cyndilib receiver on loopback taking every frame on its own thread; ``on_frame``
    gets each frame's RGBX bytes."""

    def __init__(self, name: str, on_frame=None):
        from cyndilib.finder import Finder
        from cyndilib.receiver import Receiver as NdiReceiver
        from cyndilib.video_frame import VideoRecvFrame
        from cyndilib.wrapper.ndi_recv import RecvBandwidth, RecvColorFormat
        self.finder = Finder()
        self.finder.open()
        source = None
        for _ in range(100):
            self.finder.wait_for_sources(0.1)
            source = next((s for s in self.finder.get_source_names() if s.endswith(f"({name})")),
                          None)
            if source:
                break
        if source is None:
            raise SystemExit(f"no NDI source {name!r} found on loopback")
        self.receiver = NdiReceiver(color_format=RecvColorFormat.RGBX_RGBA,
                                    bandwidth=RecvBandwidth.highest)
        self.video = VideoRecvFrame()
        self.receiver.set_video_frame(self.video)
        self.receiver.set_source(self.finder.get_source(source))
        self.on_frame, self.count, self._stop = on_frame, 0, threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        from cyndilib.receiver import ReceiveFrameType
        data = None
        while not self._stop.is_set():
            if self.receiver.receive(ReceiveFrameType.recv_video, 50) & ReceiveFrameType.recv_video:
                if data is None or data.size != self.video.get_data_size():
                    data = np.empty(self.video.get_data_size(), np.uint8)
                self.video.fill_p_data(data)
                self.count += 1
                if self.on_frame is not None:
                    self.on_frame(data)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.receiver.disconnect()
        self.finder.close()


def frame_ms(renderer, frames: int, output=None, readback: bool = False) -> tuple[float, float]:
    """(ms per frame, ms of it in the output's write() or the readback: the main thread's)."""
    t0, inside = time.perf_counter(), 0.0
    for i in range(frames):
        renderer.draw(layer(i))
        renderer.ctx.finish()
        t1 = time.perf_counter()
        if output is not None:
            output.write(renderer)
        elif readback:
            renderer.read()
        renderer.ctx.finish()
        inside += time.perf_counter() - t1
    return 1e3 * (time.perf_counter() - t0) / frames, 1e3 * inside / frames


def copy_floor_ms(renderer, frames: int) -> float:
    """Reading the output's bytes out of GL and one memcpy of them: what any sender pays."""
    w, h = renderer.output_size
    out, dest = np.empty(w * h * 4, np.uint8), np.empty(w * h * 4, np.uint8)
    fbo = renderer.ctx.framebuffer(color_attachments=[renderer.output_texture])
    try:
        t0 = time.perf_counter()
        for _ in range(frames):
            fbo.read_into(out, components=4)
            np.copyto(dest, out)
        return 1e3 * (time.perf_counter() - t0) / frames
    finally:
        fbo.release()


def throughput(context, size, frames: int, repeat: int) -> list[tuple]:
    w, h = size
    clip = {("c", i): textured(w, h, i) for i in range(CLIP)}
    renderer = render.Renderer(context, size, size, frame_provider=lambda c, i: clip[c, i],
                               cache_bytes=CLIP * w * h * 4)
    name = f"vt-bench-{w}x{h}"
    ndi = NdiOutput(context, size, 30.0, name=name)
    inf = (float("inf"), float("inf"))
    best = {k: inf for k in ("alone", "ndi", "ndi+receiver", "read")}
    floor = float("inf")
    try:
        frame_ms(renderer, 3, ndi)
        for _ in range(repeat):
            best["alone"] = min(best["alone"], frame_ms(renderer, frames))
            best["ndi"] = min(best["ndi"], frame_ms(renderer, frames, ndi))
            best["read"] = min(best["read"], frame_ms(renderer, frames, readback=True))
            floor = min(floor, copy_floor_ms(renderer, frames))
        receiver = Receiver(name)
        try:
            for _ in range(repeat):
                best["ndi+receiver"] = min(best["ndi+receiver"], frame_ms(renderer, frames, ndi))
            received = receiver.count
        finally:
            receiver.close()
        sent, skipped = ndi.sent, ndi.skipped
    finally:
        ndi.close()
        renderer.release()
    label, alone = f"{w}x{h}", best["alone"][0]
    return [(f"{label} show alone (draw, GL finished)", alone, None, None),
            (f"{label} + NDI output, no receiver", *best["ndi"], floor),
            (f"{label} + NDI output, receiver on loopback", *best["ndi+receiver"], floor),
            (f"{label} + synchronous readback (reference)", *best["read"], floor),
            (f"{label} NDI frames sent {sent}, skipped {skipped}, received {received}", None,
             None, None)]


def latency(context, size, seconds: float) -> tuple[float, float, int]:
    """Median and 90th percentile ms from write() to the receiver holding that frame, at 30 fps."""
    w, h = size
    levels = [32 + 24 * k for k in range(CLIP)]  # frame k is flat grey levels[k]
    clip = {("c", k): np.full((h, w, 3), levels[k], np.uint8) for k in range(CLIP)}
    renderer = render.Renderer(context, size, size, frame_provider=lambda c, i: clip[c, i],
                               cache_bytes=CLIP * w * h * 4)
    name = f"vt-latency-{w}x{h}"
    ndi = NdiOutput(context, size, 30.0, name=name)
    written: dict[int, float] = {}
    delays: list[float] = []

    def arrived(data: np.ndarray) -> None:
        level = int(data[: 64 * 4 : 4].mean())
        k = int(np.argmin([abs(level - v) for v in levels]))
        when = written.pop(k, None)
        if when is not None:
            delays.append(time.perf_counter() - when)

    receiver = Receiver(name, arrived)
    pacer = render.FramePacer(30.0, time.perf_counter)
    try:
        for i in range(int(seconds * 30)):
            pacer.wait()
            renderer.draw([render.RegionLayer(0, ("c", i % CLIP))])
            written[i % CLIP] = time.perf_counter()
            ndi.write(renderer)
    finally:
        receiver.close()
        ndi.close()
        renderer.release()
    d = np.array(delays) * 1e3
    return float(np.median(d)), float(np.percentile(d, 90)), len(d)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=30, help="frames per timed run")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per figure (best)")
    parser.add_argument("--seconds", type=float, default=5.0, help="of the latency run")
    args = parser.parse_args()
    with render.create_context(headless=True) as context:
        print(f"GL renderer: {context.renderer_name}")
        print("frame: ms per frame (draw, output, GL finished); fps = 1000 / frame. write: ms of"
              " it on the show's thread in the output's write() (or the readback); floor: the\n"
              "frame's bytes read out of GL and copied once. What the frame adds beyond write is"
              " the encoder's threads taking this machine's CPU cores from llvmpipe.")
        print(f"{'figure':52} {'fps':>6} {'frame':>7} {'write':>7} {'floor':>7} {'ratio':>6}")
        for size in SIZES:
            for label, frame, inside, floor in throughput(context, size, args.frames,
                                                          args.repeat):
                if frame is None:
                    print(label)
                    continue
                tail = (f"{inside:7.2f} {floor:7.2f} {inside / floor:6.2f}" if floor else "")
                print(f"{label:52} {1e3 / frame:6.1f} {frame:7.2f} {tail}")
        for size in SIZES:
            median, p90, n = latency(context, size, args.seconds)
            print(f"{size[0]}x{size[1]} latency write() -> received at 30 fps: median "
                  f"{median:.1f} ms, 90th percentile {p90:.1f} ms ({n} frames; the ring's one "
                  f"frame of delay is 33.3 ms of it)")


if __name__ == "__main__":
    main()
