"""``--plot``: the distance, probability and future-cost matrices side by side in one PNG, and
the regions drawn over a frame (``regions --plot``)."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from installation.errors import CannotWrite, UserError
from installation.files import write_file
from installation.regions.region import Region
from installation.texture.analysis import Analysis

PANEL = 420  # pixels per matrix panel
MARGIN = 48


def _panel(values: np.ndarray, title: str, log: bool = False) -> np.ndarray:
    v = values.astype(np.float64)
    finite = np.isfinite(v)
    if log:
        v = np.log10(np.where(finite & (v > 0), v, np.nan))
        finite = np.isfinite(v)
    lo, hi = (np.nanpercentile(v[finite], [1, 99]) if finite.any() else (0.0, 1.0))
    scaled = np.zeros(v.shape, np.uint8)
    if hi > lo:
        scaled[finite] = np.clip((v[finite] - lo) / (hi - lo) * 255, 0, 255).astype(np.uint8)
    img = cv2.applyColorMap(scaled, cv2.COLORMAP_VIRIDIS)
    img[~finite] = 0  # forbidden / impossible: black
    img = cv2.resize(img, (PANEL, PANEL), interpolation=cv2.INTER_NEAREST)
    canvas = np.full((PANEL + 2 * MARGIN, PANEL + MARGIN, 3), 255, np.uint8)
    canvas[MARGIN:MARGIN + PANEL, MARGIN:] = img
    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(canvas, title, (MARGIN, 30), font, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
    n = values.shape[0]
    cv2.putText(canvas, f"to frame j (0..{n - 1})", (MARGIN, MARGIN + PANEL + 30), font, 0.45,
                (0, 0, 0), 1, cv2.LINE_AA)
    side = np.full((MARGIN, PANEL, 3), 255, np.uint8)
    cv2.putText(side, f"from frame i (0..{n - 1})", (4, 30), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    side = cv2.rotate(side, cv2.ROTATE_90_COUNTERCLOCKWISE)
    canvas[MARGIN:MARGIN + PANEL, :MARGIN] = side
    return canvas


def write_analysis_plot(analysis: Analysis, path: str) -> None:
    """One labelled PNG: D (frame distances), P (jump probabilities, log scale) and F (future
    cost); black marks +inf (forbidden jumps, the dead end)."""
    panels = [
        _panel(analysis.distance, "D: distance between frames"),
        _panel(analysis.prob, "P: transition probability (log10)", log=True),
        _panel(analysis.future_matrix(), "F: future cost of i -> j"),
    ]
    write_image(path, np.concatenate(panels, axis=1))


def check_image_path(path: str) -> None:
    """Refuse a ``--plot`` path before any work: OpenCV raises its own error for a name it has
    no writer for, and would block on a FIFO."""
    target = Path(path)
    if target.exists() and not target.is_file():
        raise UserError(f"{path}: not a regular file (a folder, a device or a pipe); give a "
                        "file name ending in .png")
    if not cv2.haveImageWriter(path):
        raise UserError(f"{path}: unknown image type; give a file name ending in .png or .jpg")


def write_image(path: str, img: np.ndarray) -> None:
    """Every ``--plot``: an image file at ``path``, or one line saying why not."""
    check_image_path(path)
    try:  # encoded here and written whole by the atomic writer: cv2.imwrite would leave a
        # torn file on a full disk, and libpng's own complaint on stderr
        ok, data = cv2.imencode(Path(path).suffix, img)
    except cv2.error as exc:
        raise CannotWrite(f"{path}: cannot encode the image ({exc.err})") from None
    if not ok:
        raise CannotWrite(f"{path}: cannot encode the image as {Path(path).suffix}")
    write_file(path, lambda fh: fh.write(data.tobytes()), binary=True)


def regions_overlay(frame: np.ndarray, regions: list[Region]) -> np.ndarray:
    """A frame with each region tinted and outlined, labelled with its id (``regions --plot``)."""
    out = frame.copy()
    colors = [(60, 200, 255), (255, 120, 60), (120, 255, 120), (220, 80, 220), (80, 80, 255),
              (255, 255, 80), (160, 160, 255), (80, 200, 160)]
    for r in regions:
        c = np.array(colors[(r.id - 1) % len(colors)], np.float32)
        out[r.mask] = (0.55 * out[r.mask] + 0.45 * c).astype(np.uint8)
        contours, _ = cv2.findContours(r.mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                       cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(out, contours, -1, tuple(int(v) for v in c), 1)
        x, y, _, _ = r.bbox
        cv2.putText(out, f"region {r.id}", (x + 2, y + 12), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (255, 255, 255), 1, cv2.LINE_AA)
    return out
