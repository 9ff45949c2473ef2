"""How fast the recorder records 1280x720, what CPU it takes, and how soon frames reach analysis.

A synthetic camera (a moving gradient with noise, so JPEG has real work) is fed to the Recorder
as fast as it accepts frames: that gives the sustained rate and CPU. Latency is measured in a
second run the way an MJPEG camera delivers, through the gallery's own camera part:
the same images, JPEG-compressed once up front, come from a 30 fps camera behind the real
``V4L2Source`` (``cv2.VideoCapture`` replaced at the lowest level, as the tests do), whose
``read()`` decodes the JPEG as OpenCV's V4L2 backend does. Each frame is stamped the moment its
compressed bytes are ready, before the decode (``LiveFeed`` stamps after ``read()`` returns, so
its own stamp would leave the decode out); ``CameraPart.step`` reads the source, watches for
motion, writes to the recorder and hands the frame to its live clip, which here notes when it
gets each frame. So the figure covers MJPEG decode -> LiveFeed -> ``Source.read`` -> the camera
part -> recorder -> the live clip's ``add``, the path every recorded frame takes. The floor,
measured in the same run, is the raw rate of ``cv2.imencode`` JPEG at the same size and quality
on this machine: the recorder cannot beat it on one encoder thread, and the ratio says what the
rest costs.

Depth: the same sustained run recording colour plus a depth frame per image (a 16-bit surface in
mm with stereo-like noise and holes, as an OAK delivers aligned to 1280x720), against colour
only, in its own table: frames/s, CPU and bytes per frame, and the floor for that work, JPEG plus
the lossless 16-bit PNG of the depth encoded back to back on one thread. The recorder encodes
depth on two threads beside the JPEG writer, so with two cores free it beats that floor (ratio
above 1); CPU per frame is the figure that does not depend on what else the machine is doing.

    .venv/bin/python benchmarks/capture.py [--frames 300] [--quality 90]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import cv2
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from capture import ClipLibrary, Frame, Recorder  # noqa: E402
from capture.depth_frames import encode_depth  # noqa: E402
from capture.v4l2 import V4L2Source  # noqa: E402
from installation.runtime.parts.camera import CameraPart  # noqa: E402

W, H = 1280, 720


def camera_images(count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:H, 0:W]
    base = np.stack([x % 256, y % 256, (x + y) % 256], axis=-1).astype(np.int16)
    return [np.clip(np.roll(base, 7 * i, axis=1) + rng.integers(-12, 12, (H, W, 3)), 0, 255)
            .astype(np.uint8) for i in range(count)]


def depth_images(count: int) -> list[np.ndarray]:
    """A person-sized bulge at 1.2 m swaying before a wall at 3 m, noise growing with distance,
    a band of holes at the edge and speckle holes: what PNG really has to compress."""
    rng = np.random.default_rng(1)
    y, x = np.mgrid[0:H, 0:W].astype(np.float32)
    frames = []
    for i in range(count):
        cx = W / 2 + 200 * np.sin(i / 10)
        r = np.hypot((x - cx) / 260, (y - H * 0.7) / 420)
        mm = np.where(r < 1, 1200 + 150 * r ** 2, 3000 - 0.3 * y)
        mm += rng.normal(0, 1, mm.shape) * 2.5e-6 * mm ** 2
        depth = np.clip(mm, 1, 65535).astype(np.uint16)
        depth[(np.abs(r - 1) < 0.02) | (rng.random(mm.shape) < 0.005)] = 0
        frames.append(depth)
    return frames


def encode_floor(images, quality: int, depths=None) -> float:
    """Frames/s of JPEG encoding on one thread (and of the depth PNG after it, if given)."""
    params = [cv2.IMWRITE_JPEG_QUALITY, quality]
    start = time.perf_counter()
    for i, image in enumerate(images):
        cv2.imencode(".jpg", image, params)
        if depths is not None:
            encode_depth(depths[i % len(depths)])
    return len(images) / (time.perf_counter() - start)


def record(images, quality: int, store: str, depths=None) -> dict:
    """Record ``images`` as fast as the recorder takes them (with ``depths`` beside them)."""
    recorder = Recorder(ClipLibrary(store), quality=quality)
    recorder.start("bench", fps=30.0, size=(W, H), source="benchmark",
                   depth=depths is not None)
    cpu, wall = time.process_time(), time.perf_counter()
    for i, image in enumerate(images):
        depth = None if depths is None else depths[i % len(depths)]
        recorder.write(Frame(i, time.monotonic(), image, depth))
    clip = recorder.finish()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    assert clip.frames == len(images)
    assert clip.depth_frames == (0 if depths is None else clip.frames)
    recorder.library.remove(clip.name)  # the next run starts from the same empty store
    return dict(fps=len(images) / wall, cpu=cpu / wall, cpu_ms=1000 * cpu / len(images),
                bytes=clip.size_bytes / len(images))


class PacedCapture:
    """The ``cv2.VideoCapture`` surface V4L2Source uses: an MJPEG camera delivering ``jpegs``
    at ``fps``, decoded in ``read()``; ``ready[id(image)]`` is when each decoded image's
    compressed frame was ready (the newest few only)."""

    def __init__(self, jpegs, fps: float):
        self.jpegs, self.period = jpegs, 1.0 / fps
        self.produced = 0
        self.ready: dict[int, float] = {}
        self.decode: list[float] = []
        self._next = time.monotonic()

    def isOpened(self):
        return True

    def set(self, prop, value):
        return True

    def get(self, prop):
        return {cv2.CAP_PROP_FRAME_WIDTH: W, cv2.CAP_PROP_FRAME_HEIGHT: H,
                cv2.CAP_PROP_FPS: 1.0 / self.period,
                cv2.CAP_PROP_FOURCC: cv2.VideoWriter_fourcc(*"MJPG")}.get(prop, 0.0)

    def read(self):
        delay = self._next - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        self._next = max(self._next + self.period, time.monotonic() - self.period)
        ready = time.monotonic()  # the compressed frame is here; decoding is part of the latency
        image = cv2.imdecode(self.jpegs[self.produced % len(self.jpegs)], cv2.IMREAD_COLOR)
        self.decode.append(time.monotonic() - ready)
        self.ready[id(image)] = ready
        while len(self.ready) > 16:  # dropped frames' entries
            del self.ready[next(iter(self.ready))]
        self.produced += 1
        return True, image

    def release(self):
        pass


class LatencyProbe:
    """The live clip's place in the camera part: notes how long each frame took to reach it
    from its compressed frame being ready (the analysis itself is benchmarks/ingest.py's)."""

    failed = None

    def __init__(self, ready: dict[int, float]):
        self.ready, self.latencies, self.indices = ready, [], []

    def add(self, index: int, image: np.ndarray) -> None:
        self.latencies.append(time.monotonic() - self.ready.pop(id(image)))
        self.indices.append(index)

    def finish(self, info) -> None:
        pass

    def fail(self, why: str) -> None:
        raise AssertionError(why)


def live_latency(images, quality: int, store: str, fps: float = 30.0) -> dict:
    """Frames from a paced MJPEG camera through V4L2Source/LiveFeed and the gallery's camera
    part into the recorder and the live clip."""
    params = [cv2.IMWRITE_JPEG_QUALITY, quality]
    jpegs = [cv2.imencode(".jpg", image, params)[1] for image in images[:60]]
    capture = PacedCapture(jpegs, fps)
    device = os.path.join(store, "video-bench")
    open(device, "w").close()  # V4L2Source checks that the device node exists
    source = V4L2Source(device, width=W, height=H, fps=fps, sysfs=store,
                        capture_factory=lambda path, api: capture)
    library = ClipLibrary(os.path.join(store, "live"))
    probe, recorded = LatencyProbe(capture.ready), []
    part = CameraPart(f"v4l2:{device}", library, width=W, height=H, fps=fps,
                      record_seconds=len(images) / fps, motion_threshold=1.0,
                      on_clip=lambda live: None, on_recorded=recorded.append,
                      make_live=lambda clip_fps, size: probe,
                      recorder=Recorder(library, quality=quality))
    with source:
        part.source = source  # opened here, on the injected capture, instead of by setup()
        part.request_recording()
        while not recorded:
            part.step()
        produced, dropped = capture.produced, source.feed.dropped
    assert recorded[0].frames == len(images) and probe.indices == list(range(len(images)))
    lat = np.array(probe.latencies) * 1000
    return dict(p50=np.percentile(lat, 50), p99=np.percentile(lat, 99), max=lat.max(),
                decode=np.median(capture.decode) * 1000, produced=produced, dropped=dropped)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--quality", type=int, default=90)
    args = parser.parse_args()
    images = camera_images(min(args.frames, 60))
    images = [images[i % len(images)] for i in range(args.frames)]
    depths = depth_images(min(args.frames, 60))
    floor = encode_floor(images[:100], args.quality)
    depth_floor = encode_floor(images[:100], args.quality, depths)
    with tempfile.TemporaryDirectory() as store:
        r = record(images, args.quality, store)
        d = record(images, args.quality, store, depths)
        live = live_latency(images, args.quality, store)
    print(f"capture benchmark: {args.frames} frames {W}x{H}, JPEG quality {args.quality}, "
          f"{os.cpu_count()} CPUs, cv2 {cv2.__version__} ({cv2.getNumThreads()} threads)")
    print(f"{'measure':<44} {'value':>10}")
    print(f"{'floor: cv2.imencode JPEG, frames/s':<44} {floor:>10.1f}")
    print(f"{'recorder sustained, frames/s':<44} {r['fps']:>10.1f}")
    print(f"{'ratio recorder / floor':<44} {r['fps'] / floor:>10.2f}")
    print(f"{'recorder CPU, cores busy (process/wall)':<44} {r['cpu']:>10.2f}")
    print(f"{'bytes per frame on disk':<44} {r['bytes']:>10.0f}")
    print(f"{'MJPEG frame -> analysis latency p50, ms':<44} {live['p50']:>10.2f}")
    print(f"{'MJPEG frame -> analysis latency p99, ms':<44} {live['p99']:>10.2f}")
    print(f"{'MJPEG frame -> analysis latency max, ms':<44} {live['max']:>10.2f}")
    print(f"{'  of which MJPEG decode median, ms':<44} {live['decode']:>10.2f}")
    print(f"{'  (30 fps camera; frames dropped by source)':<44} {live['dropped']:>10d}")
    print(f"{'headroom over a 30 fps camera':<44} {r['fps'] / 30:>10.1f}x")
    print()
    print(f"depth recording overhead ({W}x{H} uint16 mm, lossless PNG beside each JPEG)")
    print(f"{'measure':<44} {'colour':>10} {'+depth':>10} {'ratio':>7}")
    # the cores figure is CPU per frame times 30: at full speed both runs keep one core busy
    rows = [("floor: encode on one thread, frames/s", floor, depth_floor),
            ("recorder sustained, frames/s", r["fps"], d["fps"]),
            ("recorder CPU per frame, ms", r["cpu_ms"], d["cpu_ms"]),
            ("cores busy recording a 30 fps camera", r["cpu_ms"] * 0.03, d["cpu_ms"] * 0.03),
            ("bytes per frame on disk", r["bytes"], d["bytes"])]
    for label, colour, deep in rows:
        print(f"{label:<44} {colour:>10.2f} {deep:>10.2f} {deep / colour:>7.2f}")
    print(f"{'ratio recorder / floor':<44} {r['fps'] / floor:>10.2f} "
          f"{d['fps'] / depth_floor:>10.2f}")
    print(f"{'headroom over a 30 fps camera':<44} {r['fps'] / 30:>9.1f}x {d['fps'] / 30:>9.1f}x")


if __name__ == "__main__":
    main()
