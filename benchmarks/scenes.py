"""Held-out scenes for the quality benchmark: clips unlike the fixtures, made afresh each run.

    python benchmarks/scenes.py OUT_DIR        (writes NAME.avi for each scene)

The fixtures are one motion each (a pendulum, a box moving back and forth) or two clean ones.
A gallery films several unrelated motions at once, people walking through, and motion that
never repeats exactly. These scenes are built for that, deterministic for a seed:

- ``street``: a textured pavement with a bush swaying in the wind, walkers of different sizes,
  speeds and colours crossing both ways at unrelated times, legs swinging with their gait;
- ``oscillators``: four lamps swinging with unrelated periods (23, 31, 37, 53 frames), so
  whole-frame repeats are rare and every jump trades one motion against another;
- ``flame``: a flickering flame whose shape follows a smooth random walk (never periodic).

Each has camera noise (sigma 2) and MJPG compression, as a webcam clip written by OpenCV.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import cv2
import numpy as np

W, H, FPS = 320, 240, 30.0


def _pavement(rng: np.random.Generator) -> np.ndarray:
    base = rng.normal(0, 1, (H // 4, W // 4, 3)).astype(np.float32)
    base = cv2.resize(base, (W, H), interpolation=cv2.INTER_CUBIC)
    img = 110 + 18 * base + np.linspace(-20, 20, W, dtype=np.float32)[None, :, None]
    return np.clip(img, 0, 255).astype(np.float32)


def _noisy(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return np.clip(img + rng.normal(0, 2.0, img.shape), 0, 255).astype(np.uint8)


def _walker(img: np.ndarray, x: float, y: float, scale: float, phase: float, color) -> None:
    """A figure at (x, y) (feet), legs and arms swinging with the gait phase (radians)."""
    s = scale
    hip = (x, y - 22 * s)
    for sign in (1, -1):
        a = sign * 0.5 * math.sin(phase)
        foot = (hip[0] + 20 * s * math.sin(a), hip[1] + 20 * s * math.cos(a))
        cv2.line(img, (int(hip[0]), int(hip[1])), (int(foot[0]), int(foot[1])),
                 [c * 0.6 for c in color], max(1, int(4 * s)), cv2.LINE_AA)
    cv2.ellipse(img, (int(x), int(y - 34 * s)), (int(7 * s), int(14 * s)), 0, 0, 360, color, -1,
                cv2.LINE_AA)
    cv2.circle(img, (int(x), int(y - 53 * s)), int(6 * s), (190, 170, 150), -1, cv2.LINE_AA)


def street(frames: int = 600, seed: int = 3) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    plate = _pavement(rng)
    walkers = []  # (start frame, direction, speed px/frame, lane y, scale, colour)
    t = 0
    while t < frames:
        walkers.append((t, rng.choice([-1, 1]), rng.uniform(1.2, 2.8), rng.uniform(150, 225),
                        rng.uniform(0.8, 1.3), tuple(int(c) for c in rng.integers(30, 230, 3))))
        t += int(rng.integers(25, 110))
    out = []
    for f in range(frames):
        img = plate.copy()
        sway = 0.25 * math.sin(2 * math.pi * f / 47) + 0.08 * math.sin(2 * math.pi * f / 13)
        for k in range(7):  # the bush: leaves swaying about a stem
            ang = -1.2 + 0.4 * k + sway
            tip = (40 + 45 * math.sin(ang), 120 - 45 * math.cos(ang))
            cv2.line(img, (40, 125), (int(tip[0]), int(tip[1])), (40, 120, 50), 3, cv2.LINE_AA)
            cv2.circle(img, (int(tip[0]), int(tip[1])), 7, (50, 150 + 10 * (k % 3), 60), -1,
                       cv2.LINE_AA)
        for start, direction, speed, lane, scale, color in walkers:
            x = (-30 if direction > 0 else W + 30) + direction * speed * (f - start)
            if f >= start and -40 < x < W + 40:
                _walker(img, x, lane, scale, (f - start) * speed / (8 * scale), color)
        out.append(_noisy(img, rng))
    return out


def oscillators(frames: int = 900, seed: int = 4) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    plate = _pavement(rng) * 0.6
    periods, colours = (23, 31, 37, 53), ((40, 180, 240), (240, 120, 40), (90, 220, 90),
                                          (220, 80, 200))
    out = []
    for f in range(frames):
        img = plate.copy()
        for k, (period, colour) in enumerate(zip(periods, colours)):
            pivot = (40 + 80 * k, 10)
            a = 0.6 * math.sin(2 * math.pi * f / period + k)
            bob = (pivot[0] + 150 * math.sin(a), pivot[1] + 150 * math.cos(a))
            cv2.line(img, pivot, (int(bob[0]), int(bob[1])), (200, 200, 200), 1, cv2.LINE_AA)
            cv2.circle(img, (int(bob[0]), int(bob[1])), 14, colour, -1, cv2.LINE_AA)
        out.append(_noisy(img, rng))
    return out


def flame(frames: int = 600, seed: int = 5) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    plate = _pavement(rng) * 0.25
    state = np.zeros(6)
    out = []
    for _ in range(frames):
        state = 0.93 * state + rng.normal(0, 0.35, 6)  # a smooth random walk, never periodic
        img = plate.copy()
        for layer, (grow, colour) in enumerate(((1.0, (40, 120, 250)), (0.65, (90, 210, 255)),
                                                (0.35, (220, 250, 255)))):
            height = grow * (110 + 18 * state[0])
            width = grow * (34 + 6 * state[1])
            lean = 14 * state[2] * grow
            pts = []
            for u in np.linspace(0, 1, 24):
                y = 200 - height * u
                half = width * math.sin(math.pi * min(1.0, u * 1.15)) * (1 - 0.8 * u)
                wob = lean * u * u + 5 * state[3 + layer] * math.sin(6 * u + state[5])
                pts.append((160 + wob - half, y))
            for u in np.linspace(1, 0, 24):
                y = 200 - height * u
                half = width * math.sin(math.pi * min(1.0, u * 1.15)) * (1 - 0.8 * u)
                wob = lean * u * u + 5 * state[3 + layer] * math.sin(6 * u + state[5])
                pts.append((160 + wob + half, y))
            cv2.fillPoly(img, [np.array(pts, np.int32)], colour, cv2.LINE_AA)
        out.append(_noisy(cv2.GaussianBlur(img, (0, 0), 2.5), rng))
    return out


SCENES = {"street": street, "oscillators": oscillators, "flame": flame}


def write_scenes(out_dir: Path) -> dict[str, Path]:
    """Writes every scene as NAME.avi (MJPG, as OpenCV's VideoWriter does) into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, make in SCENES.items():
        path = out_dir / f"{name}.avi"
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (W, H))
        for frame in make():
            writer.write(frame)
        writer.release()
        paths[name] = path
    return paths


if __name__ == "__main__":
    for name, path in write_scenes(Path(sys.argv[1] if len(sys.argv) > 1 else "scenes")).items():
        print(name, path)
