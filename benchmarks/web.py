"""What the technician's page costs the picture, and how fast an action answers.

* preview: the main loop's cost of handing one preview picture to the board (read the output
  back; the server scales and encodes it) at a 1920x1080 output on this machine's GL, beside
  a floor measured in the same run: one frame drawn by the renderer (what every tick pays).
  The loop pays this at most 5 times a second, and only while somebody watches the preview.
* action: a POST /control/next answered through the queue by a loop draining it at 30 fps,
  beside the floor of a GET /status round trip on the same server (no queue, no loop); the
  difference is the wait for the loop's next tick, up to one frame (33 ms).

    .venv/bin/python benchmarks/web.py
"""
from __future__ import annotations

import statistics
import sys
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import render  # noqa: E402
from installation.runtime.remote.board import StatusBoard  # noqa: E402
from installation.runtime.remote.web_actions import PreviewTap  # noqa: E402
from installation.runtime.remote.web_server import StatusServer  # noqa: E402

OUTPUT = (1920, 1080)
SOURCE = (640, 360)


def _median_ms(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def preview_cost(repeats: int = 20) -> tuple[float, float]:
    """(ms to hand one preview over, ms to draw one frame)."""
    rng = np.random.default_rng(0)
    frame = rng.integers(0, 255, (SOURCE[1], SOURCE[0], 3), np.uint8)
    board = StatusBoard()
    tap = PreviewTap(board, clock=time.monotonic)
    layers = [render.RegionLayer(0, ("clip", 0), None, 0.0, "cut")]
    with render.create_context(headless=True, size=OUTPUT) as context, \
            render.Renderer(context, source_size=SOURCE, output_size=OUTPUT,
                            frame_provider=lambda c, i: frame) as renderer:
        renderer.draw(layers)

        def draw():
            renderer.draw(layers)
            renderer.read()[0, 0]  # wait for the GPU: a draw alone only queues work

        def hand_over():
            board.ask_preview()
            tap._next = -1e9  # every call hands one over (the loop's rate limit aside)
            tap.offer(renderer)

        draw_ms = _median_ms(draw, repeats)
        preview_ms = _median_ms(hand_over, repeats)
    assert board.preview()[1].shape == (OUTPUT[1], OUTPUT[0], 3)
    return preview_ms, draw_ms


def action_latency(repeats: int = 30) -> tuple[float, float]:
    """(ms for POST /control/next through a 30 fps loop, ms for GET /status)."""
    board = StatusBoard()
    board.controls.attached = True
    stop = threading.Event()

    def loop() -> None:  # what the gallery's tick does with the queue, at 30 fps
        while not stop.is_set():
            for _, _, future in board.controls.drain():
                if future.set_running_or_notify_cancel():
                    future.set_result({"clip": "next"})
            time.sleep(1 / 30)

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    with StatusServer(board, "127.0.0.1:0") as server:
        def post():
            request = urllib.request.Request(server.url + "/control/next", data=b"{}",
                                             method="POST")
            urllib.request.urlopen(request, timeout=10).read()

        def get():
            urllib.request.urlopen(server.url + "/status", timeout=10).read()

        get()
        action_ms, status_ms = _median_ms(post, repeats), _median_ms(get, repeats)
    stop.set()
    thread.join()
    return action_ms, status_ms


def main() -> int:
    preview_ms, draw_ms = preview_cost()
    action_ms, status_ms = action_latency()
    print(f"{'figure':<44}{'ms':>8}{'  floor':<30}{'ms':>8}{'ratio':>8}")
    print(f"{'preview hand-over, 1920x1080 read back':<44}{preview_ms:>8.2f}"
          f"{'  one frame drawn':<30}{draw_ms:>8.2f}{preview_ms / draw_ms:>8.2f}")
    print(f"{'POST /control/next via a 30 fps loop':<44}{action_ms:>8.2f}"
          f"{'  GET /status':<30}{status_ms:>8.2f}{action_ms / status_ms:>8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
