"""The flow synthesis' acceptance, measured: the same numbers on the input and on the output.

- motion: the median DIS flow in the flowing area (speed and direction), as the field is found;
- detail: the grey level's high frequencies (the picture minus its Gaussian blur of sigma
  :data:`DETAIL_SIGMA`, RMS) in the flowing area, eroded so its edge does not count;
- steps: the mean absolute grey change between consecutive frames in the flowing area (a pop
  is a step far above the input's median step);
- repeats: the least mean absolute difference between two output frames at most a window
  apart, against a quarter of the input's median step (a repeated picture differs by noise
  only, a few grey levels; a stream's frames differ by about a step);
- banks: the mean absolute difference from the still background outside the area.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from installation.flow.field import flow_summary, pair_flows, shrink_mask

DETAIL_SIGMA = 1.5
LIMITS = {"speed": 0.25, "direction_deg": 20.0, "detail": 0.75, "step": 1.5,
          "bank_levels": 2.0, "repeat": 0.25}


def _grey(frames: np.ndarray) -> np.ndarray:
    return np.stack([cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in frames]).astype(np.float32)


def eroded(mask: np.ndarray, px: int = 3) -> np.ndarray:
    kernel = np.ones((2 * px + 1, 2 * px + 1), np.uint8)
    return cv2.erode(mask.astype(np.uint8), kernel).astype(bool)


def motion(frames: np.ndarray, mask: np.ndarray) -> dict:
    """Median speed and direction of the DIS flow inside ``mask`` (eroded)."""
    flows = pair_flows(frames)
    inside = shrink_mask(eroded(mask), flows.shape[1:3])
    return flow_summary(flows[:, inside])


def detail(frames: np.ndarray, mask: np.ndarray) -> float:
    """RMS of the high frequencies inside ``mask`` (eroded), over all frames."""
    inside = eroded(mask)
    grey = _grey(frames)
    high = [g - cv2.GaussianBlur(g, (0, 0), DETAIL_SIGMA) for g in grey]
    return float(np.sqrt(np.mean([np.mean(h[inside] ** 2) for h in high])))


def steps(frames: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Mean absolute grey change inside ``mask`` from each frame to the next."""
    grey = _grey(frames)[:, mask]
    return np.abs(np.diff(grey, axis=0)).mean(axis=1)


def least_difference(frames: np.ndarray, mask: np.ndarray, window: int) -> float:
    """The least mean absolute difference inside ``mask`` between frames 1..window apart."""
    grey = _grey(frames)[:, mask]
    best = math.inf
    for lag in range(1, min(window, len(grey) - 1) + 1):
        best = min(best, float(np.abs(grey[lag:] - grey[:-lag]).mean(axis=1).min()))
    return best


