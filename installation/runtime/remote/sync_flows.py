"""A flow region's live picture on the followers (``[sync]``): each runs the leader's flow itself.

A flow region's picture is made on the leader's GPU every tick; sent as pixels it would be far
too big for a datagram (and for a network folder at the show's rate). What makes it is small
and decided by the leader: the flow's plan (made once per clip where the clip was prepared:
the field, the mask, the padding maps), the region's seed, the frame the flow has reached and
the bend the controller gave it that tick. So the leader publishes each plan beside its clip
in the shared store, ``CLIP/flow-REGION-DIGEST.npz`` (written under a temporary name and
renamed whole, once per plan, by the leader's publisher beside its drawing, the flow left out
of the datagrams until its plan is written; never made again on a follower, where a plan
measured from the clip could round differently), and each datagram
carries, per running flow, ``[clip, region, serial, digest, seed, frame, speed, rotation]``.

A follower starts the same :class:`~installation.flow.playback.FlowRegion` from the published
plan and the clip's files, brings it to the leader's frame (frames it missed, a late start or a
leader lost for a while, are skipped to: :meth:`FlowRegion.skip_to`, at most a period of
advection whatever the gap) and copies its picture into its renderer's frame cache under the
key the leader's layer names; the layers are then drawn as the leader drew them. The picture is
the leader's exactly where the follower saw every tick's bend (a released stick: every tick's
is the same); frames it skipped are carried on with the newest bend it has. While a plan is
not readable (the store's copy lags, a live clip has no folder yet) the follower holds its last
picture, one line in the log per plan.
"""
from __future__ import annotations

import logging
import os
from concurrent.futures import Future

import numpy as np

from installation.flow.phases import FlowPlan
from installation.flow.playback import FlowControl, FlowRegion
from installation.runtime.parts.flow_layers import FlowShows, flow_key
from installation.runtime.parts.flow_layers import StoreFrames as FlowFrames
from installation.runtime.remote.sync_store import (
    DIGEST,
    Publisher,
    content_digest,
    published,
    write_whole,
)

log = logging.getLogger(__name__)
SCALARS = ("period", "speed", "margin", "sharpen", "coherence")


def plan_path(store: str, clip_id: str, region: int, digest: str) -> str:
    """Where the leader's plan of a clip's flow region lies in the shared store."""
    return os.path.join(store, clip_id, f"flow-{int(region)}-{digest}.npz")


def plan_arrays(plan: FlowPlan) -> dict[str, np.ndarray]:
    """The plan as the arrays its file holds (what its digest is of): a ``.npz`` takes
    arrays only, so the scalars go as one and the padding maps one by one."""
    arrays = {"size": np.array(plan.size), "field": plan.field, "mask": plan.mask,
              "background": plan.background, "gains": plan.gains, "mixing": plan.mixing,
              "scalars": np.array([float(getattr(plan, name)) for name in SCALARS])}
    arrays.update({f"fill{k}": part for k, part in enumerate(plan.fill)})
    return arrays


def publish_plan(store: str, clip_id: str, region: int, plan: FlowPlan) -> str | None:
    """Write ``plan`` beside ``clip_id`` in ``store`` unless it is there; its digest, or None
    where the store has no folder for the clip (a live recording's)."""
    if not os.path.isdir(os.path.join(store, clip_id)):
        return None
    arrays = plan_arrays(plan)
    name = content_digest(*(part for key in sorted(arrays) for part in (
        key.encode(), repr(arrays[key].shape).encode(), arrays[key].tobytes())))
    write_whole(plan_path(store, clip_id, region, name), **arrays)
    return name


def read_plan(store: str, clip_id: str, region: int, digest: str) -> FlowPlan | None:
    """The plan :func:`publish_plan` wrote (None: not in the store, or not readable yet)."""
    if not DIGEST.fullmatch(str(digest)):
        return None
    try:
        with np.load(plan_path(store, clip_id, region, digest)) as data:
            period, speed, margin, sharpen, coherence = (float(v) for v in data["scalars"])
            fills = sorted((name for name in data.files if name.startswith("fill")),
                           key=lambda name: int(name[4:]))
            return FlowPlan(size=tuple(int(v) for v in data["size"]), field=data["field"],
                            mask=data["mask"], background=data["background"],
                            period=int(period), speed=speed, margin=int(margin),
                            sharpen=sharpen, fill=tuple(data[name] for name in fills),
                            gains=data["gains"], mixing=data["mixing"], coherence=coherence)
    except (OSError, KeyError, ValueError):
        return None


