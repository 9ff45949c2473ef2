"""The gallery loop: camera -> recorder -> analyzer -> players -> renderer, steered by a visitor.

The main thread owns the GL context and draws one output frame per tick; everything slow runs in
supervised parts (camera, catalog analysis, live analysis) that hand it finished objects. The
loop never waits on a part, so a stalled camera or a slow analysis never stalls the picture.

States, decided per tick:
* closed (outside gallery hours): black or a still; the camera is released.
* visitor: somebody used the controller within ``attract.idle_seconds``, or a clip they started
  is recording or playing: their clip plays, steered.
* attract: library textures play on their own, moving to the next every ``clip_seconds`` with a
  crossfade (unless the technician turned the rotation off).

The technician's page and OSC act through the board's queue, drained once per tick
(:mod:`installation.runtime.web_actions`); pausing holds the last frame. While somebody watches
the preview the loop reads its output back a few times a second, downscaled, for the server to
encode; nobody watching, it reads nothing back.
"""
from __future__ import annotations

import logging
import math
import os
import signal
import threading
import time
from contextlib import ExitStack
from datetime import datetime
from typing import Callable

import cv2
import numpy as np

import render
from capture import ClipInfo, ClipLibrary
from installation.controllers import SteeringMapper, open_controller
from installation.runtime.camera import CameraPart
from installation.runtime.catalog import Catalog
from installation.runtime.config import GalleryConfig
from installation.runtime.display import make_output, source_size_for
from installation.runtime.fade import ClipFade
from installation.runtime.flow_layers import FlowShows
from installation.runtime.gallery_report import report
from installation.runtime.frames import FrameStore, StillFrames
from installation.runtime.live_clip import LiveAnalysisPart, LiveClip
from installation.runtime.osc import OscLink
from installation.runtime.parts import Supervisor
from installation.runtime.portrait_display import PortraitDisplay
from installation.runtime.prepare import PreparedClip, TextureSettings
from installation.runtime.schedule import GallerySchedule
from installation.runtime.show import Show
from installation.runtime.sprite_pond import PondLayer
from installation.runtime.status import BoardLogHandler, BoardLogLines, RecentRate, StatusBoard
from installation.runtime.web_actions import GalleryActions, PreviewTap, config_for_page
from installation.runtime.watchdog import SystemdNotifier
from installation.texture.incremental import DENSE_LIMIT
from installation.errors import UserError

log = logging.getLogger(__name__)
CLOSED = "closed"  # the store of the still shown outside gallery hours


def texture_settings(cfg: GalleryConfig) -> TextureSettings:
    t = cfg.texture
    return TextureSettings(params=cfg.texture_params(), crossfade=t.crossfade,
                           transition=t.transition, regions=t.regions, background=t.background,
                           feather=t.feather, steer_region=t.steer_region,
                           range_count=cfg.controller.range_count,
                           range_spans=tuple((r.start, r.end) for r in cfg.controller.ranges),
                           dense_limit=max(DENSE_LIMIT, math.ceil(
                               cfg.recording.seconds * cfg.camera.fps * 1.1)))


