"""Flow-map synthesis, the part that is not GL: the plan of a flow region and its phase clock.

Two phases half a period apart each carry a source picture along the field for one period;
their triangle weights sum to 1 and a phase restarts (identity map, a new source) exactly when
its weight is 0, so the output never pops and loops only if the same sources came back. Each
restart draws a new source frame of the clip (seeded), never one of the last few, so the output
does not repeat: with a period of at least 2 s, no picture comes back within 2 s. A source is
a real frame of the clip, so its detail is the input's; the blend keeps that detail (see
``render/shaders/flow_blend.frag.glsl``).

A source picture is padded on every side by ``margin`` pixels, and everything outside the
flowing area is replaced by the flowing texture mirrored in through the nearest flowing pixel:
a map that has travelled upstream beyond the area (the inflow at a picture edge, or a trace
that crosses a bank) still reads water, moving the right way.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as dataclass_field

import cv2
import numpy as np

MAX_SPEED_GAIN = 2.0   # the controller may speed the flow up this much; the padding covers it
REFLECTIONS = 16       # mirror steps to bring a padded pixel into a narrow flowing area
AVOID_RECENT = 4       # restarts before a source frame may be drawn again
# The shader reads a source bilinearly at the map's sub-pixel positions: at a fraction t of a
# pixel that scales a frequency w by |1 - t + t e^(-iw)|, on average (t uniform) an energy of
# 1 - (1 - cos w) / 3 per axis, a third at the Nyquist frequency: sharp detail would fade. Each
# source is pre-sharpened per axis by [-a, 1 + 2a, -a] (gain 1 + 2a (1 - cos w)), which gives
# back that average: a = 0.15 matches it within 6% up to half the Nyquist frequency and gives
# 1.6 of the 1.7 asked at the Nyquist frequency.
PRESHARPEN = 0.15
_PRESHARPEN = np.array([-PRESHARPEN, 1 + 2 * PRESHARPEN, -PRESHARPEN], np.float32)


@dataclass(frozen=True)
class FlowPlan:
    """What a flow region needs, at the clip's size (w, h)."""

    size: tuple[int, int]
    field: np.ndarray        # (rows, cols, 2) float32 source pixels a frame, extended
    mask: np.ndarray         # (h, w) bool, where it flows
    background: np.ndarray   # (h, w, 3) BGR uint8, the clip's still picture
    period: int              # frames, even
    speed: float             # the base factor on the field (``--speed``)
    margin: int              # padding of each source picture, pixels
    fill: tuple[np.ndarray, np.ndarray] = dataclass_field(repr=False)  # cv2.remap maps


def still_background(frames: np.ndarray, samples: int = 25) -> np.ndarray:
    """The per-pixel median of up to ``samples`` frames spread over the clip: the banks as
    they stand, without the sensor noise of any one frame."""
    picks = np.unique(np.linspace(0, len(frames) - 1, min(samples, len(frames))).astype(int))
    return np.median(frames[picks], axis=0).astype(np.uint8)


def fill_maps(mask: np.ndarray, margin: int) -> tuple[np.ndarray, np.ndarray]:
    """``cv2.remap`` maps from the padded picture into the flowing area.

    A padded pixel p outside the area reads q = 2 b - p, b its nearest flowing pixel (a mirror
    through the edge), repeated while q is still outside; what is left outside reads b.
    """
    h, w = mask.shape
    inside = np.pad(mask, margin, constant_values=False)
    _, labels = cv2.distanceTransformWithLabels((~inside).astype(np.uint8), cv2.DIST_L2, 5,
                                                labelType=cv2.DIST_LABEL_PIXEL)
    rows, cols = np.nonzero(inside)  # label k is the k-th inside pixel in scan order
    ys, xs = np.mgrid[0:inside.shape[0], 0:inside.shape[1]]
    qx, qy = xs.astype(np.int64), ys.astype(np.int64)
    for _ in range(REFLECTIONS):
        out = ~inside[qy, qx]
        if not out.any():
            break
        nearest = labels[qy[out], qx[out]] - 1
        bx, by = cols[nearest], rows[nearest]
        qx[out] = np.clip(2 * bx - qx[out], 0, inside.shape[1] - 1)
        qy[out] = np.clip(2 * by - qy[out], 0, inside.shape[0] - 1)
    out = ~inside[qy, qx]
    nearest = labels[qy[out], qx[out]] - 1
    qx[out], qy[out] = cols[nearest], rows[nearest]
    return (qx - margin).astype(np.float32), (qy - margin).astype(np.float32)


