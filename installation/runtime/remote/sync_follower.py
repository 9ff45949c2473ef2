"""A follower runtime (``[sync] role = "follower"``): the leader's frames in this viewport.

What it does and why is :mod:`installation.runtime.remote.sync`'s docstring; this is its loop. It
opens no camera, no controller and no analysis: it waits for the leader's first frame (which
gives the source size the leader composites at), builds its renderer on the canvas with its
viewport, then draws each newest frame from the shared store's clip files as it arrives, with
the regions' masks the leader published there (never found again here) and its flow
regions' pictures made here from the plans the leader published
(:mod:`installation.runtime.remote.sync_flows`).
"""
from __future__ import annotations

import logging
import os
import time
from contextlib import ExitStack

import numpy as np

import render
from capture import ClipError
from capture.library import check_name
from installation.runtime.display import make_output
from installation.runtime.frames import FileFrames
from installation.runtime.remote.sync import FollowerInbox, FrameLog, layer_of, read_masks
from installation.runtime.remote.sync_flows import FollowerFlows

log = logging.getLogger(__name__)
MAX_WAIT = 0.5  # a frame due later than this is shown at once: the two clocks disagree


class StoreFrames:
    """Frames of the shared store's clips by clip id, opened on first use at ``size``. Only a
    name the library could list is looked up: a datagram cannot send it outside the store."""

    def __init__(self, root: str, size: tuple[int, int]):
        self.root, self.size = root, size
        self.open: dict[str, FileFrames] = {}

    def get(self, clip_id: str, index: int) -> np.ndarray:
        return self.store(clip_id).get(index)

    def store(self, clip_id: str) -> FileFrames:
        """The clip's frames (opened once; a flow region reads its sources from them too)."""
        frames = self.open.get(clip_id)
        if frames is None:
            if not self.has(clip_id):
                raise KeyError(clip_id)
            path = os.path.join(self.root, clip_id, "video.avi")
            frames = self.open[clip_id] = FileFrames(path, self.size)
        return frames

    def has(self, clip_id: str) -> bool:
        try:
            check_name(clip_id)
        except (ClipError, TypeError, AttributeError):
            return False
        return clip_id in self.open or os.path.isfile(
            os.path.join(self.root, clip_id, "video.avi"))

    def close(self) -> None:
        for frames in self.open.values():
            frames.close()


def run_follower(cfg, seconds: float | None = None, board=None) -> int:
    """Follow the leader until ``seconds`` pass (None: until stopped); ``board`` (the status
    page's) shows the leader as the device ``sync``."""
    sync = cfg.sync
    inbox = FollowerInbox(sync.listen, list(sync.peers))
    start = time.monotonic()
    left = (lambda: seconds - (time.monotonic() - start)) if seconds else (lambda: 3600.0)
    log.info("following the leader on %s:%d", *inbox.address)
    with ExitStack() as stack:
        stack.callback(inbox.close)
        first = inbox.wait_after(None, max(left(), 0.0))
        if first is None:
            log.warning("no frame from the leader in %.0f s; nothing was shown", seconds or 0)
            return 0
        size = (int(first["size"][0]), int(first["size"][1]))
        canvas = tuple(sync.canvas or cfg.display.size)
        viewport = sync.region(tuple(cfg.display.size))
        frames = StoreFrames(str(cfg.library.store), size)
        stack.callback(frames.close)
        context = stack.enter_context(render.create_context(
            headless=cfg.display.output != "window", fullscreen=cfg.display.fullscreen,
            monitor=cfg.display.monitor, size=tuple(viewport[2:])))
        renderer = stack.enter_context(render.Renderer(
            context, source_size=size, output_size=canvas, fit=cfg.display.fit,
            frame_provider=frames.get, viewport=viewport))
        output = stack.enter_context(make_output(cfg, context, cfg.display.fps or 30.0,
                                                 pace=False))
        frame_log = FrameLog(sync.frame_log)
        stack.callback(frame_log.close)
        follower = Follower(inbox, renderer, output, frames, frame_log, sync.lost_seconds,
                            board)
        stack.callback(follower.flows.release)  # before the renderer's context goes
        follower.run(first, left)
    return 0


