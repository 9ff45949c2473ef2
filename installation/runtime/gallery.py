"""The gallery loop: camera -> recorder -> analyzer -> players -> renderer, steered by a visitor.

The main thread owns the GL context and draws one output frame per tick; everything slow runs in
supervised parts (camera, catalog analysis, live analysis) that hand it finished objects. The
loop never waits on a part, so a stalled camera or a slow analysis never stalls the picture.

States, decided per tick:
* closed (outside gallery hours): black or a still; the camera is released.
* visitor: somebody used the controller within ``attract.idle_seconds``, or a clip they started
  is recording or playing: their clip plays, steered.
* attract: library textures play on their own, moving to the next every ``clip_seconds`` with a
  crossfade (unless the technician turned the rotation off). A gallery given an ``opening``
  clip (the demo: its bundled clip) prepares it as a texture before the first frame and plays it
  whenever no library clip is ready, so an empty library starts on a moving picture, not
  black; the first library clip that becomes ready takes over from it at once.

The technician's page and OSC act through the board's queue, drained once per tick
(:mod:`installation.runtime.remote.web_actions`); pausing holds the last frame. While somebody
watches the preview the loop reads its output back a few times a second, downscaled, for the
server to encode; nobody watching, it reads nothing back.
"""
from __future__ import annotations

import logging
import os
import threading
import time
from contextlib import ExitStack
from datetime import datetime
from typing import Callable

import numpy as np

import render
from capture import ClipInfo
from installation.runtime.assemble import (
    CLOSED,
    GalleryHooks,
    GalleryParts,
    assemble,
    texture_settings,
)
from installation.runtime.config import GalleryConfig
from installation.runtime.fade import ClipFade
from installation.runtime.frames import FrameStores
from installation.runtime.ops.signals import ShutdownStack, stop_on_signals
from installation.runtime.ops.watchdog import SystemdNotifier
from installation.runtime.parts.flow_layers import FlowShows
from installation.runtime.parts.live_clip import LiveClip
from installation.runtime.parts.motion_figure import MotionFigureLayer
from installation.runtime.parts.prepare import PreparedClip, prepare_clip
from installation.runtime.parts.sprite_pond import PondLayer
from installation.runtime.parts.supervisor import STOP_SECONDS
from installation.runtime.present import present
from installation.runtime.remote.board import (
    BoardLogHandler,
    BoardLogLines,
    RecentRate,
    StatusBoard,
)
from installation.runtime.remote.web_actions import GalleryActions
from installation.runtime.report import report
from installation.runtime.schedule import GallerySchedule
from installation.runtime.show import Show
from installation.runtime.visitor import VisitorInput

log = logging.getLogger(__name__)
OPENING = "opening"  # the clip id of the opening clip (never a library clip's name: no date)


