"""How the flow blend's phases mix, measured on the clip: its Laplacian at one place in
unrelated moments, as the phases show it, and the scale that keeps a mix's Laplacian
contrast the clip's (:func:`mix_scale`); how alike its local means are at one place in
unrelated moments, and the scale that keeps a mix's large-scale contrast (:func:`coherence`,
:func:`spread_scale`); and the crop of the flowing area the plan's calibrations read.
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


def spread_scale(coherence: float, weights: tuple[float, ...]) -> float:
    """What the mix of the phases' local means is scaled by around the flowing area's mean
    colour for ``weights`` (one a phase), so that it varies as much as one phase's does:
    ``1 / sqrt(c + (1 - c) |w|^2)`` for a clip whose local means at one place in unrelated
    moments correlate by ``c`` (:func:`coherence`).

    The blend mixes the phases' detail at unit energy, but their local means (the 8 px box
    means the detail is taken from) linearly, and a linear mix of unrelated pictures keeps
    ``|w|`` of their departure from the mean: at four even weights a half. On smoke, whose
    puffs are larger than the box, the output kept 0.66 of the input's large-scale contrast
    (the standard deviation of its grey blurred by 6 px), 0.72 on the rivers: the water looked
    washed out and grey. What the phases share (a bank's reflection that stays put: ``c``
    near 1) a linear mix keeps whole, and is not scaled up; a phase alone is left as it is."""
    w = np.asarray(weights, np.float64)
    c = min(max(float(coherence), 0.0), 1.0)
    energy = float(w @ w)
    return 1.0 if energy <= 0 else 1.0 / float(np.sqrt(c + (1.0 - c) * energy))


def coherence(frames: np.ndarray, mask: np.ndarray, box: int = 8) -> float:
    """How alike the clip's local means (``box`` px box means, as the blend reads them) are at
    one place in unrelated moments: the mean correlation, over pairs of the calibration
    frames (:func:`calibration_greys`, spread over the clip), of their departures from the
    flowing area's mean, clipped to 0 .. 1. Flowing water or smoke: about 0 (the generated
    river and smoke: -0.03 to -0.01); a still picture: 1. Fewer than two frames: 1, the plain
    mix."""
    crop = calibration_crop(mask)
    inside = measure_area(mask[crop])
    means = np.stack([cv2.blur(g, (box, box))[inside] for g in calibration_greys(frames, crop)])
    if len(means) < 2:
        return 1.0
    departures = means - means.mean()
    norms = np.sqrt((departures ** 2).sum(axis=1))
    if not np.all(norms > 0):
        return 1.0
    unit = departures / norms[:, None]
    pairs = unit @ unit.T
    k = len(means)
    return min(max(float((pairs.sum() - np.trace(pairs)) / (k * (k - 1))), 0.0), 1.0)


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