class Follower:
    """The loop: draw each newest frame; hold the last picture while the leader is lost."""

    def __init__(self, inbox, renderer, output, frames: StoreFrames, frame_log: FrameLog,
                 lost_seconds: float, board=None):
        self.board = board
        self.inbox, self.renderer, self.output = inbox, renderer, output
        self.frames, self.frame_log, self.lost_seconds = frames, frame_log, lost_seconds
        self.flows = FollowerFlows(renderer, frames)
        self.masks: list | None = None  # [clip, digest] of the masks drawn with (None: none)
        self.lost = False
        self.shown = 0
        self.last: dict | None = None  # the newest frame taken from the inbox
        self._missing: set[str] = set()

    def run(self, doc: dict | None, left) -> None:
        """From ``doc`` (the first frame, or None) while ``left()`` seconds remain."""
        while left() > 0 and not getattr(self.output, "should_close", False):
            if doc is None:
                if not self.lost:
                    self.lost = True
                    log.warning("sync: the leader is lost (no frame for %.1f s); holding the "
                                "last frame", self.lost_seconds, extra={"part": "sync"})
                    self._device("missing", "the leader is lost; holding the last frame")
                if self.last is not None:
                    self.output.write(self.renderer)  # the held picture, at the output's rate
                    self.frame_log.write(self.last["f"], self.last["layers"], held=True)
            else:
                if self.lost or self.shown == 0:
                    self._device("ok", f"following the leader from frame {doc['f']}")
                if self.lost:
                    self.lost = False
                    log.info("sync: the leader is back at frame %d", doc["f"],
                             extra={"part": "sync"})
                self.present(doc)
            doc = self.inbox.wait_after(self.last, min(self.lost_seconds, max(left(), 0.0)))

    def _regions(self, masks: list | None, regions: int) -> bool:
        """The renderer's regions as the leader's for this frame; False (the last picture
        held) while the masks it names are not readable in the store."""
        if masks == self.masks and regions == self.renderer.regions:
            return True
        if masks is None:
            if regions != 1:
                return False  # the leader's masks are not published (a live clip's)
            levels = [np.ones(self.renderer.source_size[::-1], np.float32)]
        else:
            named = isinstance(masks, list) and len(masks) == 2 and self.frames.has(masks[0])
            levels = read_masks(self.frames.root, *masks) if named else None
            if levels is None or len(levels) != regions:
                writing = named and masks[1] is None  # the leader names them once written
                if repr(masks) not in self._missing and not writing:
                    self._missing.add(repr(masks))
                    log.warning("sync: the masks %s of clip %s are not readable in the shared "
                                "store yet; holding the last frame", masks[1], masks[0],
                                extra={"part": "sync"})
                return False
        self.renderer.set_regions(levels)
        self.masks = masks
        return True

    def _device(self, state: str, detail: str) -> None:
        if self.board is not None:
            self.board.set_device("sync", state, detail)

    def present(self, doc: dict) -> None:
        self.last = doc
        flows = doc.get("flows", [])
        carried = self.flows.keys(flows)  # drawn from the flows run here, not a clip's file
        missing = {d[1][0] for d in doc["layers"]
                   if tuple(d[1]) not in carried and not self.frames.has(d[1][0])}
        missing |= {flow[0] for flow in flows if not self.frames.has(flow[0])}
        if missing:
            for clip in missing - self._missing:
                log.warning("sync: clip %s is not in the shared store (still recording on the "
                            "leader?); holding the last frame", clip, extra={"part": "sync"})
            self._missing |= missing
            return
        if not self._regions(doc.get("masks"), int(doc["regions"])):
            return
        if not self.flows.carry(flows):
            return
        self.renderer.draw([layer_of(d) for d in doc["layers"]])
        wait = float(doc["t"]) - time.time()  # the leader shows it then
        if 0 < wait <= MAX_WAIT:
            time.sleep(wait)
        self.output.write(self.renderer)
        self.shown += 1
        self.frame_log.write(doc["f"], doc["layers"])