class Gallery:
    """The installation's state between ticks (what plays, who is there, what the page set)
    and the loop that moves it on; its devices and workers are :attr:`parts`, built by
    :func:`installation.runtime.assemble.assemble` when :meth:`run` starts."""

    def __init__(self, config: GalleryConfig, *, seconds: float | None = None,
                 board: StatusBoard | None = None, clock: Callable[[], float] = time.monotonic,
                 now: Callable[[], datetime] = datetime.now, pace: bool = True,
                 camera_pace: bool | None = None,
                 controller=None, on_frame: Callable[["Gallery"], None] | None = None,
                 opening: str | None = None):
        """``controller`` replaces the configured device (a ControllerInput, e.g. a replay with
        unplugged intervals); ``on_frame`` is called after every drawn frame (tests record the
        played sequence with it). ``pace`` paces headless output at the display rate and a
        replayed camera at its own; ``camera_pace`` overrides the latter (an accelerated soak
        runs the camera flat out and the display at a high rate). ``opening`` is a clip file
        that plays as the attract texture while the library has no clip ready (prepared when
        the run starts, before the first frame; one that cannot be prepared is a warning, and
        the screen is black until a clip is ready, as without one)."""
        self.cfg = config
        self.controller_override = controller
        self.on_frame = on_frame
        self.seconds = seconds
        self.board = board or StatusBoard()
        self.notifier = SystemdNotifier()
        self._rate = RecentRate()
        self.clock = clock
        self.now = now
        self.pace = pace
        self.camera_pace = pace if camera_pace is None else camera_pace
        self.settings = texture_settings(config)
        self.schedule = GallerySchedule.from_config(config.schedule)
        self.stop_requested = threading.Event()
        self.shutdown = ShutdownStack()  # its deadline bounds the status server's close too
        self.stores = FrameStores()
        self.show: Show | None = None
        self.show_clip: PreparedClip | LiveClip | None = None
        self.fade: ClipFade | None = None
        self.live: LiveClip | None = None
        self.loop_mode = False
        self.frames_drawn = 0
        self._attract_index = -1
        self._show_since = 0.0
        self.visitor = VisitorInput(config.attract.idle_seconds,
                                    config.recording.cooldown_seconds)
        self._open = True
        self.paused = False  # the page's pause: the last frame stays on screen
        self.attract = True  # the page's attract switch: off, the rotation holds its clip
        self._last_drawn: list[render.RegionLayer] = []
        self.parts: GalleryParts | None = None  # while running: what assemble() built
        self.stick = None  # this tick's stick: the sprite pond's newest sprite follows it
        self.pond = PondLayer(config.sprites, tuple(config.display.size), board=self.board)
        self.figure = MotionFigureLayer(config.motion, tuple(config.display.size))
        self.flows = FlowShows()  # the flow regions of the shows on screen (GL thread)
        self.opening_path = opening
        self.opening: PreparedClip | None = None  # prepared by run() before the first frame

    # --- what plays ------------------------------------------------------------------------
    def _play(self, clip: PreparedClip | LiveClip, show: Show, now: float) -> None:
        """Switch to ``show`` with a crossfade from what is on screen."""
        self.stores.put(show.clip_id, clip.store)
        p = self.parts
        fade_frames = int(round(self.cfg.attract.crossfade_seconds * p.fps))
        self.fade = ClipFade(self.show, fade_frames, p.size) if self.show is not None else None
        self._set_masks(show)
        if self.loop_mode:
            show.set_loop_mode(True)
        if self.cfg.texture.on_beat:
            show.follow_beats(p.beats.clock)
        self.show, self.show_clip, self._show_since = show, clip, now
        self.flows.start(p.renderer, show, clip.store, seed=self.frames_drawn)
        self.board.update(clip=show.clip_id, regions=show.region_ids or [0])
        p.osc.clip(show.clip_id)
        log.info("playing %s", show.clip_id)

    def _set_masks(self, show: Show) -> None:
        """The renderer's regions for ``show``, or for the running fade into it."""
        fade, size = self.fade, self.parts.size
        if fade is None:
            masks, feathered = ClipFade.masks_of(show, size), bool(show.masks)
        else:  # feathering leaves an all-ones mask all ones
            masks, feathered = fade.masks(show, size), bool(show.masks or fade.old.masks)
        self.parts.renderer.set_regions(masks,
                                        feather_px=self.settings.feather if feathered else 0.0)

    def _drop_unused_stores(self) -> None:
        keep = {CLOSED, self.show.clip_id} if self.show else {CLOSED}
        if self.fade is not None:
            keep.add(self.fade.old.clip_id)
        self.stores.keep_only(keep)

    def _next_attract(self, now: float, avoid: str | None = None) -> None:
        ready = [c for c in self.parts.catalog.ready() if c.clip_id != avoid]
        if not ready and self.opening is not None and avoid != OPENING:
            ready = [self.opening]  # nothing of the library is ready yet: the opening clip
        if not ready:
            return
        self._attract_index = (self._attract_index + 1) % len(ready)
        clip = ready[self._attract_index]
        if self.show is not None and clip.clip_id == self.show.clip_id and len(ready) == 1:
            return  # the only clip is already playing: keep its texture going
        self._play(clip, clip.show(self.settings, seed=self.frames_drawn), now)

    # --- one tick --------------------------------------------------------------------------
    def _visitor_active(self, now: float) -> bool:
        return self.visitor.present(now) or (self.live is not None and not self.live.done)

    def _handle_input(self, now: float) -> None:
        p = self.parts
        steering = self.visitor.poll(p, now)
        for event in steering.events:
            if event == "record":
                self.visitor.request_recording(p.camera, self._open, now, "button")
            elif event == "next_clip":
                self._next_attract(now)
            elif event == "attract":  # a MIDI pad toggles the rotation, as the page does
                self.attract = not self.attract
            elif event == "loop_mode":
                self.loop_mode = not self.loop_mode
                if self.show is not None:
                    self.show.set_loop_mode(self.loop_mode)
        if self.show is not None:
            self.show.steer(steering)
        self.stick = steering.vector
        p.portrait.steer(steering.vector)
        cam = p.camera
        if cam.motion_seen:
            cam.motion_seen = False
            if self.cfg.recording.trigger in ("motion", "both"):
                self.visitor.request_recording(cam, self._open, now, "motion")

    def _follow_live(self, now: float) -> None:
        live = self.live
        if self.show_clip is not None and isinstance(self.show_clip, LiveClip):
            clip = self.show_clip
            if clip.prepared is not None:  # the recording is finished: move onto its file
                self._play(clip.prepared, clip.prepared.show(self.settings, self.frames_drawn),
                           now)
            elif self.show is not None and self.fade is None:
                grown = clip.refresh(self.show, self.frames_drawn)
                if grown is not None:  # the live clip now has regions
                    self._play(clip, grown, now)
        if live is None:
            return
        if self.show_clip is live or (live.prepared is not None
                                      and self.show_clip is live.prepared):
            self.live = None if live.done else live
            return
        # a slow machine may prepare the whole clip before its recording could play: the
        # visitor's clip takes the screen all the same, from its file
        whole = live.prepared is not None and os.path.exists(live.info.video)
        clip = live.prepared if whole else live
        show = clip.show(self.settings, self.frames_drawn) if whole or not live.done else None
        if live.done:
            self.live = None
        if show is not None:
            self.visitor.last_input = now  # the visitor's clip holds the screen
            self._play(clip, show, now)
            if live.time_to_playable is not None:
                self.board.update(time_to_playable=live.time_to_playable)
            self.board.count("visitor_sessions")

    def on_recorded(self, info: ClipInfo) -> None:
        """A recording is finished (camera thread): retention now, keeping what is on screen
        and the pinned clips (:class:`LibraryKeeper`); the pond may make a sprite of it."""
        keep = set(self.parts.actions.pins.names)
        show, fade = self.show, self.fade
        if show is not None:
            keep.add(show.clip_id)
        if fade is not None:
            keep.add(fade.old.clip_id)
        self.parts.keeper.recorded(info.name, keep)
        self.pond.recorded(info)

    def on_prepared(self, live: LiveClip) -> None:
        """A visitor clip is finished and prepared (live-analysis thread)."""
        self.parts.keeper.prepared(live.info.video, live.prepared)

    def _layers(self) -> list[render.RegionLayer]:
        show = self.show
        if show is None:
            return []
        if self.fade is None:
            return show.layers()
        f = self.fade
        if f.done >= f.frames:  # its last frame is drawn: the new show alone from now on
            self.fade = None  # the old clip's store goes after this frame is drawn
            self._set_masks(show)
            return show.layers()
        if self.parts.renderer.regions != f.offset + ClipFade.mask_count(show):
            self._set_masks(show)  # the regions were reset meanwhile (the gallery reopened)
        return f.layers(show)

    def _tick(self) -> None:
        p, now = self.parts, self.clock()
        is_open = self.schedule.is_open(self.now())
        if is_open != self._open:
            self._open = is_open
            log.info("gallery %s", "opens" if is_open else "closes")
            (p.camera.resume if is_open else p.camera.pause)()
            if not is_open or self.show is None or self.fade is not None:
                p.renderer.set_regions([np.ones(p.size[::-1], np.float32)])
            else:
                self._set_masks(self.show)
        if not is_open:
            p.renderer.draw(p.closed_layers)
            return
        self._handle_input(now)
        if self.paused:  # the same frame again; nothing moves on until resumed
            p.renderer.draw(self._last_drawn)
            return
        self._follow_live(now)
        if not self._visitor_active(now) and self.live is None:
            due = self.attract and now - self._show_since >= self.cfg.attract.clip_seconds
            if self._opening_done():
                due = True  # a library clip is ready: it takes over from the opening now
            if self.show is None or (due and self.fade is None):
                self._next_attract(now)
        p.beats.tick(self.frames_drawn, now, p.fps)
        self._last_drawn = self._layers()
        self.flows.tick(p.renderer, (self.show, self.fade and self.fade.old))
        p.loops.tick(self, now)  # loop mode: the shows' loops per pixel, on the trigger
        p.renderer.draw(self._last_drawn)
        if self.show is not None:
            p.osc.frame(self.show)
        p.osc.flags(p.camera.recording, self._visitor_active(now))
        if self.fade is None and len(self.stores) > 1:
            self._drop_unused_stores()

    def _opening_done(self) -> bool:
        """The opening clip is on screen and a library clip is ready to replace it."""
        return (self.opening is not None and self.show_clip is self.opening
                and bool(self.parts.catalog.ready()))

    # --- the run ---------------------------------------------------------------------------
    def _prepare_opening(self, stack: ExitStack) -> None:
        """The opening clip as a texture, before the first frame (a few seconds at most: it
        is a short clip, and the camera and analysis have not started yet)."""
        if self.opening_path is None:
            return
        try:
            self.opening = prepare_clip(str(self.opening_path), OPENING, self.parts.size,
                                        self.settings)
        except Exception as exc:  # noqa: BLE001 - the installation starts without it
            log.warning("opening clip %s cannot play as a texture: %s (starting on black)",
                        self.opening_path, exc)
            return
        stack.callback(self.opening.store.close)
        log.info("opening clip %s ready (%d frames): it plays until a library clip is ready",
                 self.opening_path, self.opening.analysis.n)

    def on_live_clip(self, live: LiveClip) -> None:
        """A visitor's recording started (camera thread): its analysis follows it."""
        self.live = live
        self.parts.live_part.follow(live)

    def run(self) -> int:
        stop_on_signals(self.stop_requested)
        with self.shutdown as stack:
            for handler in (BoardLogHandler(self.board), BoardLogLines(self.board)):
                logging.getLogger().addHandler(handler)
                stack.callback(logging.getLogger().removeHandler, handler)
            stack.callback(self.notifier.close)
            self.parts = assemble(self.cfg, self.settings, GalleryHooks(
                self.board, self.stores, self.pond, self.clock, self.pace, self.camera_pace,
                self.controller_override, self.stores.frame, self.on_prepared, self.on_live_clip,
                self.on_recorded, self.on_restart, lambda *a: GalleryActions(self, *a)), stack)
            stack.enter_context(self.figure.start(self.parts.renderer.ctx, self.parts.fps))
            self._prepare_opening(stack)
            if not self.schedule.is_open(self.now()):  # opening in closed hours: the camera
                self._open = False  # stays off from the start, not until the first tick
                self.parts.camera.paused = True
            self.parts.supervisor.start()
            stack.callback(self.stores.close)
            stack.callback(self.flows.release)
            # released first: threads end before what they read
            stack.bounded(self.parts.supervisor.stop, STOP_SECONDS)
            self.notifier.ready()
            stack.callback(self.notifier.stopping)
            return self._loop()

    def _loop(self) -> int:
        p = self.parts
        start = self.clock()
        next_check = start
        while not self.stop_requested.is_set():
            if self.seconds is not None and self.clock() - start >= self.seconds:
                break
            if getattr(p.output, "should_close", False):
                break
            try:
                p.actions.run_pending(self.clock())
                self._tick()
                present(self)
                self.frames_drawn += 1
                if self.on_frame is not None:
                    self.on_frame(self)
            except render.OutputError:
                raise  # the output cannot be written (a full disk): an error, not a glitch
            except Exception as exc:  # noqa: BLE001 - the picture must keep going
                # a broken frame (a clip file gone, a GL hiccup): say so, restart playback
                log.exception("playback error: %s", exc, extra={"part": "playback"})
                self._recover_playback()
            now = self.clock()
            if now >= next_check:
                next_check = now + 1.0
                p.supervisor.check()
                self.visitor.check_controller(p.controller, self.cfg.supervision,
                                              self.board)
                report(self, now)
                self.notifier.alive()  # the loop turns: systemd's watchdog is fed
        report(self, self.clock())
        log.info("stopping after %d frames", self.frames_drawn)
        return 0

    def _recover_playback(self) -> None:
        """Drop what is playing: the next tick picks a clip again."""
        self.show = self.show_clip = self.fade = None
        self._last_drawn = []
        self._drop_unused_stores()
        time.sleep(0.05)

    def on_restart(self, part, reason: str) -> None:
        """Counted on the status page; the reason is already there (the supervisor's warning
        reaches the recent errors through the board's log handler)."""
        self.board.record_restart(part.name)
