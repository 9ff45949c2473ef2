"""How the flow blend's phases mix, measured on the clip: its Laplacian at one place in
unrelated moments, as the phases show it, and the scale that keeps a mix's Laplacian
contrast the clip's (:func:`mix_scale`); and the crop of the flowing area the plan's
calibrations read.
"""
from __future__ import annotations

import cv2
import numpy as np

CALIBRATION_SIDE = 256  # pixels: the crop of the flowing area the calibration reads
CALIBRATION_FRAMES = 8  # spread over the clip: its mean detail, not that of one moment
MIXING_SAMPLES = 32768  # places of the clip's Laplacian the blend's mix is measured on


def mix_scale(mixing: np.ndarray, weights: tuple[float, ...]) -> float:
    """What the blend's detail is scaled by for ``weights`` (one a phase), on top of the
    blend's own unit-energy mix (detail over ``|w|``), so that the mix keeps the clip's
    Laplacian contrast: ``|w| mean|L| / mean|L w|`` over ``mixing``'s rows
    (:func:`mixing_samples`; none: 1).

    A unit-energy mix keeps the detail's energy, not its mean absolute Laplacian: the sum of
    independent pictures is more Gaussian than each (its mean absolute value over its RMS
    rises towards sqrt(2/pi)), so where the clip's detail is sparse (smoke's puffs and their
    edges) a mix of two or three phases had 3-5% more Laplacian contrast than any of them, the
    more the more evenly the weights were spread: a rise and fall with the restarts. Gaussian
    detail (the rivers) mixes to within 1-2% by itself."""
    w = np.asarray(weights, np.float64)
    if not len(mixing) or not w.any():
        return 1.0
    # the columns are alike: the weights in each order, so a phase alone gives 1 exactly
    turns = np.stack([np.roll(w, k) for k in range(len(w))], axis=1)
    mixed = float(np.abs(mixing @ turns).mean())
    return float(np.linalg.norm(w)) * float(np.abs(mixing).mean()) / max(mixed, 1e-12)


def calibration_crop(mask: np.ndarray) -> tuple[slice, slice]:
    """The :data:`CALIBRATION_SIDE` square about the flowing area's median pixel."""
    ys, xs = np.nonzero(mask)
    half = CALIBRATION_SIDE // 2
    y0, x0 = max(0, int(np.median(ys)) - half), max(0, int(np.median(xs)) - half)
    return slice(y0, y0 + CALIBRATION_SIDE), slice(x0, x0 + CALIBRATION_SIDE)


def calibration_greys(frames: np.ndarray, crop: tuple[slice, slice]) -> list[np.ndarray]:
    """The crop of :data:`CALIBRATION_FRAMES` frames spread over the clip, grey float32."""
    picks = np.unique(np.linspace(0, len(frames) - 1, CALIBRATION_FRAMES).round().astype(int))
    return [cv2.cvtColor(np.asarray(frames[int(i)])[crop], cv2.COLOR_BGR2GRAY).astype(np.float32)
            for i in picks]


def mixing_samples(frames: np.ndarray, mask: np.ndarray, columns: int, seed: int = 0
                   ) -> np.ndarray:
    """The clip's Laplacian where the blend mixes phases (``FlowPlan.mix_scale``): rows of
    ``columns`` values (one a phase), each row one place (seeded, in the calibration crop's
    area) at distinct moments drawn from :func:`calibration_greys` (they repeat only in a
    clip of fewer frames), as the phases show at one place unrelated moments of the same
    water (a region of stronger detail stays so in every phase). Each value's sign is drawn
    at random: what the moments have in common by chance (a correlation of +-0.04 between
    the smoke fixture's frames at some lags) is not what two phases share, and it moved the
    scale of an even mix of four by 4%; the signs keep each value's size and its place's, and
    take the correlation out."""
    crop = calibration_crop(mask)
    inside = measure_area(mask[crop])
    laplacians = np.stack([cv2.Laplacian(g, cv2.CV_32F)[inside]
                           for g in calibration_greys(frames, crop)])
    rng = np.random.default_rng(seed)
    place = rng.integers(laplacians.shape[1], size=MIXING_SAMPLES)
    order = np.argsort(rng.random((MIXING_SAMPLES, len(laplacians))), axis=1)
    moments = order[:, np.arange(columns) % len(laplacians)]
    signs = rng.choice(np.array([-1.0, 1.0], np.float32), size=moments.shape)
    return (signs * laplacians[moments, place[:, None]]).astype(np.float32)


def measure_area(mask: np.ndarray) -> np.ndarray:
    """``mask`` eroded by 3 pixels (the area's edge mixes in the banks), or all of it."""
    core = cv2.erode(mask.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    return core if core.any() else mask


