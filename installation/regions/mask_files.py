"""Regions given as masks in files (the config's ``texture.regions = FILE`` and ``--masks``):
PNG masks or polygons in a JSON or TOML region file, honoured exactly; and the writer of one
mask per frame (``--masks-out``) in the PNG form the reader takes."""
from __future__ import annotations

import json
import tomllib
from pathlib import Path

import cv2
import numpy as np

from capture.clip_file import MAX_SIDE
from installation.errors import UserError
from installation.files import read_bounded, write_folder
from installation.regions.region import MODES, Region

MAX_REGIONS = 16  # given in a region file; each one is a texture of its own to analyse and draw
MAX_POINTS = 10_000  # of one polygon


def regions_from_config(spec: str, size: tuple[int, int]) -> list[Region]:
    """Regions given as masks: a comma-separated list of PNG files (white = inside), or a
    .json/.toml file ``{"regions": [{"mask": "a.png"} | {"polygon": [[x, y], ...]}, ...]}``
    (paths relative to that file). Honoured exactly: no threshold, no morphology. An entry of
    a region file may say how its region plays: ``"mode": "texture"`` (the default) or
    ``"flow"``."""
    path = Path(spec)
    if path.suffix.lower() in (".json", ".toml"):
        entries = _region_entries(path)
        wheres = [f"{spec}: regions[{k}]" for k in range(len(entries))]
        modes = [_entry_mode(e, where) for e, where in zip(entries, wheres)]
        masks = [_entry_mask(e, path.parent, size, where) for e, where in zip(entries, wheres)]
    else:
        masks = [read_mask(Path(p), size) for p in spec.split(",") if p]
        modes = ["texture"] * len(masks)
        if not masks:  # "," or "": no region at all, which played as none without a word
            raise UserError(f"{spec!r} names no mask; give PNG masks (comma-separated) or a "
                            ".json/.toml region file")
    if len(masks) > MAX_REGIONS:
        raise UserError(f"{spec}: {len(masks)} regions; at most {MAX_REGIONS} can play at once")
    return [Region(i + 1, m, mode) for i, (m, mode) in enumerate(zip(masks, modes))]


def check_region_file(path: Path) -> None:
    """Read the region file (or the one PNG mask) a gallery config names as a clip's analysis
    will, before any clip exists: what is wrong with it is one line at start, not a warning
    that every visitor clip cannot play. The clip's size is not known yet, so masks need only
    be readable and polygons lie within the largest picture's bounds."""
    if path.suffix.lower() not in (".json", ".toml"):
        entries, wheres, base = [{"mask": path.name}], [str(path)], path.parent
    else:
        entries, base = _region_entries(path), path.parent
        wheres = [f"{path}: regions[{k}]" for k in range(len(entries))]
    if len(entries) > MAX_REGIONS:
        raise UserError(f"{path}: {len(entries)} regions; at most {MAX_REGIONS} can play at once")
    for entry, where in zip(entries, wheres):
        _entry_mode(entry, where)
        if isinstance(entry, dict) and isinstance(entry.get("mask"), str):
            if cv2.imread(str(base / entry["mask"]), cv2.IMREAD_GRAYSCALE) is None:
                raise UserError(f"{base / entry['mask']}: not a readable PNG mask")
        elif isinstance(entry, dict) and "polygon" in entry:
            _polygon(entry["polygon"], (MAX_SIDE, MAX_SIDE), where)
        else:
            raise _neither(where)


def _entry_mode(entry, where: str) -> str:
    """How a region file's entry plays: its ``mode``, ``"texture"`` where it gives none."""
    mode = entry.get("mode", "texture") if isinstance(entry, dict) else "texture"
    if mode not in MODES:
        raise UserError(f"{where}: mode must be " + " or ".join(f'"{m}"' for m in MODES)
                        + f", not {json.dumps(mode) if _plain(mode) else type(mode).__name__}")
    return mode


def _plain(value) -> bool:
    """Whether a value is short and plain enough to quote back in a one-line message."""
    return isinstance(value, (str, int, float, bool)) and len(str(value)) <= 40


