"""A flow region as the region compositor drives it: one picture for its mask every tick.

The one module of the flow room that touches GL, through :class:`render.flow_advect.FlowAdvect`
(the shader path the offline command renders with too, so what is tested is what plays live).
Per tick the caller passes a :class:`FlowControl` (the controller bending the flow: a rotation
of the field and a speed), then reads the picture (:meth:`FlowRegion.read`) or has it copied
into the renderer's frame cache on the GPU (:meth:`FlowRegion.publish`) and draws it as that
region's frame.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator

import moderngl
import numpy as np

from installation.flow.phases import MAX_SPEED_GAIN, FlowPlan, PhaseClock, source_picture
from render.flow_advect import FlowAdvect


@dataclass(frozen=True)
class FlowControl:
    """How the flow is bent this frame: ``rotation_deg`` turns the field (clockwise on screen),
    ``speed`` scales it (1: as planned; at most the plan's headroom)."""

    speed: float = 1.0
    rotation_deg: float = 0.0


class FlowRegion:
    """Endless flow of ``frames`` (the clip, N x H x W x 3 BGR) along ``plan`` on ``ctx``.

    The plan's base speed (``--speed``) is multiplied by each tick's :class:`FlowControl`, up
    to the headroom the plan's padding was made for. Call :meth:`tick` once per output frame.
    """

    def __init__(self, ctx: moderngl.Context, frames: np.ndarray, plan: FlowPlan,
                 seed: int = 0):
        self.plan = plan
        self._frames = frames
        self.clock = PhaseClock(plan.period, len(frames), seed)
        self.gl = FlowAdvect(ctx, plan.size, plan.field, plan.mask.astype(np.float32),
                             plan.background, plan.margin)
        try:
            self._t = self.clock.start
            self._load(1, self.clock.draw_source(self._t, 1))
            while self._t < 0:  # phase 1 is half a period old at frame 0
                self._advance(FlowControl())
        except BaseException:
            self.gl.release()
            raise

    @property
    def frame_index(self) -> int:
        """The output frame the next :meth:`tick` draws."""
        return self._t

    def _load(self, phase: int, source: int) -> None:
        self.gl.set_source(phase, source_picture(self.plan, self._frames[source]))

    def _advance(self, control: FlowControl) -> None:
        restarts = self.clock.restarts_after(self._t)
        restarting = {phase for phase, _ in restarts}
        gain = min(max(control.speed, 0.0), MAX_SPEED_GAIN)
        self.gl.advect(self.plan.speed * gain, control.rotation_deg,
                       restart=(0 in restarting, 1 in restarting))
        for phase, source in restarts:
            self._load(phase, source)
        self._t += 1

    def tick(self, control: FlowControl = FlowControl()) -> None:
        """Draw the next output frame, then carry the maps on along the bent field."""
        self.gl.draw(self.clock.weights(self._t))
        self._advance(control)

    def read(self) -> np.ndarray:
        """The last drawn picture, BGR uint8 at the clip's size."""
        return self.gl.read()

    def publish(self, frames, key) -> int:
        """Copy the last picture into a :class:`render.FrameCache` under ``key`` (on the GPU)."""
        return self.gl.publish(frames, key)

    def release(self) -> None:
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