def make_plan(frames: np.ndarray, mask: np.ndarray, field: np.ndarray, period: int,
              speed: float = 1.0) -> FlowPlan:
    """The plan for ``frames`` flowing in ``mask`` along ``field`` (already extended), with a
    period of ``period`` frames at ``speed`` times the field."""
    h, w = mask.shape
    period = max(2, int(period) + int(period) % 2)
    top = float(np.hypot(field[..., 0], field[..., 1]).max())
    margin = int(math.ceil(top * speed * MAX_SPEED_GAIN * period)) + 2
    margin = min(margin, max(w, h))  # farther reads clamp to the padding's edge
    return FlowPlan(size=(w, h), field=field.astype(np.float32), mask=mask.astype(bool),
                    background=still_background(frames), period=period, speed=float(speed),
                    margin=margin,
                    fill=fill_maps(mask.astype(bool), margin))


def source_picture(plan: FlowPlan, frame: np.ndarray) -> np.ndarray:
    """A clip frame as a phase's source: padded, with the flowing texture mirrored outward,
    and pre-sharpened by :data:`PRESHARPEN` (see there)."""
    padded = cv2.remap(frame, *plan.fill, cv2.INTER_NEAREST)
    return cv2.sepFilter2D(padded, -1, _PRESHARPEN, _PRESHARPEN, borderType=cv2.BORDER_REFLECT)


def phase_age(t: int, phase: int, period: int) -> int:
    """Frames since ``phase`` last restarted at output frame ``t`` (phase 1 runs half a
    period ahead)."""
    return (t + phase * (period // 2)) % period


def triangle(age: int, period: int) -> float:
    """0 at a restart, 1 half a period later."""
    return 1.0 - abs(2.0 * age / period - 1.0)


class PhaseClock:
    """Which source each phase shows when: seeded, never a source of the last few restarts.

    Restarts come every half period, alternating phases: restart k is at frame
    ``start + k * period / 2``. Output starts at frame 0; phase 1 (half a period old then)
    restarted at frame :attr:`start` = -period/2, so a player warms it up by advecting that many
    frames first. Sources are drawn in restart order, when a restart is first asked for, so a
    player may ask ahead (to prepare the picture in time) without changing what is drawn.
    """

    def __init__(self, period: int, sources: int, seed: int = 0):
        self.period = period
        self.sources = sources
        self._rng = np.random.default_rng(seed)
        self.restarts: list[tuple[int, int, int]] = []  # (frame, phase, source), drawn so far

    @property
    def start(self) -> int:
        return -(self.period // 2)

    def restart(self, k: int) -> tuple[int, int, int]:
        """Restart ``k``: (frame, phase, source frame)."""
        while len(self.restarts) <= k:
            j = len(self.restarts)
            recent = {s for _, _, s in self.restarts[-min(AVOID_RECENT, self.sources - 1):]} \
                if self.sources > 1 else set()
            choices = [i for i in range(self.sources) if i not in recent]
            source = int(choices[int(self._rng.integers(len(choices)))])
            self.restarts.append((self.start + j * (self.period // 2), (j + 1) % 2, source))
        return self.restarts[k]

    def weights(self, t: int) -> tuple[float, float]:
        """Each phase's weight at output frame ``t``; they sum to 1."""
        return tuple(triangle(phase_age(t, k, self.period), self.period) for k in (0, 1))
