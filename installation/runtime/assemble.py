"""The gallery's parts, built once per run by :func:`assemble`, in the order they need each other.

The parts have an order: the library before the picture size (a replayed camera's size, else
the newest clip's), the size before the renderer, the renderer before the 3D portrait (its
matte part beside it) and the sprite pond, the library before the page's actions. Each also
has a release that must run in reverse. Built here onto the run's ``ExitStack``, they come
back as one frozen :class:`GalleryParts`: a reader finds every part and its wiring in one
place, and the loop cannot swap a part halfway through a run. Starting them (the
supervisor's threads) is the gallery's, once it holds the parts, so no callback from a part's
thread finds them missing. What the parts need of the gallery comes in one
:class:`GalleryHooks`, not the gallery itself, so this module never imports the one that
imports it.
"""
from __future__ import annotations

import logging
import math
from contextlib import ExitStack
from dataclasses import dataclass
from typing import Callable

import cv2

# The analyses' solver (the selection's linear program), imported with the gallery, in the main
# thread before any part starts: imported lazily by the first analysis, it ran in a part's thread,
# often during a shutdown, holding the interpreter for its whole import (0.63 s at a load of 8,
# 0.26 s of CPU) while the main thread waited to log, join and exit
import scipy.optimize  # noqa: F401

import render
from capture import ClipLibrary
from installation.controllers import ControllerInput, SteeringMapper, open_controller
from installation.errors import UserError
from installation.runtime.config import GalleryConfig
from installation.runtime.display import make_output, source_size_for
from installation.runtime.frames import FrameStores, StillFrames
from installation.runtime.library_keeper import LibraryKeeper
from installation.runtime.parts.beats import BeatInbox, open_beats
from installation.runtime.parts.camera import CameraPart
from installation.runtime.parts.catalog import Catalog
from installation.runtime.parts.live_clip import LiveAnalysisPart, LiveClip
from installation.runtime.parts.loop_layers import LoopShows
from installation.runtime.parts.midi import MidiPart, open_midi
from installation.runtime.parts.portrait_display import PortraitDisplay
from installation.runtime.parts.portrait_mattes import PortraitMattes
from installation.runtime.parts.prepare import TextureSettings
from installation.runtime.parts.sprite_pond import PondLayer
from installation.runtime.parts.supervisor import Supervisor
from installation.runtime.remote.board import StatusBoard
from installation.runtime.remote.osc import OscLink
from installation.runtime.remote.sync import SyncLeader
from installation.runtime.remote.web_actions import (
    Controls,
    GalleryActions,
    PreviewTap,
    config_for_page,
)
from installation.texture.incremental import DENSE_LIMIT

log = logging.getLogger(__name__)
CLOSED = "closed"  # the store of the still shown outside gallery hours


@dataclass(frozen=True)
class GalleryParts:
    """What a running gallery is made of; ``size`` is the picture the clips are composited at,
    ``fps`` the display's rate."""

    library: ClipLibrary
    keeper: LibraryKeeper
    size: tuple[int, int]
    fps: float
    catalog: Catalog
    live_part: LiveAnalysisPart
    camera: CameraPart
    renderer: render.Renderer
    portrait: PortraitDisplay
    closed_layers: list[render.RegionLayer]
    output: render.Output
    controller: ControllerInput
    mapper: SteeringMapper
    osc: OscLink
    actions: GalleryActions
    preview: PreviewTap
    supervisor: Supervisor
    beats: BeatInbox
    midi: MidiPart | None  # [midi] port; None: "none"
    sync: SyncLeader | None  # [sync] role = "leader": each frame to the followers
    loops: LoopShows  # [texture] mode = "loop": the shows' loops per pixel (GL thread)


@dataclass(frozen=True)
class GalleryHooks:
    """What :func:`assemble` takes of the gallery: the pieces it made first and shares with the
    parts, and the callbacks the parts call (``on_*`` from their own threads; ``actions`` makes
    the page's actions, which run on the gallery's loop)."""

    board: StatusBoard
    stores: FrameStores
    pond: PondLayer
    clock: Callable[[], float]
    pace: bool                        # headless output paced at the display rate
    camera_pace: bool                 # a replayed camera paced at its own
    controller: ControllerInput | None  # replaces the configured device (tests, replays)
    frame_for: Callable              # (clip_id, index) -> BGR frame, for the renderer
    on_prepared: Callable
    on_live_clip: Callable
    on_recorded: Callable
    on_restart: Callable
    actions: Callable[[Controls, str], GalleryActions]  # (controls, library root)


def texture_settings(cfg: GalleryConfig) -> TextureSettings:
    """The method's settings and the gallery's ways of playing, from the config."""
    t = cfg.texture
    return TextureSettings(params=cfg.texture_params(), crossfade=t.crossfade,
                           transition=t.transition, regions=t.regions, background=t.background,
                           feather=t.feather, steer_region=t.steer_region,
                           range_count=cfg.controller.range_count,
                           range_spans=tuple((r.start, r.end) for r in cfg.controller.ranges),
                           dense_limit=max(DENSE_LIMIT, math.ceil(
                               cfg.recording.seconds * cfg.camera.fps * 1.1)))


