"""Regions of the picture that loop independently: found from motion, or given in the config.

A waterfall beside a swaying tree needs two textures: one global texture would have to wait for
both to repeat together. Automatic regions come from per-pixel temporal variance: threshold
(Otsu on the standard deviation, above a noise floor), a morphological close and dilation so a
moving object's whole swept area is one blob, connected components, and components smaller than
``min_area`` merged into their nearest neighbour. What is left is a static background.
"""
from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

NOISE_STD = 4.0  # grey-level standard deviation that sensor and JPEG noise stay under
MAX_FEATHER_PX = 256.0  # soft edge of a region mask; a wider Gaussian only costs time


@dataclass(frozen=True)
class Region:
    id: int
    mask: np.ndarray  # bool H x W

    @property
    def bbox(self) -> tuple[int, int, int, int]:
        """[x, y, w, h] of the mask."""
        x, y, w, h = cv2.boundingRect(self.mask.astype(np.uint8))
        return int(x), int(y), int(w), int(h)


def temporal_std(frames: np.ndarray, step: int = 1) -> np.ndarray:
    """Per-pixel standard deviation of the grey level over the clip (every ``step``-th frame)."""
    acc = acc2 = None
    count = 0
    for frame in frames[::step]:
        g = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY).astype(np.float64)
        acc = g if acc is None else acc + g
        acc2 = g * g if acc2 is None else acc2 + g * g
        count += 1
    mean = acc / count
    return np.sqrt(np.maximum(acc2 / count - mean * mean, 0.0)).astype(np.float32)


