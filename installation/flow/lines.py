"""Flow lines: the LINES.json document, the dense field they define, and lines traced in a field.

``{"lines": [{"points": [[x, y], ...], "speed": PX_PER_FRAME}, ...]}``: each line is a
polyline in source pixels that the water follows from its first point to its last, at
``speed`` pixels a frame (optional: the clip's own median speed). A dense field is the lines'
tangents weighted by inverse distance (to the fourth power, so the nearest line rules and
lines far away only break ties), their speeds weighted alike. Editing the lines edits the flow:
bend a line and the texture follows the bend.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from installation.errors import UserError

MAX_LINES = 256
MAX_POINTS = 10_000     # of all lines together
MAX_SPEED = 500.0       # pixels a frame


@dataclass(frozen=True)
class FlowLine:
    points: np.ndarray          # (k, 2) float64, x right, y down, source pixels
    speed: float | None = None  # pixels a frame; None: the clip's median speed

    def to_json(self) -> dict:
        doc = {"points": [[round(float(x), 2), round(float(y), 2)] for x, y in self.points]}
        if self.speed is not None:
            doc["speed"] = round(float(self.speed), 4)
        return doc


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise UserError(f"{where} must be a finite number, not {value!r}")
    return float(value)


def parse_lines(doc, size: tuple[int, int], where: str = "LINES.json") -> list[FlowLine]:
    """Validate a parsed LINES.json against the picture ``size`` (w, h).

    Every point must lie in the picture (its edges included); a line needs two distinct points;
    a speed must be a positive finite number. The first problem found is raised as one line.
    """
    w, h = size
    if not isinstance(doc, dict) or not isinstance(doc.get("lines"), list) or not doc["lines"]:
        raise UserError(f'{where}: needs a non-empty "lines" list, e.g. '
                        '{"lines": [{"points": [[0, 50], [100, 60]], "speed": 2}]}')
    if len(doc["lines"]) > MAX_LINES:
        raise UserError(f"{where}: {len(doc['lines'])} lines; at most {MAX_LINES}")
    lines, total = [], 0
    for k, entry in enumerate(doc["lines"]):
        at = f"{where}: lines[{k}]"
        if not isinstance(entry, dict) or not isinstance(entry.get("points"), list):
            raise UserError(f'{at} needs "points": [[x, y], ...]')
        unknown = set(entry) - {"points", "speed"}
        if unknown:
            raise UserError(f"{at} has unknown keys {sorted(unknown)}; a line has points and "
                            "speed")
        total += len(entry["points"])
        if total > MAX_POINTS:
            raise UserError(f"{where}: more than {MAX_POINTS} points in all")
        points = []
        for i, p in enumerate(entry["points"]):
            if not isinstance(p, list) or len(p) != 2:
                raise UserError(f"{at}.points[{i}] must be [x, y]")
            x, y = (_number(v, f"{at}.points[{i}]") for v in p)
            if not (0 <= x <= w and 0 <= y <= h):
                raise UserError(f"{at}.points[{i}] = [{x:g}, {y:g}] lies outside the {w}x{h} "
                                "picture; every point must be within it")
            points.append((x, y))
        pts = np.array(points, np.float64).reshape(-1, 2)
        if len(pts) < 2 or not np.any(np.hypot(*np.diff(pts, axis=0).T) > 0):
            raise UserError(f"{at} needs at least two distinct points (the way the water goes)")
        speed = entry.get("speed")
        if speed is not None:
            speed = _number(speed, f"{at}.speed")
            if not 0 < speed <= MAX_SPEED:
                raise UserError(f"{at}.speed is {speed:g}; it must be greater than 0 and at most "
                                f"{MAX_SPEED:g} pixels a frame")
        lines.append(FlowLine(pts, speed))
    return lines


def field_from_lines(lines: list[FlowLine], size: tuple[int, int], shape: tuple[int, int],
                     default_speed: float) -> np.ndarray:
    """The dense field the lines define: (rows, cols, 2) source pixels a frame on a grid of
    ``shape`` cells over the picture ``size`` (w, h), sampled at cell centres."""
    w, h = size
    rows, cols = shape
    gy, gx = np.mgrid[0:rows, 0:cols].astype(np.float64)
    p = np.stack([(gx + 0.5) * w / cols, (gy + 0.5) * h / rows], -1).reshape(-1, 1, 2)
    a = np.concatenate([line.points[:-1] for line in lines])
    b = np.concatenate([line.points[1:] for line in lines])
    speeds = np.concatenate([np.full(len(line.points) - 1, line.speed or default_speed)
                             for line in lines])
    seg = b - a
    length = np.hypot(seg[:, 0], seg[:, 1])
    keep = length > 0
    a, seg, length, speeds = a[keep], seg[keep], length[keep], speeds[keep]
    tangent = seg / length[:, None]
    soft = 0.02 * math.hypot(w, h)  # a line's own pixels do not get an infinite weight
    direction = np.zeros((len(p), 2))
    speed = np.zeros(len(p))
    total = np.zeros(len(p))
    for start in range(0, len(a), 64):  # segments in blocks: memory stays cells x 64
        s = slice(start, start + 64)
        t = np.clip(np.einsum("psk,sk->ps", p - a[s], seg[s]) / (length[s] ** 2), 0, 1)
        nearest = a[s] + t[..., None] * seg[s]
        d2 = np.sum((p - nearest) ** 2, axis=-1)
        weight = 1.0 / (d2 + soft * soft) ** 2
        direction += weight @ tangent[s]
        speed += weight @ speeds[s]
        total += weight.sum(axis=1)
    norm = np.maximum(np.hypot(direction[:, 0], direction[:, 1]), 1e-12)
    field = direction / norm[:, None] * (speed / total)[:, None]
    return field.reshape(rows, cols, 2).astype(np.float32)


def lines_from_field(field: np.ndarray, inside: np.ndarray, size: tuple[int, int],
                     count: int = 8) -> list[FlowLine]:
    """Streamlines of a field (rows, cols, 2) through its flowing cells ``inside``: LINES.json
    of what the clip does, to edit and give back with ``--lines``.

    Seeds lie on a grid of about ``count`` x ``count`` over the picture; a seed near a line
    already traced is skipped; each line is traced upstream and downstream in steps of half a
    cell (midpoint rule) until it leaves the flowing area.
    """
    w, h = size
    rows, cols = inside.shape
    cell = np.array([w / cols, h / rows])
    spacing = max(w, h) / count
    taken: list[np.ndarray] = []
    lines = []
    for sy in np.arange(spacing / 2, h, spacing):
        for sx in np.arange(spacing / 2, w, spacing):
            seed = np.array([sx, sy])
            if not _inside(seed, inside, cell) or any(
                    np.min(np.hypot(*(pts - seed).T)) < spacing / 2 for pts in taken):
                continue
            back = _trace(seed, field, inside, cell, -1.0)
            ahead = _trace(seed, field, inside, cell, 1.0)
            pts = np.concatenate([back[::-1], ahead[1:]])
            if len(pts) < 3:
                continue
            taken.append(pts)
            speeds = [np.hypot(*_sample(field, q, cell)) for q in pts]
            lines.append(FlowLine(pts[:: max(1, len(pts) // 24)], float(np.median(speeds))))
    return lines


def _inside(q: np.ndarray, inside: np.ndarray, cell: np.ndarray) -> bool:
    c, r = np.floor(q / cell).astype(int)
    return 0 <= r < inside.shape[0] and 0 <= c < inside.shape[1] and bool(inside[r, c])


def _sample(field: np.ndarray, q: np.ndarray, cell: np.ndarray) -> np.ndarray:
    c, r = np.clip((q / cell).astype(int), 0, np.array(field.shape[1::-1]) - 1)
    return field[r, c].astype(np.float64)


def _trace(seed: np.ndarray, field: np.ndarray, inside: np.ndarray, cell: np.ndarray,
           sign: float) -> np.ndarray:
    step = 0.5 * float(cell.min())
    limit = int(2 * sum(field.shape[:2]))  # twice across the grid: a whirl ends too
    pts = [seed]
    q = seed
    for _ in range(limit):
        v = _sample(field, q, cell)
        norm = np.hypot(*v)
        if norm < 1e-6:
            break
        mid = q + sign * 0.5 * step * v / norm
        v = _sample(field, mid, cell)
        norm = np.hypot(*v)
        if norm < 1e-6:
            break
        q = q + sign * step * v / norm
        if not _inside(q, inside, cell):
            break
        pts.append(q)
    return np.array(pts)