def bank_change(frames: np.ndarray, background: np.ndarray, mask: np.ndarray) -> float:
    """The largest mean absolute difference from ``background`` outside ``mask`` (dilated)."""
    outside = ~cv2.dilate(mask.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    if not outside.any():
        return 0.0
    still = cv2.cvtColor(background, cv2.COLOR_BGR2GRAY).astype(np.float32)[outside]
    return float(max(np.abs(g[outside] - still).mean() for g in _grey(frames)))


def angle_between(a: float, b: float) -> float:
    """The unsigned difference of two directions in degrees, 0..180."""
    return abs((a - b + 180.0) % 360.0 - 180.0)


def acceptance(clip: np.ndarray, output: np.ndarray, mask: np.ndarray,
               background: np.ndarray, fps: float, expected: dict | None = None) -> dict:
    """Every number of the acceptance, the input's beside the output's, and whether each holds.

    ``expected`` (speed, direction_deg) replaces the input's motion as the target where the
    flow was edited (lines or --speed): the output must stream as asked, not as the clip did.
    """
    target = expected or motion(clip, mask)
    got = motion(output, mask)
    input_steps = steps(clip, mask)
    output_steps = steps(output, mask)
    window = int(round(2.0 * fps))
    report = {
        "speed": {"input": target["speed"], "output": got["speed"]},
        "direction_deg": {"input": target["direction_deg"], "output": got["direction_deg"],
                          "difference": angle_between(target["direction_deg"],
                                                      got["direction_deg"])},
        "detail": {"input": detail(clip, mask), "output": detail(output, mask)},
        "step": {"input_median": float(np.median(input_steps)),
                 "output_max": float(output_steps.max()) if len(output_steps) else 0.0},
        "repeat": {"window_frames": window, "least_difference": least_difference(
            output, mask, window), "limit": LIMITS["repeat"] * float(np.median(input_steps))},
        "banks": {"largest_change": bank_change(output, background, mask)},
    }
    report["holds"] = {
        "speed": abs(got["speed"] / max(target["speed"], 1e-9) - 1) <= LIMITS["speed"],
        "direction": report["direction_deg"]["difference"] <= LIMITS["direction_deg"],
        "detail": report["detail"]["output"] >= LIMITS["detail"] * report["detail"]["input"],
        "pops": report["step"]["output_max"] <= LIMITS["step"] * report["step"]["input_median"],
        "no_repeat": report["repeat"]["least_difference"] > report["repeat"]["limit"],
        "banks": report["banks"]["largest_change"] <= LIMITS["bank_levels"],
    }
    return report


def contrast_series(frames: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Each frame's Laplacian contrast (mean absolute Laplacian of grey) inside ``mask``
    (eroded): what breathes when the phases' ages come round together."""
    inside = eroded(mask)
    return np.array([np.abs(cv2.Laplacian(g, cv2.CV_32F))[inside].mean() for g in _grey(frames)])


def spread_series(frames: np.ndarray, mask: np.ndarray, blur: float = 6.0) -> np.ndarray:
    """Each frame's large-scale contrast: the standard deviation of its grey blurred by
    ``blur`` px inside ``mask`` (eroded), the puffs and swells a plain mix of phases washes
    out, which the Laplacian contrast (the fine detail) does not see."""
    inside = eroded(mask)
    return np.array([cv2.GaussianBlur(g, (0, 0), blur)[inside].std() for g in _grey(frames)])


def modulation_peak(series: np.ndarray, period: float) -> float:
    """Power of ``series``' spectrum at ``period`` frames (the bins next to it included, the
    largest taken) over the median power of the bins around it (2 to 8 away), the mean
    removed: about 1 for noise or a slow drift, far above for a rhythm of that period."""
    power = np.abs(np.fft.rfft(series - series.mean()))[1:] ** 2
    distance = np.abs(np.arange(1, len(power) + 1) - len(series) / period)
    around = power[(distance >= 2) & (distance <= 8)]
    return float(power[distance <= 1].max() / max(float(np.median(around)), 1e-12))


def mirror_correlation(frames: np.ndarray, mask: np.ndarray, columns: slice,
                       reach: int = 6, rows: int = 24) -> float:
    """How much the band ``columns`` looks like its own mirror image: the largest of
    :func:`mirror_correlations`. A reflection at the fold gives 1; a reflection carried in by
    the flow passes a given place in some frames."""
    found = mirror_correlations(frames, mask, columns, reach, rows)
    return float(found.max()) if len(found) else 0.0


def mirror_correlations(frames: np.ndarray, mask: np.ndarray, columns: slice,
                        reach: int = 6, rows: int = 24) -> np.ndarray:
    """The correlations, over frames, fold columns and windows of ``rows`` rows, of the band
    ``columns``' high frequencies ``reach`` pixels either side of the fold read outwards,
    inside ``mask`` (eroded). The largest of thousands of windows is noisy (a bank's edge
    across a window correlates by chance); a high quantile tells a fold that recurs."""
    inside = eroded(mask)[:, columns]
    found = []
    for grey in _grey(frames):
        band = (grey - cv2.GaussianBlur(grey, (0, 0), DETAIL_SIGMA))[:, columns]
        for fold in range(reach, band.shape[1] - reach):
            left = band[:, fold - reach:fold][:, ::-1]
            right = band[:, fold + 1:fold + 1 + reach]
            both = inside[:, fold - reach:fold][:, ::-1] & inside[:, fold + 1:fold + 1 + reach]
            for top in range(0, band.shape[0] - rows + 1, rows // 2):
                window = both[top:top + rows]
                if window.sum() >= rows * reach // 2:
                    a, b = left[top:top + rows][window], right[top:top + rows][window]
                    found.append(float(np.corrcoef(a, b)[0, 1]))
    return np.array(found)