def find_regions(frames: np.ndarray, min_area: float = 0.01, dilate_px: int | None = None,
                 max_regions: int = 8) -> list[Region]:
    """Moving regions, largest first, ids from 1 (0 is the static background)."""
    h, w = frames.shape[1:3]
    std = temporal_std(frames, step=max(1, len(frames) // 200))
    scaled = np.clip(std * (255.0 / max(float(std.max()), 1e-6)), 0, 255).astype(np.uint8)
    otsu, _ = cv2.threshold(scaled, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    level = max(otsu * float(std.max()) / 255.0, NOISE_STD)
    moving = (std > level).astype(np.uint8)
    radius = dilate_px if dilate_px is not None else max(2, round(0.02 * max(w, h)))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    moving = cv2.morphologyEx(moving, cv2.MORPH_CLOSE, kernel)
    moving = cv2.dilate(moving, kernel)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(moving, connectivity=8)
    areas = stats[1:, cv2.CC_STAT_AREA]
    if areas.size == 0:
        return []
    order = np.argsort(-areas) + 1
    big = [int(k) for k in order if stats[k, cv2.CC_STAT_AREA] >= min_area * w * h][:max_regions]
    if not big:
        big = [int(order[0])]
    merged = _merge_small(labels, big, [int(k) for k in order if int(k) not in big])
    return [Region(i + 1, _fill_holes(merged == k)) for i, k in enumerate(big)]


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    """A region is its outline filled: a still patch inside a moving area belongs to it."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    filled = np.zeros(mask.shape, np.uint8)
    cv2.drawContours(filled, contours, -1, 1, thickness=cv2.FILLED)
    return filled.astype(bool) | mask


def _merge_small(labels: np.ndarray, big: list[int], small: list[int]) -> np.ndarray:
    """Relabel each small component as the big one nearest to it."""
    if not small:
        return labels
    out = labels.copy()
    dists = []
    for k in big:
        dists.append(cv2.distanceTransform((labels != k).astype(np.uint8), cv2.DIST_L2, 3))
    nearest = np.asarray(big)[np.argmin(np.stack(dists), axis=0)]
    for k in small:
        sel = labels == k
        out[sel] = nearest[sel]
    return out


MAX_REGIONS = 16  # given in a region file; each one is a texture of its own to analyse and draw
MAX_POINTS = 10_000  # of one polygon


def regions_from_config(spec: str, size: tuple[int, int]) -> list[Region]:
    """Regions given as masks: a comma-separated list of PNG files (white = inside), or a
    .json/.toml file ``{"regions": [{"mask": "a.png"} | {"polygon": [[x, y], ...]}, ...]}``
    (paths relative to that file). Honoured exactly: no threshold, no morphology."""
    path = Path(spec)
    if path.suffix.lower() in (".json", ".toml"):
        entries = _region_entries(path)
        masks = [_entry_mask(e, path.parent, size, f"{spec}: regions[{k}]")
                 for k, e in enumerate(entries)]
    else:
        masks = [_png_mask(Path(p), size) for p in spec.split(",") if p]
    if len(masks) > MAX_REGIONS:
        raise ValueError(f"{spec}: {len(masks)} regions; at most {MAX_REGIONS} can play at once")
    return [Region(i + 1, m) for i, m in enumerate(masks)]


def _region_entries(path: Path) -> list:
    """The ``regions`` list of a region file, or a ValueError naming the file and the problem."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"{path}: no such region file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the region file ({exc})") from None
    kind = "JSON" if path.suffix.lower() == ".json" else "TOML"
    try:
        data = json.loads(text) if kind == "JSON" else tomllib.loads(text)
    except RecursionError:
        raise ValueError(f"{path}: nested too deeply to read; a region file is "
                         "{\"regions\": [...]} with a list of points per polygon") from None
    except ValueError as exc:  # JSONDecodeError, TOMLDecodeError
        raise ValueError(f"{path}: not valid {kind} ({exc})") from None
    entries = data.get("regions") if isinstance(data, dict) else None
    if not isinstance(entries, list) or not entries:
        raise ValueError(f"{path}: needs a non-empty 'regions' list at the top level, e.g. "
                         "{\"regions\": [{\"polygon\": [[0, 0], [50, 0], [50, 40]]}]}")
    if len(entries) > MAX_REGIONS:
        raise ValueError(f"{path}: {len(entries)} regions; at most {MAX_REGIONS} can play at once")
    return entries


def _entry_mask(entry, base: Path, size: tuple[int, int], where: str) -> np.ndarray:
    if isinstance(entry, dict) and isinstance(entry.get("mask"), str):
        return _png_mask(base / entry["mask"], size)
    if isinstance(entry, dict) and "polygon" in entry:
        mask = np.zeros(size[::-1], np.uint8)
        cv2.fillPoly(mask, [_polygon(entry["polygon"], size, where)], 1)
        return mask.astype(bool)
    raise ValueError(f"{where}: each region needs 'mask' (a PNG file name) or 'polygon' "
                     "([[x, y], ...])")


def _polygon(points, size: tuple[int, int], where: str) -> np.ndarray:
    """Pixel points of a polygon: 3 to MAX_POINTS [x, y] numbers, within one picture size of
    the picture (a polygon may reach past the edges, not to coordinates that overflow)."""
    w, h = size
    ok = (isinstance(points, list) and 3 <= len(points) <= MAX_POINTS
          and all(isinstance(p, list) and len(p) == 2 and
                  all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in p)
                  for p in points))
    if not ok:
        raise ValueError(f"{where}: a polygon needs at least three [x, y] points (numbers) and "
                         f"at most {MAX_POINTS:,}")
    pts = np.asarray(points, np.float64)
    inside = (np.isfinite(pts).all() and (pts[:, 0] >= -w).all() and (pts[:, 0] <= 2 * w).all()
              and (pts[:, 1] >= -h).all() and (pts[:, 1] <= 2 * h).all())
    if not inside:
        raise ValueError(f"{where}: polygon points must lie within the {w}x{h} picture or at "
                         f"most one picture size beyond its edges (x from {-w} to {2 * w}, "
                         f"y from {-h} to {2 * h})")
    return np.round(pts).astype(np.int32)


def _png_mask(path: Path, size: tuple[int, int]) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ValueError(f"{path}: not a readable PNG mask")
    if img.shape[::-1] != tuple(size):
        raise ValueError(f"{path}: mask is {img.shape[1]}x{img.shape[0]}, the clip is "
                         f"{size[0]}x{size[1]}; draw the mask at the clip's size")
    return img > 127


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