class Gallery:
    def __init__(self, config: GalleryConfig, *, seconds: float | None = None,
                 board: StatusBoard | None = None, clock: Callable[[], float] = time.monotonic,
                 now: Callable[[], datetime] = datetime.now, pace: bool = True,
                 camera_pace: bool | None = None,
                 controller=None, on_frame: Callable[["Gallery"], None] | None = None):
        """``controller`` replaces the configured device (a ControllerInput, e.g. a replay with
        unplugged intervals); ``on_frame`` is called after every drawn frame (tests record the
        played sequence with it). ``pace`` paces headless output at the display rate and a
        replayed camera at its own; ``camera_pace`` overrides the latter (an accelerated soak
        runs the camera flat out and the display at a high rate)."""
        self.cfg = config
        self._controller = controller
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
        self.stores: dict[str, FrameStore] = {}
        self._library_lock = threading.Lock()  # retention vs. a prepared clip joining
        self.show: Show | None = None
        self.show_clip: PreparedClip | LiveClip | None = None
        self.fade: ClipFade | None = None
        self.live: LiveClip | None = None
        self.loop_mode = False
        self.frames_drawn = 0
        self._attract_index = -1
        self._show_since = 0.0
        self._last_input = -1e9
        self._last_recording = -1e9
        self._open = True
        self.paused = False  # the page's pause: the last frame stays on screen
        self.attract = True  # the page's attract switch: off, the rotation holds its clip
        self._last_drawn: list[render.RegionLayer] = []
        self.osc: OscLink | None = None
        self.actions: GalleryActions | None = None  # the page's and OSC's, once running
        self.stick = None  # this tick's stick: the sprite pond's newest sprite follows it
        self.pond = PondLayer(config.sprites, tuple(config.display.size), board=self.board)
        self.flows = FlowShows()  # the flow regions of the shows on screen (GL thread)

    # --- frame pixels for the renderer -----------------------------------------------------
    def frame_for(self, clip_id: str, index: int) -> np.ndarray:
        return self.stores[clip_id].get(index)

    # --- what plays ------------------------------------------------------------------------
    def _play(self, clip: PreparedClip | LiveClip, show: Show, now: float) -> None:
        """Switch to ``show`` with a crossfade from what is on screen."""
        self.stores[show.clip_id] = clip.store
        fade_frames = int(round(self.cfg.attract.crossfade_seconds * self.fps))
        self.fade = (ClipFade(self.show, fade_frames, self.size) if self.show is not None
                     else None)
        self._set_masks(show)
        if self.loop_mode:
            show.set_loop_mode(True)
        self.show, self.show_clip, self._show_since = show, clip, now
        self.flows.start(self.renderer, show, clip.store, seed=self.frames_drawn)
        self.board.update(clip=show.clip_id, regions=show.region_ids or [0])
        if self.osc is not None:
            self.osc.clip(show.clip_id)
        log.info("playing %s", show.clip_id)

    def _set_masks(self, show: Show) -> None:
        """The renderer's regions for ``show``, or for the running fade into it."""
        fade = self.fade
        if fade is None:
            masks, feathered = ClipFade.masks_of(show, self.size), bool(show.masks)
        else:  # feathering leaves an all-ones mask all ones
            masks, feathered = fade.masks(show, self.size), bool(show.masks or fade.old.masks)
        self.renderer.set_regions(masks, feather_px=self.settings.feather if feathered else 0.0)

    def _closed_layers(self) -> list[render.RegionLayer]:
        """Black, or the configured still, for the hours the gallery is closed."""
        path = self.cfg.schedule.closed_image
        if path is None:
            return []
        image = cv2.imread(str(path))
        if image is None:
            raise UserError(f"schedule.closed: {path} is not an image OpenCV can read; give a "
                            "PNG or JPEG, or \"black\"")
        self.stores[CLOSED] = StillFrames(image, self.size)
        return [render.RegionLayer(0, (CLOSED, 0), None, 0.0, "cut")]

    def _drop_unused_stores(self) -> None:
        keep = {CLOSED, self.show.clip_id} if self.show else {CLOSED}
        if self.fade is not None:
            keep.add(self.fade.old.clip_id)
        for cid in [c for c in self.stores if c not in keep]:
            del self.stores[cid]

    def _next_attract(self, now: float, avoid: str | None = None) -> None:
        ready = [c for c in self.catalog.ready() if c.clip_id != avoid]
        if not ready:
            return
        self._attract_index = (self._attract_index + 1) % len(ready)
        clip = ready[self._attract_index]
        if self.show is not None and clip.clip_id == self.show.clip_id and len(ready) == 1:
            return  # the only clip is already playing: keep its texture going
        self._play(clip, clip.show(self.settings, seed=self.frames_drawn), now)

    # --- one tick --------------------------------------------------------------------------
    def _visitor_active(self, now: float) -> bool:
        return (now - self._last_input < self.cfg.attract.idle_seconds
                or (self.live is not None and not self.live.done))

    def _handle_input(self, now: float) -> None:
        steering = self.mapper.update(self.controller.poll())
        if self.osc is not None:  # OSC's stick takes over while its messages arrive
            steering = self.osc.steer(steering)
        if steering.vector is not None or steering.jump_rate > 0 or steering.events:
            self._last_input = now
        for event in steering.events:
            if event == "record":
                self._request_recording(now, "button")
            elif event == "next_clip":
                self._next_attract(now)
            elif event == "loop_mode":
                self.loop_mode = not self.loop_mode
                if self.show is not None:
                    self.show.set_loop_mode(self.loop_mode)
        if self.show is not None:
            self.show.steer(steering)
        self.stick = steering.vector
        self.portrait.steer(steering.vector)
        cam = self.camera
        if cam.motion_seen:
            cam.motion_seen = False
            if self.cfg.recording.trigger in ("motion", "both"):
                self._request_recording(now, "motion")

    def _request_recording(self, now: float, why: str) -> None:
        if (not self._open or self.camera.recording or not self.camera.connected
                or self.camera.disk_full):
            return
        if now - self._last_recording < self.cfg.recording.cooldown_seconds:
            return
        self._last_recording = now
        log.info("recording requested (%s)", why)
        self.camera.request_recording()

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
        if live.done:
            self.live = None
        elif self.show_clip is not live:
            show = live.show(self.settings, self.frames_drawn)
            if show is not None:
                self._last_input = now  # the visitor's clip holds the screen
                self._play(live, show, now)
                self.board.update(time_to_playable=live.time_to_playable)
                self.board.count("visitor_sessions")

    def _on_recorded(self, info: ClipInfo) -> None:
        """A recording is finished (camera thread): the library's retention rule runs now, not
        when the analysis gets to the clip, so the disk stays bounded even when recordings
        outrun the analysis. The new clip and whatever is on screen are never removed."""
        keep = {info.name, *(self.actions.pins.names if self.actions else ())}
        show, fade = self.show, self.fade
        if show is not None:
            keep.add(show.clip_id)
        if fade is not None:
            keep.add(fade.old.clip_id)
        with self._library_lock:
            removed = self.library.enforce_retention(self.cfg.library.max_clips,
                                                     self.cfg.library.max_bytes,
                                                     keep=tuple(keep))
        if removed:
            self.catalog.forget(removed)
            self.pond.forget(removed)
            log.info("retention removed %s", ", ".join(removed))
        self.pond.recorded(info)

    def _on_prepared(self, live: LiveClip) -> None:
        """A visitor clip is finished and prepared (live-analysis thread): it joins the
        rotation, unless retention removed it from the library meanwhile."""
        with self._library_lock:
            if os.path.exists(live.info.video):
                self.catalog.add(live.prepared)
                return
        log.info("clip %s left the library while it was prepared", live.prepared.clip_id)
        live.prepared.store.close()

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
        if self.renderer.regions != f.offset + ClipFade.mask_count(show):
            self._set_masks(show)  # the regions were reset meanwhile (the gallery reopened)
        return f.layers(show)

    def _tick(self) -> None:
        now = self.clock()
        is_open = self.schedule.is_open(self.now())
        if is_open != self._open:
            self._open = is_open
            log.info("gallery %s", "opens" if is_open else "closes")
            (self.camera.resume if is_open else self.camera.pause)()
            if not is_open or self.show is None or self.fade is not None:
                self.renderer.set_regions([np.ones(self.size[::-1], np.float32)])
            else:
                self._set_masks(self.show)
        if not is_open:
            self.renderer.draw(self.closed_layers)
            return
        self._handle_input(now)
        if self.paused:  # the same frame again; nothing moves on until resumed
            self.renderer.draw(self._last_drawn)
            return
        self._follow_live(now)
        if not self._visitor_active(now) and self.live is None:
            due = self.attract and now - self._show_since >= self.cfg.attract.clip_seconds
            if self.show is None or (due and self.fade is None):
                self._next_attract(now)
        self._last_drawn = self._layers()
        self.flows.tick(self.renderer, (self.show, self.fade and self.fade.old))
        self.renderer.draw(self._last_drawn)
        if self.osc is not None:
            if self.show is not None:
                self.osc.frame(self.show)
            self.osc.flags(self.camera.recording, self._visitor_active(now))
        if self.fade is None and len(self.stores) > 1:
            self._drop_unused_stores()

    # --- the run ---------------------------------------------------------------------------
    def _on_live_clip(self, live: LiveClip) -> None:
        self.live = live
        self.live_part.follow(live)

    def run(self) -> int:
        cfg = self.cfg
        self._install_signals()
        with ExitStack() as stack:
            for handler in (BoardLogHandler(self.board), BoardLogLines(self.board)):
                logging.getLogger().addHandler(handler)
                stack.callback(logging.getLogger().removeHandler, handler)
            stack.callback(self.notifier.close)
            self.library = ClipLibrary(str(cfg.library.store))
            for note in self.library.recovery_notes:
                log.warning("library recovery: %s", note)
            self.size = source_size_for(cfg, self.library)
            self.fps = cfg.display.fps or cfg.camera.fps
            self.catalog = Catalog(self.library, self.settings, self.size)
            self.live_part = LiveAnalysisPart(self.settings, self.size,
                                              on_prepared=self._on_prepared)
            self.camera = CameraPart(
                cfg.camera.source, self.library, width=cfg.camera.width,
                height=cfg.camera.height, fps=cfg.camera.fps, depth=cfg.camera.depth,
                record_seconds=cfg.recording.seconds,
                motion_threshold=cfg.recording.motion_threshold,
                on_clip=self._on_live_clip, on_recorded=self._on_recorded,
                make_live=lambda fps, size: LiveClip(fps, size, self.size, self.settings),
                source_options={"loop": True, "pace": self.camera_pace})
            context = stack.enter_context(render.create_context(
                headless=cfg.display.output != "window", fullscreen=cfg.display.fullscreen,
                monitor=cfg.display.monitor, size=tuple(cfg.display.size)))
            self.renderer = stack.enter_context(render.Renderer(
                context, source_size=self.size, output_size=tuple(cfg.display.size),
                fit=cfg.display.fit, frame_provider=self.frame_for,
                cache_bytes=self._cache_bytes()))
            self.portrait = stack.enter_context(PortraitDisplay(
                context, self.renderer, self.stores, self.fps, enabled=cfg.display.portrait,
                fit=cfg.display.fit))
            stack.enter_context(self.pond.start(context, self.renderer.placement.viewport[2]))
            self.closed_layers = self._closed_layers()
            output = stack.enter_context(make_output(cfg, context, self.fps, pace=self.pace))
            self.controller = stack.enter_context(self._controller or open_controller(
                cfg.controller.device, mapping=cfg.controller.mapping, wait_for_file=True,
                on_event=lambda e: log.info("controller %s", e)))
            self.mapper = SteeringMapper(cfg.controller.mapping)
            self.osc = stack.enter_context(OscLink(cfg.osc, self.board, self._range_zones(),
                                                   self.clock))
            self.actions = GalleryActions(self, self.board.controls)
            stack.callback(self.board.controls.detach)
            self.board.set_info(config=config_for_page(cfg), library_root=self.library.root)
            preview = PreviewTap(self.board, self.clock)
            supervisor = Supervisor([self.camera, self.catalog, self.live_part, *self.pond.parts],
                                    stall_after=cfg.supervision.heartbeat_seconds,
                                    backoff_max=cfg.supervision.restart_backoff_max,
                                    on_restart=self._on_restart)
            supervisor.start()
            stack.callback(supervisor.stop)
            stack.callback(self._close_stores)
            stack.callback(self.flows.release)
            self.notifier.ready()
            stack.callback(self.notifier.stopping)
            return self._loop(output, supervisor, preview)

    def _range_zones(self) -> int:
        """How many ranges the stick's x picks from in range control (OSC's /vt/range K)."""
        return len(self.settings.range_spans) or self.settings.range_count

    def _loop(self, output, supervisor: Supervisor, preview: PreviewTap) -> int:
        start = self.clock()
        next_check = start
        while not self.stop_requested.is_set():
            if self.seconds is not None and self.clock() - start >= self.seconds:
                break
            if getattr(output, "should_close", False):
                break
            try:
                self.actions.run_pending(self.clock())
                self._tick()
                picture = self.portrait.picture(self._last_drawn if self._open else [],
                                                self.show, self.fade)
                if self._open:  # the sprites swim over the picture (closed: it alone)
                    picture = self.pond.frame(picture, self.stick, self.show, self.show_clip,
                                              move=not self.paused)
                output.write(picture)
                preview.offer(picture)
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
                supervisor.check()
                self._check_input()
                report(self, output, now)
                self.notifier.alive()  # the loop turns: systemd's watchdog is fed
        report(self, output, self.clock())
        log.info("stopping after %d frames", self.frames_drawn)
        return 0

    def _check_input(self) -> None:
        """The controller's reader thread has a heartbeat too: a dead or hung one is replaced
        (the visitor sees a neutral stick for a moment, never a frozen one)."""
        after = self.cfg.supervision.heartbeat_seconds
        if self.controller.stalled(after):
            log.warning("controller input stalled (no turn for %.0f s); restarting it", after,
                        extra={"part": "input"})
            self.board.record_restart("input")
            self.controller.restart()

    def _recover_playback(self) -> None:
        """Drop what is playing: the next tick picks a clip again."""
        self.show = self.show_clip = self.fade = None
        self._last_drawn = []
        self._drop_unused_stores()
        time.sleep(0.05)

    def _cache_bytes(self) -> int:
        """GPU frame cache: the frames of two clips (the one playing and the one fading out),
        at most 512 MiB. A bigger cache only fills up with frames of clips long gone."""
        frames = max(self.cfg.recording.seconds * self.cfg.camera.fps, 150)
        return int(min(512 << 20, 2 * frames * self.size[0] * self.size[1] * 4))

    def _on_restart(self, part, reason: str) -> None:
        """Counted on the status page; the reason is already there (the supervisor's warning
        reaches the recent errors through the board's log handler)."""
        self.board.record_restart(part.name)

    def _close_stores(self) -> None:
        for store in self.stores.values():
            store.close()
        self.stores.clear()

    def _install_signals(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        def handler(signum, frame):
            log.info("signal %d: finishing the clip being written, then exiting", signum)
            self.stop_requested.set()
        signal.signal(signal.SIGTERM, handler)
        signal.signal(signal.SIGINT, handler)
