"""Flow-map synthesis, the part that is not GL: the plan of a flow region and its phase clock.

:data:`PHASES` phases each carry a source picture along the field for about a period; a phase
restarts (identity map, a new source) exactly when its weight is 0, so the output never pops.
Two phases restarting half a period apart made the picture breathe: a phase's detail changes
with its age (the map squeezes the texture, bilinear reads soften it by their sub-pixel
fraction), and with two phases every restart put the blend back at the same ages. Four phases
restart in turn at jittered intervals (a quarter period, +-:data:`JITTER`), so the blend always
mixes phases of spread ages and no restart rhythm is left to see; the blend also corrects each
phase's detail for its sub-pixel fraction and, by a gain measured on the clip
(:func:`detail_gains`), for its age (``render/shaders/flow_blend.frag.glsl``).

A source is a real frame of the clip, so its detail is the input's. Each restart draws one
(seeded) that was not drawn within :attr:`PhaseClock.reuse` output frames (10 s, or the clip's
length if shorter) and whose offset in time (source frame minus output frame: a phase shows
about the clip's frame ``t + offset`` at output frame t) is at least :data:`OFFSET_GAP` frames
from every other restart's: no two phases ever show the same moment of the clip, so no output
frame repeats another.

A source picture is padded on every side by ``margin`` pixels, and everything outside the
flowing area is the water that will flow in from there, taken from later frames of the clip
(:func:`~installation.flow.inflow.inflow_maps`): a map that has travelled upstream beyond the
area (the inflow at a picture edge) reads the texture that really came in, never a mirror
image of what is inside.
"""
from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from dataclasses import field as dataclass_field

import cv2
import numpy as np

from installation.flow.inflow import inflow_maps, read_linear
from installation.flow.mixing import (
    CALIBRATION_FRAMES,
    calibration_crop,
    calibration_greys,
    coherence,
    measure_area,
    mix_scale,
    mixing_samples,
    spread_scale,
)

MAX_SPEED_GAIN = 2.0   # the controller may speed the flow up this much; the padding covers it
PHASES = 4             # blended at once (render.flow_advect.PHASES)
JITTER = 0.3           # restart intervals: a quarter period times 1 +- this, uniformly
OFFSET_GAP = 3         # frames between any two restarts' offsets in time (no same moment twice)
REUSE_SECONDS = 10.0   # of output before a source frame may be drawn again
# The shader reads a source bilinearly at the map's sub-pixel positions: at a fraction t of a
# pixel that scales a frequency w by |1 - t + t e^(-iw)|, a loss that depends on the clip's
# spectrum. Each source carries its luma's change by a per-axis sharpening [-a, 1 + 2a, -a]
# (gain 1 + 2a (1 - cos w)), added by the blend in proportion to each read's t (1 - t); a is
# calibrated per clip (:func:`calibrate_sharpen`): the one in 0 .. SHARPEN_MAX whose reads at
# spread fractions keep the clip's own Laplacian contrast.
SHARPEN_MAX = 0.5
CALIBRATION_BISECTIONS = 10  # SHARPEN_MAX / 1024: well under a grey level of any change
GAIN_SIDE = 384         # pixels: the crop of the flowing area a phase's drift is measured on
GAIN_SOURCES = 4        # source pictures run through a life for it
GAIN_SMOOTH = 5         # ages the measured drift is averaged over (one source frame's noise)
MAX_GAIN = 2.0          # of a phase's detail gain, either way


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
    sharpen: float           # the per-axis sharpening a the blend adds by fraction
    fill: tuple[np.ndarray, ...] = dataclass_field(repr=False)  # inflow_maps: (k, x, y)
    gains: np.ndarray = dataclass_field(repr=False, default_factory=lambda: np.ones(1))
    # a phase's detail gain by its age in frames (detail_gains; the last for any older)
    mixing: np.ndarray = dataclass_field(repr=False,
                                         default_factory=lambda: np.zeros((0, PHASES), np.float32))
    # (samples, PHASES) of the clip's Laplacian, a row one place at PHASES moments (mixing_samples)
    coherence: float = 1.0  # of its local means in unrelated moments (mixing.coherence; 1: a
    # plain mix of the phases' local means)

    def gain(self, age: int) -> float:
        return float(self.gains[min(max(age, 0), len(self.gains) - 1)])

    def mix_scale(self, weights: tuple[float, ...]) -> float:
        """The blend's detail scale for ``weights``: :func:`mix_scale` on :attr:`mixing`."""
        return mix_scale(self.mixing, weights)

    def spread_scale(self, weights: tuple[float, ...]) -> float:
        """The blend's local means' scale for ``weights``: :func:`spread_scale`."""
        return spread_scale(self.coherence, weights)


