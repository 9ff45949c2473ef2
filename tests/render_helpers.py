"""Shared pieces of the render tests: a headless context and an image comparison that writes
expected / actual / diff PNGs to tests/_failures/<test>/ when it fails (vispy style)."""
from __future__ import annotations

import os
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

import render

FAILURES = Path(__file__).with_name("_failures")


def smooth_noise(h: int, w: int, seed: int = 0, blur: float = 3.0) -> np.ndarray:
    """A textured BGR uint8 image (blurred noise): something optical flow can lock on to."""
    rng = np.random.default_rng(seed)
    noise = rng.random((h, w, 3), np.float32)
    noise = cv2.GaussianBlur(noise, (0, 0), blur)
    noise = (noise - noise.min()) / (noise.max() - noise.min())
    return np.rint(noise * 255).astype(np.uint8)


def _failure_folder() -> Path:
    test = os.environ.get("PYTEST_CURRENT_TEST", "unknown").split(" ")[0]
    folder = FAILURES / re.sub(r"[^\w.-]+", "_", test)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def assert_images_close(actual: np.ndarray, expected: np.ndarray, tolerance: float = 2,
                        region: tuple[slice, slice] | None = None, what: str = "image") -> None:
    """Assert that no pixel of ``actual`` differs from ``expected`` by more than ``tolerance``
    levels (inside ``region`` if given); on failure write the three images and say where."""
    actual = np.asarray(actual)
    expected = np.asarray(expected)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    diff = np.abs(actual.astype(np.int16) - expected.astype(np.int16))
    judged = diff[region] if region is not None else diff
    worst = int(judged.max()) if judged.size else 0
    if worst <= tolerance:
        return
    folder = _failure_folder()
    amplified = np.clip(diff * (255.0 / max(worst, 1)), 0, 255).astype(np.uint8)
    for name, image in (("expected", expected), ("actual", actual), ("diff", amplified)):
        cv2.imwrite(str(folder / f"{what}_{name}.png"), image)
    bad = int((judged > tolerance).sum())
    raise AssertionError(f"{what}: {bad} values differ by up to {worst} levels (tolerance "
                         f"{tolerance}); expected/actual/diff written to {folder}")


@pytest.fixture(scope="module")
def gl():
    """A headless EGL context for one test module."""
    with render.create_context(headless=True, size=(64, 48)) as context:
        yield context


def make_renderer(gl, frames: dict, source_size, output_size=None, **options):
    """A renderer over a dict {(clip, index): BGR image}."""
    return render.Renderer(gl, source_size, output_size or source_size,
                           frame_provider=lambda clip, i: frames[clip, i], **options)
