"""Lockstep skew: a leader and a follower runtime on loopback, each half of a 320x120 canvas,
a replayed camera and controller, ``--seconds`` of a library clip playing (60 by default; the
issue's benchmark is 600: ``--seconds 600``).

Prints, for the frames played: how many the follower showed, and the |skew| between the two
runtimes' presentation of each frame (median, 99th percentile, max), against the floor
measured in the same run: the one-way loopback latency of a datagram of the sync message's
size (median of 2,000), and the frame period the aim is stated in.

    .venv/bin/python benchmarks/sync_skew.py [--seconds 60] [--fps 30]
"""
from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "fixtures"))

import generate  # noqa: E402  (fixtures/generate.py)
from capture import ClipLibrary, Recorder, load_clip  # noqa: E402


def config(tmp: Path, name: str, camera: Path, sync: str, x: int, fps: float) -> Path:
    path = tmp / f"{name}.toml"
    path.write_text(f"""
[camera]
source = "replay:{camera}"
[library]
store = "{tmp / 'library'}"
[recording]
trigger = "button"
[display]
output = "headless"
size = [160, 120]
fps = {fps}
[controller]
device = "replay:{ROOT / 'fixtures' / 'controllers' / 'ds4_right_left.jsonl'}"
[attract]
clip_seconds = 100000
idle_seconds = 0.1
[status]
listen = "127.0.0.1:0"
[logging]
path = "{tmp / (name + '.log')}"
[sync]
{sync}
canvas = [320, 120]
viewport = [{x}, 0, 160, 120]
frame_log = "{tmp / (name + '.frames.jsonl')}"
""")
    return path


def udp_floor(size: int, count: int = 2000) -> float:
    """Median one-way loopback latency (s) of a datagram of ``size`` bytes."""
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    payload = b"x" * size
    lags = []
    for _ in range(count):
        t0 = time.perf_counter()
        tx.sendto(payload, rx.getsockname())
        rx.recv(65536)
        lags.append(time.perf_counter() - t0)
    rx.close()
    tx.close()
    return float(np.median(lags))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--fps", type=float, default=30.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        clips = generate.generate(tmp / "fixtures")
        clip = load_clip(str(clips["dead_end"]))
        rec = Recorder(ClipLibrary(str(tmp / "library"))).start(
            "dead_end", fps=30.0, size=(clip.frames.shape[2], clip.frames.shape[1]),
            source="bench")
        for frame in clip.frames:
            rec.write(frame)
        rec.finish()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        run = [sys.executable, "-m", "installation.cli", "run", "--config"]
        cam = clips["two_pendulums"]
        follower = subprocess.Popen([*run, str(config(
            tmp, "follower", cam, f'role = "follower"\nlisten = "127.0.0.1:{port}"', 160,
            args.fps))], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        leader = subprocess.Popen([*run, str(config(
            tmp, "leader", cam, f'role = "leader"\npeers = ["127.0.0.1:{port}"]', 0,
            args.fps))], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        log = tmp / "leader.frames.jsonl"
        want = int(args.seconds * args.fps)
        try:
            while not (log.exists() and log.read_text().count('"dead_end"') >= want):
                time.sleep(1.0)
        finally:
            for process in (leader, follower):
                process.terminate()
                process.wait(timeout=60)
        led = {r["frame"]: r for r in map(json.loads, log.read_text().splitlines())}
        rows = [json.loads(line) for line in
                (tmp / "follower.frames.jsonl").read_text().splitlines()]
        shown = [r for r in rows[1:] if not r["held"] and led.get(r["frame"], {}).get("shown")]
        playing = [f for f, r in led.items() if r["shown"]]
        same = all(r["shown"] == led[r["frame"]]["shown"] for r in shown)
        skew = np.abs([r["t"] - led[r["frame"]]["t"] for r in shown])
        size = len(json.dumps({"layers": led[playing[-1]]["shown"]})) + 200
    floor, period = udp_floor(size), 1.0 / args.fps
    print(f"{len(playing)} frames played ({len(playing) / args.fps:.0f} s at {args.fps:g} fps),"
          f" {len(shown)} followed, same source frames: {same}")
    print(f"{'figure':<28}{'measured ms':>12}{'floor ms':>10}{'ratio':>8}")
    print(f"{'loopback datagram':<28}{floor * 1e3:>12.3f}{floor * 1e3:>10.3f}{1.0:>8.1f}")
    for label, value in (("|skew| median", np.median(skew)),
                         ("|skew| 99th percentile", np.percentile(skew, 99)),
                         ("|skew| max", skew.max())):
        print(f"{label:<28}{value * 1e3:>12.2f}{floor * 1e3:>10.3f}{value / floor:>8.0f}"
              f"   ({value / period:.2f} frames)")
    print(f"frames over one frame of skew: {int(np.sum(skew > period))} of {skew.size}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