def still_background(frames: np.ndarray, samples: int = 25) -> np.ndarray:
    """The per-pixel median of up to ``samples`` frames spread over the clip: the banks as
    they stand, without the sensor noise of any one frame."""
    picks = np.unique(np.linspace(0, len(frames) - 1, min(samples, len(frames))).astype(int))
    return np.median(frames[picks], axis=0).astype(np.uint8)


def make_plan(frames: np.ndarray, mask: np.ndarray, field: np.ndarray, period: int,
              speed: float = 1.0, beat: Callable[[], None] = lambda: None) -> FlowPlan:
    """The plan for ``frames`` flowing in ``mask`` along ``field`` (already extended), with a
    period of ``period`` frames at ``speed`` times the field; ``beat`` is called between its
    stages and within the long ones (tens of seconds on a loaded PC at 1080p: a gallery's
    analysis part that did not beat meanwhile was restarted as stuck)."""
    h, w = mask.shape
    period = max(2, int(period) + int(period) % 2)
    top = float(np.hypot(field[..., 0], field[..., 1]).max())
    life = period * (1 + JITTER)  # the longest a phase lives
    margin = int(math.ceil(top * speed * MAX_SPEED_GAIN * life)) + 2
    margin = min(margin, max(w, h))  # farther reads clamp to the padding's edge
    field = field.astype(np.float32)
    steps = int(math.ceil(MAX_SPEED_GAIN * speed * life)) + 2
    background = still_background(frames)
    beat()
    sharpen = calibrate_sharpen(frames, mask.astype(bool))
    beat()
    plan = FlowPlan(size=(w, h), field=field, mask=mask.astype(bool), background=background,
                    period=period, speed=float(speed), margin=margin, sharpen=sharpen,
                    fill=inflow_maps(mask.astype(bool), field, margin, steps, beat),
                    mixing=mixing_samples(frames, mask.astype(bool), PHASES),
                    coherence=coherence(frames, mask.astype(bool)))
    return replace(plan, gains=detail_gains(plan, frames, int(math.ceil(life)) + 1, beat))


def contrast(grey: np.ndarray, mask: np.ndarray) -> float:
    """The Laplacian contrast: mean absolute Laplacian of a grey picture inside ``mask``."""
    return float(np.abs(cv2.Laplacian(grey.astype(np.float32), cv2.CV_32F))[mask].mean())


def sharpening_delta(grey: np.ndarray, sharpen: float) -> np.ndarray:
    """What the per-axis sharpening by ``sharpen`` adds to a grey picture (float32)."""
    taps = np.array([-sharpen, 1 + 2 * sharpen, -sharpen], np.float32)
    grey = grey.astype(np.float32)
    return cv2.sepFilter2D(grey, -1, taps, taps, borderType=cv2.BORDER_REFLECT) - grey


