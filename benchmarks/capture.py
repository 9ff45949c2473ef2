"""How fast the recorder records 1280x720, what CPU it takes, and how soon frames reach analysis.

A synthetic camera (a moving gradient with noise, so JPEG has real work) is fed to the Recorder
as fast as it accepts frames, with a consumer thread reading ``Recorder.feed()``. Latency is from
the frame's arrival timestamp to the consumer receiving it. The floor, measured in the same run,
is the raw rate of ``cv2.imencode`` JPEG at the same size and quality on this machine: the
recorder cannot beat it on one encoder thread, and the ratio says what the rest costs.

    .venv/bin/python benchmarks/capture.py [--frames 300] [--quality 90]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time

import cv2
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from capture import ClipLibrary, Frame, Recorder  # noqa: E402

W, H = 1280, 720


def camera_images(count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:H, 0:W]
    base = np.stack([x % 256, y % 256, (x + y) % 256], axis=-1).astype(np.int16)
    return [np.clip(np.roll(base, 7 * i, axis=1) + rng.integers(-12, 12, (H, W, 3)), 0, 255)
            .astype(np.uint8) for i in range(count)]


def encode_floor(images, quality: int) -> float:
    params = [cv2.IMWRITE_JPEG_QUALITY, quality]
    start = time.perf_counter()
    for image in images:
        cv2.imencode(".jpg", image, params)
    return len(images) / (time.perf_counter() - start)


def record(images, quality: int, store: str) -> dict:
    recorder = Recorder(ClipLibrary(store), quality=quality)
    recorder.start("bench", fps=30.0, size=(W, H), source="benchmark")
    latencies = []
    consumer = threading.Thread(
        target=lambda: latencies.extend(time.monotonic() - f.timestamp for f in recorder.feed()))
    consumer.start()
    cpu, wall = time.process_time(), time.perf_counter()
    for i, image in enumerate(images):
        recorder.write(Frame(i, time.monotonic(), image))
    clip = recorder.finish()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    consumer.join()
    assert clip.frames == len(images)
    lat = np.array(latencies) * 1000
    return dict(fps=len(images) / wall, cpu=cpu / wall, bytes=clip.size_bytes / len(images),
                p50=np.percentile(lat, 50), p99=np.percentile(lat, 99), max=lat.max())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--quality", type=int, default=90)
    args = parser.parse_args()
    images = camera_images(min(args.frames, 60))
    images = [images[i % len(images)] for i in range(args.frames)]
    floor = encode_floor(images[:100], args.quality)
    with tempfile.TemporaryDirectory() as store:
        r = record(images, args.quality, store)
    print(f"capture benchmark: {args.frames} frames {W}x{H}, JPEG quality {args.quality}, "
          f"{os.cpu_count()} CPUs, cv2 {cv2.__version__} ({cv2.getNumThreads()} threads)")
    print(f"{'measure':<44} {'value':>10}")
    print(f"{'floor: cv2.imencode JPEG, frames/s':<44} {floor:>10.1f}")
    print(f"{'recorder sustained, frames/s':<44} {r['fps']:>10.1f}")
    print(f"{'ratio recorder / floor':<44} {r['fps'] / floor:>10.2f}")
    print(f"{'recorder CPU, cores busy (process/wall)':<44} {r['cpu']:>10.2f}")
    print(f"{'bytes per frame on disk':<44} {r['bytes']:>10.0f}")
    print(f"{'arrival -> analysis latency p50, ms':<44} {r['p50']:>10.2f}")
    print(f"{'arrival -> analysis latency p99, ms':<44} {r['p99']:>10.2f}")
    print(f"{'arrival -> analysis latency max, ms':<44} {r['max']:>10.2f}")
    print(f"{'headroom over a 30 fps camera':<44} {r['fps'] / 30:>10.1f}x")


if __name__ == "__main__":
    main()