def _region_entries(path: Path) -> list:
    """The ``regions`` list of a region file, or a ValueError naming the file and the problem."""
    try:
        text = read_bounded(path)
    except FileNotFoundError:
        raise UserError(f"{path}: no such region file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read the region file ({exc})") from None
    kind = "JSON" if path.suffix.lower() == ".json" else "TOML"
    try:
        data = json.loads(text) if kind == "JSON" else tomllib.loads(text)
    except RecursionError:
        raise UserError(f"{path}: nested too deeply to read; a region file is "
                        "{\"regions\": [...]} with a list of points per polygon") from None
    except ValueError as exc:  # JSONDecodeError, TOMLDecodeError
        raise UserError(f"{path}: not valid {kind} ({exc})") from None
    entries = data.get("regions") if isinstance(data, dict) else None
    if not isinstance(entries, list) or not entries:
        raise UserError(f"{path}: needs a non-empty 'regions' list at the top level, e.g. "
                        "{\"regions\": [{\"polygon\": [[0, 0], [50, 0], [50, 40]]}]}")
    if len(entries) > MAX_REGIONS:
        raise UserError(f"{path}: {len(entries)} regions; at most {MAX_REGIONS} can play at once")
    return entries


def _entry_mask(entry, base: Path, size: tuple[int, int], where: str) -> np.ndarray:
    if isinstance(entry, dict) and isinstance(entry.get("mask"), str):
        return read_mask(base / entry["mask"], size)
    if isinstance(entry, dict) and "polygon" in entry:
        mask = np.zeros(size[::-1], np.uint8)
        cv2.fillPoly(mask, [_polygon(entry["polygon"], size, where)], 1)
        return mask.astype(bool)
    raise _neither(where)


def _neither(where: str) -> UserError:
    return UserError(f"{where}: each region needs 'mask' (a PNG file name) or 'polygon' "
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
        raise UserError(f"{where}: a polygon needs at least three [x, y] points (numbers) and "
                        f"at most {MAX_POINTS:,}")
    pts = np.asarray(points, np.float64)
    inside = (np.isfinite(pts).all() and (pts[:, 0] >= -w).all() and (pts[:, 0] <= 2 * w).all()
              and (pts[:, 1] >= -h).all() and (pts[:, 1] <= 2 * h).all())
    if not inside:
        raise UserError(f"{where}: polygon points must lie within the {w}x{h} picture or at "
                        f"most one picture size beyond its edges (x from {-w} to {2 * w}, "
                        f"y from {-h} to {2 * h})")
    return np.round(pts).astype(np.int32)


def read_mask(path: Path, size: tuple[int, int]) -> np.ndarray:
    """One PNG mask (white = inside) of exactly ``size`` (w, h), honoured exactly; a
    ValueError naming the file when it cannot be read or has another size."""
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise UserError(f"{path}: not a readable PNG mask")
    if img.shape[::-1] != tuple(size):
        raise UserError(f"{path}: mask is {img.shape[1]}x{img.shape[0]}, the clip is "
                        f"{size[0]}x{size[1]}; draw the mask at the clip's size")
    return img > 127


def write_masks(folder: str | Path, masks) -> int:
    """Write one 8-bit PNG per frame into ``folder`` (created if missing): ``NNNNNN.png`` from
    000000, 255 = subject, 0 = not, the frame's size; what ``--masks`` and a region file read
    back. Returns how many were written. A write that fails (a full disk, a folder that takes
    no files) removes the masks this call wrote and raises CannotWrite saying where
    (:func:`installation.files.write_folder`)."""
    def encoded():
        for index, mask in enumerate(masks):
            image = np.where(np.asarray(mask) > 0, 255, 0).astype(np.uint8)
            ok, data = cv2.imencode(".png", image)
            if not ok:
                raise ValueError(f"mask {index} ({image.shape}) cannot be encoded as PNG")
            yield f"{index:06d}.png", data.tobytes()
    return write_folder(folder, encoded(), "mask")