def calibrate_sharpen(frames: np.ndarray, mask: np.ndarray) -> float:
    """The sharpening that gives bilinear reads back the clip's detail, measured on the clip:
    a crop of the flowing area in :data:`CALIBRATION_FRAMES` frames spread over the clip (the
    clip's mean detail: two frames of a clip whose detail varies frame to frame calibrated on
    those two, 5% over the mean on the coarse river fixture), read as the blend reads (the
    delta scaled by 3 (tx (1 - tx) + ty (1 - ty))) at fractions 0, 1/4, 1/2, 3/4 on each axis.

    The taps [-a, 1 + 2a, -a] on both axes add ``a P + a^2 Q`` (P the sum of the two axes'
    second differences, Q their product), and a read and the Laplacian are linear, so each
    read's Laplacian is ``L0 + weight (a L1 + a^2 L2)``: three remaps a read, any ``a`` then
    costs an add. The contrast grows with ``a``: bisected in 0 .. :data:`SHARPEN_MAX`.
    """
    crop = calibration_crop(mask)
    inside = measure_area(mask[crop])
    greys = calibration_greys(frames, crop)
    want = float(np.mean([contrast(g, inside) for g in greys]))
    h, w = greys[0].shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    second = np.array([-1.0, 2.0, -1.0], np.float32)
    one = np.array([0.0, 1.0, 0.0], np.float32)
    terms = []  # (weight, L0, L1, L2) inside, one a read
    for g in greys:
        along_x = cv2.sepFilter2D(g, -1, second, one, borderType=cv2.BORDER_REFLECT)
        along_y = cv2.sepFilter2D(g, -1, one, second, borderType=cv2.BORDER_REFLECT)
        both = cv2.sepFilter2D(g, -1, second, second, borderType=cv2.BORDER_REFLECT)
        for tx in (0.0, 0.25, 0.5, 0.75):
            for ty in (0.0, 0.25, 0.5, 0.75):
                laplacians = [cv2.Laplacian(cv2.remap(f, xx + tx, yy + ty, cv2.INTER_LINEAR,
                                                      borderMode=cv2.BORDER_REFLECT),
                                            cv2.CV_32F)[inside]
                              for f in (g, along_x + along_y, both)]
                terms.append((3 * (tx * (1 - tx) + ty * (1 - ty)), *laplacians))

    def excess(sharpen: float) -> float:
        got = np.mean([np.abs(l0 + weight * (sharpen * l1 + sharpen * sharpen * l2)).mean()
                       for weight, l0, l1, l2 in terms])
        return float(got) - want

    low, high = 0.0, SHARPEN_MAX
    if excess(low) >= 0 or excess(high) <= 0:
        return low if excess(low) >= 0 else high
    for _ in range(CALIBRATION_BISECTIONS):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if excess(middle) < 0 else (low, middle)
    return 0.5 * (low + high)


