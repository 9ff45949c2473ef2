"""The flow regions of the shows on screen, run on the GL thread.

A show's regions in ``mode = "flow"`` come with a flow plan made where the clip was prepared
(:func:`installation.runtime.parts.prepare.prepare_flows`); here each becomes a
:class:`~installation.flow.playback.FlowRegion` when its show starts playing (its warm-up, half
a period of advection, is paid once per show, not per frame), is ticked once per drawn frame,
bent by the controller where the controller steers that region, and has its picture copied on
the GPU into the renderer's frame cache under the key the show's layer names. A show leaving
the screen (the end of its crossfade, a playback error) and the gallery's shutdown release its
flows' GL objects, so a long run does not leak them.
"""
from __future__ import annotations

import logging

import numpy as np

from installation.flow.playback import FlowControl, FlowRegion
from installation.runtime.frames import FrameStore
from installation.runtime.show import Show

log = logging.getLogger(__name__)


def flow_key(clip_id: str, region: int, serial: int = 0) -> tuple[str, int]:
    """The frame-cache key of a flow region's live picture (no clip frame has such an id);
    ``serial`` tells two shows of one clip apart (a clip fading into itself)."""
    return (f"flow:{clip_id}:{region}", serial)


class StoreFrames:
    """A clip's frame store indexed like an array (what a FlowRegion draws its sources from):
    a restart decodes its one source frame, the clip is never held whole."""

    def __init__(self, store: FrameStore):
        self.store = store

    def __len__(self) -> int:
        return len(self.store)

    def __getitem__(self, index) -> np.ndarray:
        return self.store.get(int(index))


class ShowFlows:
    """The running flows of one show; fills ``show.flowing`` with the ones that started.
    ``seeds`` and ``controls`` (each region's seed and last tick's bend) are what a leader
    sends its followers, which run the same flows
    (:mod:`installation.runtime.remote.sync_flows`)."""

    def __init__(self, ctx, show: Show, store: FrameStore, seed: int = 0, serial: int = 0):
        self.show = show
        self.regions: dict[int, FlowRegion] = {}
        self.seeds = {region: seed + region for region in show.flow_plans}
        self.controls: dict[int, FlowControl] = {}
        frames = StoreFrames(store)
        for region, plan in show.flow_plans.items():
            try:
                self.regions[region] = FlowRegion(ctx, frames, plan, self.seeds[region])
            except Exception as exc:  # noqa: BLE001 - the region still has its texture
                log.warning("clip %s: region %d plays as a texture; its flow did not start: %s",
                            show.clip_id, region, exc)
                continue
            show.flowing[region] = flow_key(show.clip_id, region, serial)

    def control(self, region: int, flow: FlowRegion) -> FlowControl:
        """This frame's bend of ``region``: the controller's, where it steers the region."""
        steering = self.show.steering
        if steering is None or not self.show.steers(region):
            return FlowControl()
        return FlowControl.from_steering(steering, flow.direction_deg)

    def tick(self, frames) -> None:
        """Draw each flow's next picture into ``frames`` (the renderer's frame cache)."""
        for region, flow in self.regions.items():
            control = self.controls[region] = self.control(region, flow)
            flow.tick(control)
            flow.publish(frames, self.show.flowing[region])

    def release(self) -> None:
        self.show.flowing.clear()  # the show, drawn again, plays its regions as textures
        regions, self.regions = list(self.regions.values()), {}
        for flow in regions:
            flow.release()


class FlowShows:
    """Every show on screen's flows: started with the show (:meth:`start`), ticked with each
    drawn frame and released once the show is off screen (:meth:`tick`), all released at the
    end (:meth:`release`)."""

    def __init__(self):
        self.running: list[ShowFlows] = []
        self._started = 0  # shows started so far: each one's serial

    def start(self, renderer, show: Show, store: FrameStore, seed: int = 0) -> None:
        """Start ``show``'s flows on ``renderer``'s context (nothing for a show without)."""
        if show.flow_plans and not any(r.show is show for r in self.running):
            self._started += 1
            self.running.append(ShowFlows(renderer.ctx, show, store, seed, self._started))

    def tick(self, renderer, on_screen) -> None:
        """Release the flows of shows not in ``on_screen`` (None entries ignored), then draw
        one picture of every other into ``renderer``'s frame cache, ahead of its draw."""
        keep = [r for r in self.running if any(r.show is s for s in on_screen)]
        for gone in [r for r in self.running if r not in keep]:
            gone.release()
        self.running = keep
        for flows in keep:
            flows.tick(renderer.frames)

    def release(self) -> None:
        running, self.running = self.running, []
        for flows in running:
            flows.release()
