"""How fast the stick takes effect, and what a controller report costs to decode.

    python benchmarks/steering.py [TRIALS]        (default 200)

Delay: on the back-and-forth fixture (direction control) and the pendulum (range control) a
free-running player is steered at a random moment; the delay is the time until the played
frames follow the command (5 frames in a row moving the wanted way, or inside the wanted
range), at the clip's 30 fps. Floor: one output frame, the soonest any player can react.
Decode: microseconds per DS4 report (benchmarks/controller_decode.py) against the floor of
touching its 64 bytes once (one int.from_bytes of the whole report).
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[0] = str(ROOT)  # this folder holds render.py, which would shadow the package

from benchmarks.controller_decode import decode_time_per_report  # noqa: E402
from capture import load_clip  # noqa: E402
from installation.controllers import Recording  # noqa: E402
from installation.texture.analysis import analyze_features  # noqa: E402
from installation.texture.features import frame_features  # noqa: E402
from installation.texture.player import SteeredPlayer  # noqa: E402
from installation.texture.steering import SteeringTables  # noqa: E402
from installation.texture.velocity import frame_velocities  # noqa: E402

CLIPS = ROOT / "fixtures" / "clips"
FPS = 30.0
HOLD = 5


def delays(tables, trials, command, reached, rng) -> np.ndarray:
    out = []
    for k in range(trials):
        player = SteeredPlayer(tables, seed=k)
        for _ in range(int(rng.integers(10, 200))):  # wander freely first
            player.step()
        mode, vector = command(k)
        run, frames = 0, 0
        while run < HOLD and frames < 1000:
            player.steer(mode, vector)
            prev = player.frame
            frame, _ = player.step()
            frames += 1
            run = run + 1 if reached(k, prev, frame) else 0
        out.append((frames - HOLD + 1) / FPS)
    return np.array(out)


def main(trials: int) -> None:
    rng = np.random.default_rng(0)
    clip = load_clip(str(CLIPS / "back_and_forth.avi")).frames
    truth = np.array(json.loads((CLIPS / "back_and_forth.json").read_text())["direction"])
    a = analyze_features(frame_features(clip))
    tables = SteeringTables(a, velocity=frame_velocities(clip))
    want = lambda k: 1 if k % 2 == 0 else -1  # noqa: E731
    direction = delays(tables, trials, lambda k: ("direction", (float(want(k)), 0.0)),
                       lambda k, prev, f: truth[f] == want(k), rng)
    pend = load_clip(str(CLIPS / "pendulum.avi")).frames
    pa = analyze_features(frame_features(pend))
    ptables = SteeringTables(pa)
    x = lambda k: -1.0 if k % 2 else 1.0  # noqa: E731
    ranges = ptables.ranges
    target = lambda k: ranges[0] if x(k) < 0 else ranges[-1]  # noqa: E731
    in_range = delays(ptables, trials, lambda k: ("range", (x(k), 0.0)),
                      lambda k, prev, f: target(k)[0] <= f <= target(k)[1], rng)

    data = [r for _, r in Recording.load(ROOT / "fixtures" / "controllers" /
                                         "ds4_right_left.jsonl").reports]
    t0 = time.perf_counter()
    for _ in range(20):
        for r in data:
            int.from_bytes(r, "little")
    floor_us = (time.perf_counter() - t0) / (20 * len(data)) * 1e6
    decode = decode_time_per_report()

    frame_ms = 1e3 / FPS
    rows = [("figure", "measured", "floor", "ratio")]
    for name, d in (("direction", direction), ("range", in_range)):
        for q in (50, 95):
            v = np.percentile(d, q) * 1e3
            rows.append((f"{name} control delay p{q}", f"{v:.0f} ms", f"{frame_ms:.0f} ms",
                         f"{v / frame_ms:.1f}x"))
    for stage in ("decode", "normalise", "replay_poll"):
        us = decode[stage]
        rows.append((f"report {stage}", f"{us:.1f} us", f"{floor_us:.1f} us (unpack)",
                     f"{us / floor_us:.1f}x"))
    widths = [max(len(r[k]) for r in rows) for k in range(4)]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