class LeaderFlows:
    """The leader's side: each running flow as its datagram entry, its plan published first."""

    def __init__(self, store: str, publisher: Publisher):
        self.store, self.publisher = store, publisher
        self._digests: dict[tuple[str, int], tuple[FlowPlan, Future]] = {}

    def docs(self, flows: FlowShows) -> list[list]:
        """The entries of the flows running now; a flow whose plan has no folder to go to (a
        live clip's) is left out, and its followers hold."""
        out = []
        for running in flows.running:
            clip = running.show.clip_id
            for region, flow in running.regions.items():
                digest = self._digest(clip, region, flow.plan)
                if digest is None:
                    continue
                control = running.controls.get(region, FlowControl())
                out.append([clip, region, running.show.flowing[region][1], digest,
                            running.seeds[region], flow.frame_index, control.speed,
                            control.rotation_deg])
        return out

    def _digest(self, clip: str, region: int, plan: FlowPlan) -> str | None:
        """The plan's digest once it is published (None while it is being written, or where
        the clip has no folder yet: asked again next tick)."""
        known = self._digests.get((clip, region))
        if known is None or known[0] is not plan:
            if not os.path.isdir(os.path.join(self.store, clip)):
                return None
            known = self._digests[(clip, region)] = (plan, self.publisher.submit(
                f"the flow plan of clip {clip}, region {region}",
                lambda: publish_plan(self.store, clip, region, plan)))
        return published(known[1])


class FollowerFlows:
    """A follower's side: the leader's flows run here on ``renderer``'s context, from the clips
    of ``frames`` (the follower's store frames) and the plans in its shared store, their
    pictures put into ``renderer``'s frame cache."""

    def __init__(self, renderer, frames):
        self.renderer, self.frames = renderer, frames
        self.running: dict[tuple[str, int], FlowRegion] = {}
        self._made: dict[tuple[str, int], tuple[str, int]] = {}  # key -> its (digest, seed)
        self._said: set[str] = set()

    @staticmethod
    def keys(docs: list) -> set[tuple[str, int]]:
        """The frame keys the leader's flow entries draw into."""
        return {flow_key(doc[0], int(doc[1]), int(doc[2])) for doc in docs}

    def carry(self, docs: list) -> bool:
        """Bring each flow of ``docs`` to the leader's frame and copy its picture into the
        renderer's frame cache; flows no longer sent are released. False (the last picture
        held) while a plan is not readable in the store."""
        fresh = {}  # the flows to start here, by key: their plans
        for clip, region, serial, digest, seed, frame, *_ in docs:
            key = flow_key(clip, int(region), int(serial))
            flow = self.running.get(key)
            if (flow is None or flow.frame_index > frame  # new here, or a new leader's
                    or self._made[key] != (digest, int(seed))):
                fresh[key] = read_plan(self.frames.root, clip, int(region), digest)
                if fresh[key] is None:
                    if digest not in self._said:
                        self._said.add(digest)
                        log.warning("sync: the flow plan %s of clip %s is not readable in the "
                                    "shared store yet; holding the last frame", digest, clip,
                                    extra={"part": "sync"})
                    return False
        running, self.running = self.running, {}
        for clip, region, serial, digest, seed, frame, speed, rotation in docs:
            key = flow_key(clip, int(region), int(serial))
            flow = running.pop(key, None)
            if key in fresh:
                if flow is not None:
                    flow.release()
                flow = FlowRegion(self.renderer.ctx, FlowFrames(self.frames.store(clip)),
                                  fresh[key], int(seed))
                self._made[key] = (digest, int(seed))
            self.running[key] = flow
            if flow.frame_index < frame:
                control = FlowControl(float(speed), float(rotation))
                flow.skip_to(int(frame) - 1, control)
                flow.tick(control)  # the leader's last tick, whose picture it shows
            flow.publish(self.renderer.frames, key)
        for key, flow in running.items():
            flow.release()
            del self._made[key]
        return True

    def release(self) -> None:
        running, self.running = self.running, {}
        self._made.clear()
        for flow in running.values():
            flow.release()