def detail_gains(plan: FlowPlan, frames, ages: int,
                 beat: Callable[[], None] = lambda: None) -> np.ndarray:
    """Each age's detail gain (float32, ``ages`` long): the clip's Laplacian contrast over that
    of one phase at that age, measured by running phases on the CPU as the shaders do.

    A phase's detail drifts with its age, for causes that depend on the clip: where the field
    is not quite the clip's own motion its map shears and squeezes the source more each frame
    (the coarse river's field is 3% slower by the banks: its phases' detail rose 8% over a
    life; the smoke fixture's field misses its swirls by a sixth: its rose a third), and an
    older map reads more of the padding. A squeeze gain from the map's Jacobian alone is
    wrong where the clip carries the same squeeze (smoke stretched by its own flow: it took
    15% off the smoke's detail), so the drift is measured instead: on a crop of the flowing
    area (:data:`GAIN_SIDE`), maps carried along the field from the identity as the advection
    pass carries them (a trace leaving the crop continues straight) read
    :data:`GAIN_SOURCES` source pictures with the blend's sharpening, and the gain is the
    crop's contrast in the clip over the phase's, smoothed over :data:`GAIN_SMOOTH` ages."""
    ys, xs = np.nonzero(plan.mask)
    w, h = plan.size
    half = GAIN_SIDE // 2
    x0 = min(max(0, int(np.median(xs)) - half), max(0, w - GAIN_SIDE))
    y0 = min(max(0, int(np.median(ys)) - half), max(0, h - GAIN_SIDE))
    x1, y1 = min(w, x0 + GAIN_SIDE), min(h, y0 + GAIN_SIDE)
    inside = measure_area(plan.mask[y0:y1, x0:x1])
    picks = np.unique(np.linspace(0, len(frames) - 1, CALIBRATION_FRAMES).round().astype(int))
    want = float(np.mean([contrast(cv2.cvtColor(np.asarray(frames[int(i)])[y0:y1, x0:x1],
                                                cv2.COLOR_BGR2GRAY), inside) for i in picks]))
    cy, cx = np.mgrid[y0:y1, x0:x1].astype(np.float32) + 0.5  # pixel centres, as the maps
    rows, cols = plan.field.shape[:2]
    v = cv2.remap(plan.field, cx * (cols / w) - 0.5, cy * (rows / h) - 0.5, cv2.INTER_LINEAR,
                  borderMode=cv2.BORDER_REPLICATE) * plan.speed
    ux, uy = cx - v[..., 0], cy - v[..., 1]  # where the advection reads the map
    kx = np.clip(ux, x0 + 0.5, x1 - 0.5)
    ky = np.clip(uy, y0 + 0.5, y1 - 0.5)
    maps = [(cx, cy)]
    for _ in range(ages - 1):
        mx, my = maps[-1]
        maps.append((cv2.remap(mx, kx - x0 - 0.5, ky - y0 - 0.5, cv2.INTER_LINEAR) + ux - kx,
                     cv2.remap(my, kx - x0 - 0.5, ky - y0 - 0.5, cv2.INTER_LINEAR) + uy - ky))
    # only the part of the padded sources the maps read is made (at 1080p a whole one is
    # 7 million pixels)
    left = max(0, int(min(m[0].min() for m in maps)) + plan.margin - 2)
    top = max(0, int(min(m[1].min() for m in maps)) + plan.margin - 2)
    right = int(max(m[0].max() for m in maps)) + plan.margin + 3
    bottom = int(max(m[1].max() for m in maps)) + plan.margin + 3
    window = (slice(top, bottom), slice(left, right))
    sources = np.unique(np.linspace(0, len(frames) - 1, GAIN_SOURCES + 2)[1:-1].astype(int))
    got = np.zeros(ages)
    for index in sources:
        beat()
        picture = source_picture(plan, frames, int(index), window)
        grey = cv2.cvtColor(picture[..., :3], cv2.COLOR_BGR2GRAY).astype(np.float32)
        sharp = picture[..., 3].astype(np.float32) - 128.0
        for age, (mx, my) in enumerate(maps):
            sx, sy = mx - 0.5 + plan.margin - left, my - 0.5 + plan.margin - top
            tx, ty = sx - np.floor(sx), sy - np.floor(sy)
            weight = 3.0 * (tx * (1 - tx) + ty * (1 - ty))
            read = (cv2.remap(grey, sx, sy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
                    + weight * cv2.remap(sharp, sx, sy, cv2.INTER_LINEAR,
                                         borderMode=cv2.BORDER_REPLICATE))
            got[age] += contrast(np.clip(np.rint(read), 0, 255), inside) / len(sources)
    kernel = np.ones(GAIN_SMOOTH) / GAIN_SMOOTH
    smooth = np.convolve(np.pad(got, GAIN_SMOOTH // 2, mode="edge"), kernel, mode="valid")
    return np.clip(want / np.maximum(smooth, 1e-6), 1 / MAX_GAIN, MAX_GAIN).astype(np.float32)


def source_picture(plan: FlowPlan, frames: np.ndarray, index: int,
                   window: tuple[slice, slice] = (slice(None), slice(None))) -> np.ndarray:
    """Clip frame ``index`` as a phase's source, BGRA: padded with the water that flows in
    (:func:`inflow_maps`; from frames later in the clip, wrapping round at its end); the alpha
    is 128 plus the luma's change by the plan's sharpening (see :data:`SHARPEN_MAX`), which
    the blend adds as much as each read's sub-pixel fraction needs. ``window`` (rows, columns
    of the padded picture) makes only that part of it."""
    ahead, qx, qy = (part[window] for part in plan.fill)
    padded = read_linear(frames, (index + ahead) % len(frames), qx, qy)
    delta = sharpening_delta(cv2.cvtColor(padded, cv2.COLOR_BGR2GRAY), plan.sharpen)
    delta = np.clip(np.rint(delta + 128.0), 0, 255).astype(np.uint8)
    return np.dstack([padded, delta])


def window(age: int, life: int) -> float:
    """A phase's weight before normalising: 0 at its restarts, 1 half its life later, smooth."""
    return math.sin(math.pi * age / life) ** 2


class PhaseClock:
    """When each phase restarts and with which source: seeded, reproducible.

    Restart j is at frame ``T_j``, phase ``j % PHASES``; ``T_0`` = :attr:`start` (before output
    frame 0, so a player warms up by advecting from there) and each interval is a quarter
    period times 1 +- :data:`JITTER`. A phase lives from one of its restarts to its next, four
    restarts later. Restarts and sources are drawn in order when first asked for, so a player
    may ask ahead (to prepare a picture in time) without changing what is drawn. ``reuse`` is
    the number of output frames before a source may be drawn again (10 s at ``fps``, or the
    clip's length if that is shorter).
    """

    def __init__(self, period: int, sources: int, seed: int = 0, fps: float = 30.0):
        self.period = period
        self.sources = sources
        self.reuse = min(int(round(REUSE_SECONDS * fps)), sources)
        self._rng = np.random.default_rng(seed)
        self._times = [self.start]
        self.restarts: list[tuple[int, int, int]] = []  # (frame, phase, source), drawn so far

    @property
    def start(self) -> int:
        return -int(round(0.75 * self.period))

    def _time(self, j: int) -> int:
        while len(self._times) <= j:
            quarter = self.period / PHASES
            step = quarter * (1.0 + JITTER * (2.0 * float(self._rng.random()) - 1.0))
            self._times.append(self._times[-1] + max(2, int(round(step))))
        return self._times[j]

    def restart(self, j: int) -> tuple[int, int, int]:
        """Restart ``j``: (frame, phase, source frame)."""
        while len(self.restarts) <= j:
            k = len(self.restarts)
            t = self._time(k)
            self.restarts.append((t, k % PHASES, self._draw(t)))
        return self.restarts[j]

    def _draw(self, t: int) -> int:
        """A source for a restart at frame ``t``: none drawn within :attr:`reuse` frames, and
        an offset in time :data:`OFFSET_GAP` from every restart whose offsets could meet it
        (within the clip's length); the first rule gives way only if it leaves nothing (a
        clip shorter than the restarts it must cover), the second before it."""
        recent = [(tr, s) for tr, _, s in self.restarts if t - tr < self.sources]
        candidates = np.arange(self.sources)
        fresh = ~np.isin(candidates, [s for tr, s in recent if t - tr < self.reuse])
        offsets = np.array([s - tr for tr, s in recent], np.int64)
        apart = np.ones(self.sources, bool)
        if len(offsets):
            gap = np.abs((candidates - t)[:, None] - offsets[None, :]).min(axis=1)
            apart = gap >= OFFSET_GAP
        for allowed in (fresh & apart, fresh):
            if allowed.any():
                choices = candidates[allowed]
                return int(choices[int(self._rng.integers(len(choices)))])
        last = {s: tr for tr, s in recent}  # nothing fresh: the least recently drawn
        return min(range(self.sources), key=lambda s: last.get(s, self.start - self.sources))

    def weights(self, t: int) -> tuple[float, ...]:
        """Each phase's weight at output frame ``t`` (at or after frame 0); they sum to 1."""
        raw = []
        for phase in range(PHASES):
            j = self._current(phase, t)
            raw.append(window(t - self._time(j), self._time(j + PHASES) - self._time(j)))
        total = sum(raw)
        return tuple(w / total for w in raw)

    def ages(self, t: int) -> tuple[int, ...]:
        """Each phase's age at output frame ``t``: frames since its last restart."""
        return tuple(t - self._time(self._current(phase, t)) for phase in range(PHASES))

    def _current(self, phase: int, t: int) -> int:
        """The index of ``phase``'s last restart at or before frame ``t``."""
        while self._times[-1] <= t:
            self._time(len(self._times))
        j = bisect.bisect_right(self._times, t) - 1
        return j - (j - phase) % PHASES
