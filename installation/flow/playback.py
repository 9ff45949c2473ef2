"""A flow region as the region compositor drives it: one picture for its mask every tick.

The one module of the flow room that touches GL, through :class:`render.flow_advect.FlowAdvect`
(the shader path the offline command renders with too, so what is tested is what plays live).
Per tick the caller passes a :class:`FlowControl` (the controller bending the flow: a rotation
of the field and a speed), then reads the picture (:meth:`FlowRegion.read`) or has it copied
into the renderer's frame cache on the GPU (:meth:`FlowRegion.publish`) and draws it as that
region's frame.
"""
from __future__ import annotations

import math
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Callable, Iterator

import moderngl
import numpy as np

from installation.flow.field import flow_summary, shrink_mask
from installation.flow.phases import (
    JITTER,
    MAX_SPEED_GAIN,
    PHASES,
    FlowPlan,
    PhaseClock,
    source_picture,
)
from installation.flow.plan import prepare
from render.flow_advect import FlowAdvect


@dataclass(frozen=True)
class FlowControl:
    """How the flow is bent this frame: ``rotation_deg`` turns the field (clockwise on screen),
    ``speed`` scales it (1: as planned; clamped to 0 .. MAX_SPEED_GAIN, the plan's headroom;
    turn it 180 degrees to run it backwards)."""

    speed: float = 1.0
    rotation_deg: float = 0.0

    @classmethod
    def from_steering(cls, steering, flow_direction_deg: float) -> "FlowControl":
        """The controller's :class:`~installation.controllers.mapping.Steering` as a bend: the
        stick points where the water should go (the field turns from ``flow_direction_deg``
        towards the stick's direction, by as much as the stick is pushed), the trigger
        (``jump_rate``, 0 .. 1) speeds it up to MAX_SPEED_GAIN. A released stick leaves the flow
        as planned."""
        speed = 1.0 + min(max(float(steering.jump_rate), 0.0), 1.0) * (MAX_SPEED_GAIN - 1.0)
        if steering.vector is None:
            return cls(speed=speed)
        x, y = steering.vector
        push = min(1.0, math.hypot(x, y))
        if push == 0.0:
            return cls(speed=speed)
        turn = (math.degrees(math.atan2(y, x)) - flow_direction_deg + 180.0) % 360.0 - 180.0
        return cls(speed=speed, rotation_deg=turn * push)