def assemble(cfg: GalleryConfig, settings: TextureSettings, gallery: GalleryHooks,
             stack: ExitStack) -> GalleryParts:
    """Build the parts onto ``stack`` (which releases them) and wire them to ``gallery``'s
    hooks. Nothing is started: the supervisor's parts start when the gallery says so."""
    library = ClipLibrary(str(cfg.library.store))
    for note in library.recovery_notes:
        log.warning("library recovery: %s", note)
    size = source_size_for(cfg, library)
    fps = cfg.display.fps or cfg.camera.fps
    catalog = Catalog(library, settings, size)
    live_part = LiveAnalysisPart(settings, size, on_prepared=gallery.on_prepared)
    camera = CameraPart(
        cfg.camera.source, library, width=cfg.camera.width, height=cfg.camera.height,
        fps=cfg.camera.fps, depth=cfg.camera.depth, record_seconds=cfg.recording.seconds,
        motion_threshold=cfg.recording.motion_threshold,
        on_clip=gallery.on_live_clip, on_recorded=gallery.on_recorded,
        make_live=lambda clip_fps, clip_size: LiveClip(clip_fps, clip_size, size, settings),
        source_options={"loop": True, "pace": gallery.camera_pace})
    context = stack.enter_context(render.create_context(
        headless=cfg.display.output != "window", fullscreen=cfg.display.fullscreen,
        monitor=cfg.display.monitor, size=tuple(cfg.display.size)))
    renderer = stack.enter_context(render.Renderer(  # the canvas, or its [sync] viewport
        context, source_size=size, output_size=tuple(cfg.sync.canvas or cfg.display.size),
        viewport=cfg.sync.viewport, fit=cfg.display.fit,
        frame_provider=gallery.frame_for, cache_bytes=cache_bytes(cfg, size)))
    # the portrait's matted frames are prepared in a part, ahead of the drawing
    mattes = PortraitMattes(gallery.stores, size) if cfg.display.portrait else None
    portrait = stack.enter_context(PortraitDisplay(
        context, renderer, gallery.stores, fps, enabled=cfg.display.portrait,
        fit=cfg.display.fit, mattes=mattes))
    stack.enter_context(gallery.pond.start(context, renderer.placement.viewport[2]))
    loops = stack.enter_context(LoopShows(cfg.texture.mode == "loop"))
    closed = closed_layers(cfg, size, gallery.stores)
    output = stack.enter_context(make_output(cfg, context, fps, pace=gallery.pace,
                                             board=gallery.board))
    controller = stack.enter_context(gallery.controller or open_controller(
        cfg.controller.device, mapping=cfg.controller.mapping, wait_for_file=True,
        on_event=lambda e: log.info("controller %s", e)))
    osc = stack.enter_context(OscLink(cfg.osc, gallery.board, range_zones(settings),
                                      gallery.clock, start=False))
    actions = gallery.actions(gallery.board.controls, library.root)
    stack.callback(gallery.board.controls.detach)
    beats = open_beats(cfg, osc, stack, gallery.clock)
    midi = open_midi(cfg, beats, gallery.clock, gallery.board)
    sync = SyncLeader(cfg.sync, size, library.root) if cfg.sync.role == "leader" else None
    if sync is not None:
        stack.callback(sync.close)
    gallery.board.set_info(config=config_for_page(cfg), library_root=library.root)
    supervisor = Supervisor([camera, catalog, live_part, *gallery.pond.parts, *osc.parts,
                             *([midi] if midi is not None else []),
                             *([mattes] if mattes is not None else [])],
                            stall_after=cfg.supervision.heartbeat_seconds,
                            backoff_max=cfg.supervision.restart_backoff_max,
                            on_restart=gallery.on_restart)
    keeper = LibraryKeeper(library, catalog, gallery.pond, cfg.library.max_clips,
                           cfg.library.max_bytes)
    return GalleryParts(library=library, keeper=keeper, size=size, fps=fps, catalog=catalog,
                        live_part=live_part, camera=camera, renderer=renderer,
                        portrait=portrait, closed_layers=closed, output=output,
                        controller=controller, mapper=SteeringMapper(cfg.controller.mapping),
                        osc=osc, actions=actions,
                        preview=PreviewTap(gallery.board, gallery.clock),
                        supervisor=supervisor, beats=beats, midi=midi, sync=sync, loops=loops)


def range_zones(settings: TextureSettings) -> int:
    """How many ranges the stick's x picks from in range control (OSC's /vt/range K)."""
    return len(settings.range_spans) or settings.range_count


def closed_layers(cfg: GalleryConfig, size: tuple[int, int],
                  stores: FrameStores) -> list[render.RegionLayer]:
    """Black, or the configured still (put into ``stores``), for the hours the gallery is
    closed. An unreadable still is refused before the gallery opens, not when it first closes."""
    path = cfg.schedule.closed_image
    if path is None:
        return []
    image = cv2.imread(str(path))
    if image is None:
        raise UserError(f"schedule.closed: {path} is not an image OpenCV can read; give a "
                        "PNG or JPEG, or \"black\"")
    stores.put(CLOSED, StillFrames(image, size))
    return [render.RegionLayer(0, (CLOSED, 0), None, 0.0, "cut")]


def cache_bytes(cfg: GalleryConfig, size: tuple[int, int]) -> int:
    """GPU frame cache: the frames of two clips (the one playing and the one fading out), at
    most 512 MiB. A bigger cache only fills up with frames of clips long gone."""
    frames = max(cfg.recording.seconds * cfg.camera.fps, 150)
    return int(min(512 << 20, 2 * frames * size[0] * size[1] * 4))
