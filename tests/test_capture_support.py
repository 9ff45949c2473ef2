"""Helpers for the capture tests (no tests here): small MJPG clips made at test time whose
frames are easy to tell apart. Named test_capture_* only to sit with the tests it serves."""
from __future__ import annotations

import cv2
import numpy as np

W, H = 160, 120


def frame_image(i: int) -> np.ndarray:
    """Frame ``i``: a smooth gradient shifted by i, so JPEG keeps it close and frames differ."""
    y, x = np.mgrid[0:H, 0:W]
    image = np.empty((H, W, 3), np.uint8)
    image[..., 0] = (x + 3 * i) % 256
    image[..., 1] = (y * 2 + 5 * i) % 256
    image[..., 2] = (4 * i) % 256
    return image


def write_clip(path, frames: int = 60, fps: float = 30.0) -> list[np.ndarray]:
    images = [frame_image(i) for i in range(frames)]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (W, H))
    assert writer.isOpened()
    for image in images:
        writer.write(image)
    writer.release()
    return images


def close_to(a: np.ndarray, b: np.ndarray, tolerance: float = 6.0) -> bool:
    """Equal within JPEG error: mean absolute difference of a few grey levels."""
    return a.shape == b.shape and float(np.abs(a.astype(np.int16) - b).mean()) < tolerance


def best_match(image: np.ndarray, images: list[np.ndarray]) -> int:
    errors = [np.abs(image.astype(np.int16) - ref).mean() for ref in images]
    return int(np.argmin(errors))