class FlowRegion:
    """Endless flow of ``frames`` (the clip, N x H x W x 3 BGR) along ``plan`` on ``ctx``.

    The plan's base speed (``--speed``) is multiplied by each tick's :class:`FlowControl`, up
    to the headroom the plan's padding was made for. Call :meth:`tick` once per output frame.
    The next restart's source picture (padding and pre-sharpening: 4.7 s at 1080p on a
    loaded 2-core machine, far more than a restart interval there) is made on a worker thread
    a restart ahead, so a restart costs the render loop only its upload. ``fps`` is the
    clip's: a source is not drawn again within 10 s of output.
    """

    def __init__(self, ctx: moderngl.Context, frames: np.ndarray, plan: FlowPlan,
                 seed: int = 0, fps: float = 30.0):
        self.plan = plan
        self._frames = frames
        self.clock = PhaseClock(plan.period, len(frames), seed, fps)
        inside = shrink_mask(plan.mask, plan.field.shape[:2])
        self.direction_deg = flow_summary(plan.field[inside])["direction_deg"]  # the stick's 0
        self.gl = FlowAdvect(ctx, plan.size, plan.field, plan.mask.astype(np.float32),
                             plan.background, plan.margin)
        self._worker = ThreadPoolExecutor(1, thread_name_prefix="flow-source")
        try:
            self._t = self.clock.start
            self._next = 0  # the restart to come
            self._pending = self._prepare(0)
            self._apply_restart()
            while self._t < 0:  # the phases are of spread ages at frame 0
                self._advance(FlowControl())
        except BaseException:
            self.release()
            raise

    @classmethod
    def for_region(cls, ctx: moderngl.Context, frames: np.ndarray, fps: float,
                   region_mask: np.ndarray, period_seconds: float = 2.0, speed: float = 1.0,
                   seed: int = 0) -> "FlowRegion":
        """A gallery region in ``mode = "flow"``: the clip flows where it moves inside
        ``region_mask`` (bool H x W at the clip's size), along its own measured flow; the rest
        of the region shows the clip's still picture. Raises :class:`UserError` where nothing
        streams in the region."""
        period = max(int(round(2.0 * fps)), int(round(period_seconds * fps)))
        return cls(ctx, frames, prepare(frames, period, speed, within=region_mask).plan, seed,
                   fps)

    @property
    def frame_index(self) -> int:
        """The output frame the next :meth:`tick` draws."""
        return self._t

    def _prepare(self, k: int, load: bool = True) -> Future | None:
        """Restart ``k``'s source picture, on the worker; ``load`` False: only drawn from the
        clock (a skip's frames before its last period, where no picture is needed)."""
        source = self.clock.restart(k)[2]
        return self._worker.submit(source_picture, self.plan, self._frames, source) if load \
            else None

    def _apply_restart(self) -> None:
        """Load the pending restart's source and start preparing the one after it (none
        pending: the clock alone moves on)."""
        phase = self.clock.restart(self._next)[1]
        load = self._pending is not None
        if load:
            self.gl.set_source(phase, self._pending.result())
        self._next += 1
        self._pending = self._prepare(self._next, load)

    def _advance(self, control: FlowControl | None) -> None:
        """Carry the maps one frame on; ``control`` None: the clock alone (see :meth:`skip_to`)."""
        t, phase, _ = self.clock.restart(self._next)
        restarting = t == self._t + 1
        if control is not None:
            gain = min(max(control.speed, 0.0), MAX_SPEED_GAIN)
            self.gl.advect(self.plan.speed * gain, control.rotation_deg,
                           restart=tuple(restarting and phase == k for k in range(PHASES)))
        if restarting:
            self._apply_restart()
        self._t += 1

    def skip_to(self, t: int, control: FlowControl = FlowControl()) -> None:
        """Carry the flow on to output frame ``t`` without drawing the frames before it, as if
        ticked to it under ``control`` (a follower catching up with its leader's flow): the
        next :meth:`tick` draws frame ``t``, the picture a region ticked there would draw.

        A phase's map starts again at each of its restarts, so only the frames in which every
        phase restarts once before ``t`` (a period and its jitter) are advected, with their
        restarts' pictures; the frames before them only walk the clock, asking it what each
        tick asks in the same order (its restart times and sources come from one generator,
        drawn as first asked), so the restarts after are the ones the ticks would have drawn."""
        if t < self._t:
            raise ValueError(f"frame {t} is behind the flow's frame {self._t}")
        last_period = int(math.ceil(self.plan.period * (1.0 + JITTER))) + PHASES
        while self._t < t:
            walk = t - self._t > last_period
            if walk and self._pending is not None:
                self._pending.cancel()  # no picture of these restarts is seen
                self._pending = None
            elif not walk and self._pending is None:
                self._pending = self._prepare(self._next)
            self.clock.ages(self._t)  # what :meth:`tick` asks, in its order
            self.clock.weights(self._t)
            self._advance(None if walk else control)

    def tick(self, control: FlowControl = FlowControl()) -> None:
        """Draw the next output frame, then carry the maps on along the bent field: each
        phase's detail scaled by its gain at its age and all by the mix's scale for the
        weights (``FlowPlan.mix_scale``), the local means' mix by its own
        (``FlowPlan.spread_scale``)."""
        gains = [self.plan.gain(age) for age in self.clock.ages(self._t)]
        weights = self.clock.weights(self._t)
        mix = self.plan.mix_scale(weights)
        self.gl.draw(weights, tuple(mix * gain for gain in gains),
                     self.plan.spread_scale(weights))
        self._advance(control)

    def read(self) -> np.ndarray:
        """The last drawn picture, BGR uint8 at the clip's size."""
        return self.gl.read()

    def publish(self, frames, key) -> int:
        """Copy the last picture into a :class:`render.FrameCache` under ``key`` (on the GPU)."""
        return self.gl.publish(frames, key)

    def release(self) -> None:
        self._worker.shutdown(cancel_futures=True)
        self.gl.release()

    def __enter__(self) -> "FlowRegion":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def render_frames(region: FlowRegion, count: int,
                  control: Callable[[int], FlowControl] = lambda t: FlowControl()
                  ) -> Iterator[np.ndarray]:
    """The next ``count`` pictures of ``region`` (BGR), output frame t bent by ``control(t)``."""
    for t in range(count):
        region.tick(control(t))
        yield region.read()
