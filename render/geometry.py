"""Aspect-correct placement of a source picture in an output: letterbox or crop.

Pure arithmetic, kept apart from GL so the geometry can be tested exactly. Rectangles are in
image orientation: ``y`` counts rows from the top, as in a numpy array.
"""
from __future__ import annotations

from dataclasses import dataclass

from .errors import RenderInputError

FITS = ("letterbox", "crop")


@dataclass(frozen=True, slots=True)
class Placement:
    """Where the picture goes: ``viewport`` (x, y, w, h) in output pixels and ``uv``
    (u0, v0, u1, v1), the part of the source shown there, in [0, 1] source coordinates."""

    viewport: tuple[int, int, int, int]
    uv: tuple[float, float, float, float]


def place(source: tuple[int, int], output: tuple[int, int], fit: str = "letterbox") -> Placement:
    """Place ``source`` (w, h) in ``output`` (W, H) keeping its aspect ratio.

    ``letterbox`` shows the whole source, centred, with black bars on the two sides that do not
    fit; ``crop`` fills the output and cuts the centre out of the source.
    """
    if fit not in FITS:
        raise ValueError(f"fit must be one of {FITS}, not {fit!r}")
    sw, sh = source
    ow, oh = output
    if min(sw, sh, ow, oh) <= 0:
        raise ValueError(f"sizes must be positive: source {source}, output {output}")
    if fit == "letterbox":
        scale = min(ow / sw, oh / sh)
        w, h = min(ow, round(sw * scale)), min(oh, round(sh * scale))
        return Placement(((ow - w) // 2, (oh - h) // 2, w, h), (0.0, 0.0, 1.0, 1.0))
    scale = max(ow / sw, oh / sh)
    du, dv = ow / (sw * scale), oh / (sh * scale)
    u0, v0 = (1.0 - du) / 2, (1.0 - dv) / 2
    return Placement((0, 0, ow, oh), (u0, v0, u0 + du, v0 + dv))


def inside(viewport: tuple[int, int, int, int] | None,
           canvas: tuple[int, int]) -> tuple[int, int, int, int]:
    """``viewport`` (x, y, w, h from the canvas's top left) checked to lie inside ``canvas``;
    None is the whole canvas."""
    if viewport is None:
        return (0, 0, *canvas)
    x, y, w, h = (int(v) for v in viewport)
    if w <= 0 or h <= 0 or x < 0 or y < 0 or x + w > canvas[0] or y + h > canvas[1]:
        raise RenderInputError(f"viewport {(x, y, w, h)} does not lie inside the "
                               f"{canvas[0]}x{canvas[1]} canvas; give x, y >= 0 and x + w, "
                               "y + h within it")
    return x, y, w, h


def seen_from(placement: Placement, viewport: tuple[int, int, int, int]) -> Placement:
    """The canvas placement seen from the viewport's origin: one projector's part of a
    picture spread over several (GL clips what lies outside)."""
    x, y, w, h = placement.viewport
    return Placement((x - viewport[0], y - viewport[1], w, h), placement.uv)
