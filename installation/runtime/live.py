"""A visitor's clip while it is being recorded: it grows, and plays as soon as it can.

The camera thread hands every frame to :meth:`LiveClip.add`: the pixels go to a
:class:`LiveFrames` store (for the renderer), a small copy (for velocities and regions), and its
features to the :class:`IncrementalAnalyzer`, whose background threads grow the graph. The live
analysis part turns the analyzer's state into a full :class:`Analysis` with steering tables every
half second once a snapshot is playable, so the clip is steerable from its first playable
moment; the gallery swaps that in between two frames. When the recording is finished the part
prepares the clip from the library file (regions included) and the show moves onto it.
"""
from __future__ import annotations

import itertools
import logging
import os
import threading
import time
from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from capture import ClipInfo
from installation.region_texture import still_frame
from installation.runtime.frames import FileFrames, LiveFrames
from installation.runtime.parts import Part
from installation.runtime.prepare import (ANALYSIS_WIDTH, PreparedClip, TextureSettings,
                                         analyze_small)
from installation.runtime.show import Show, build_show
from installation.texture.analysis import Analysis
from installation.texture.features import frame_features
from installation.texture.incremental import IncrementalAnalyzer
from installation.texture.steering import SteeringTables
from installation.texture.velocity import frame_velocities

log = logging.getLogger(__name__)
_serial = itertools.count(1)
MAX_BACKLOG = 2  # finished clips waiting to be prepared; older ones go to the catalog


@dataclass(frozen=True)
class LiveTexture:
    """What the live part publishes: an analysis of the first ``frames`` frames, steerable."""

    frames: int
    analysis: Analysis
    tables: SteeringTables


class LiveClip:
    def __init__(self, fps: float, capture_size: tuple[int, int], render_size: tuple[int, int],
                 settings: TextureSettings, clock=time.monotonic):
        self.clip_id = f"live-{next(_serial)}"
        self.fps = fps
        self.capture_size = capture_size
        self.settings = settings
        self.store = LiveFrames(render_size)
        self.analyzer = IncrementalAnalyzer(settings.params)
        self.clock = clock
        self.started = clock()
        self.small: list[np.ndarray] = []
        self.velocity = np.zeros((0, 2), np.float32)  # of the first frames, grown by the part
        self.texture: LiveTexture | None = None  # published by the live part
        self.info: ClipInfo | None = None
        self.prepared: PreparedClip | None = None
        self.failed: str | None = None
        self.time_to_playable: float | None = None
        self._lock = threading.Lock()
        w = capture_size[0]
        self._factor = max(1, round(w / ANALYSIS_WIDTH))

    # camera thread
    def add(self, index: int, image: np.ndarray) -> None:
        h, w = image.shape[:2]
        f = self._factor
        small = cv2.resize(image, (w // f, h // f), interpolation=cv2.INTER_AREA) if f > 1 \
            else image.copy()
        self.store.append(image)
        with self._lock:
            self.small.append(small)
        self.analyzer.append(frame_features(small[None], self.settings.params.feature_width))

    def finish(self, info: ClipInfo) -> None:
        self.info = info

    def fail(self, reason: str) -> None:
        self.failed = reason
        self.analyzer.close()

    @property
    def done(self) -> bool:
        """Nothing more will change: prepared (or failed)."""
        return self.prepared is not None or self.failed is not None

    def frames_so_far(self) -> np.ndarray:
        with self._lock:
            return np.stack(self.small)

    # gallery thread
    def show(self, settings: TextureSettings, seed: int) -> Show | None:
        tex = self.texture
        if tex is None:
            return None
        return build_show(self.clip_id, self.store.size, tex.analysis, seed=seed,
                          crossfade=settings.crossfade, transition=settings.transition,
                          tables=tex.tables, steer_region=settings.steer_region)

    def refresh(self, show: Show) -> None:
        """Move a playing show of this clip onto the newest published analysis."""
        tex = self.texture
        if tex is not None and show.tracks[0].analysis is not tex.analysis:
            show.replace_graph(0, tex.analysis, tex.tables)


class LiveAnalysisPart(Part):
    """Publishes steerable analyses of the clip being recorded, and prepares every finished
    clip (closing its analyzer), also one that a newer recording overtook before it was done."""

    name = "live-analysis"
    idle_sleep = 0.05

    def __init__(self, settings: TextureSettings, size: tuple[int, int],
                 on_prepared: Callable[[LiveClip], None] = lambda clip: None,
                 refresh_seconds=0.5, clock=time.monotonic):
        super().__init__(clock)
        self.settings = settings
        self.size = size
        self.on_prepared = on_prepared
        self.refresh_seconds = refresh_seconds
        self._clips: list[LiveClip] = []
        self._lock = threading.Lock()
        self._next = 0.0

    def follow(self, clip: LiveClip) -> None:
        with self._lock:
            self._clips.append(clip)

    def step(self) -> bool:
        with self._lock:
            self._clips = [c for c in self._clips if not c.done]
            clips = list(self._clips)
        finished = [c for c in clips if c.info is not None]
        for clip in finished[:-MAX_BACKLOG]:
            # recordings outrun preparation (a soak, a slow machine): drop the oldest here;
            # the catalog prepares them from the library when it next scans
            clip.failed = "left to the catalog"
            clip.analyzer.close()
        if finished:
            self._prepare(finished[-MAX_BACKLOG:][0])
            return True
        return bool(clips) and self._refresh(clips[-1])

    def _refresh(self, clip: LiveClip) -> bool:
        now = self.clock()
        snap = clip.analyzer.snapshot
        if now < self._next or snap is None or not snap.playable:
            return False
        if clip.texture is not None and clip.texture.frames >= snap.frames:
            return False
        self._next = now + self.refresh_seconds
        analysis = clip.analyzer.analysis()
        self.beat()
        tables = SteeringTables(analysis, velocity=self._velocities(clip, analysis.n))
        clip.texture = LiveTexture(analysis.n, analysis, tables)
        if clip.time_to_playable is None:
            clip.time_to_playable = now - clip.started
            log.info("visitor clip playable after %.2f s (%d frames)", clip.time_to_playable,
                     analysis.n)
        return True

    @staticmethod
    def _velocities(clip: LiveClip, n: int) -> np.ndarray:
        """Velocities for the first n frames, computing only the frames not yet done (kept on
        the clip, so a new clip or a restarted part never mixes two clips' velocities)."""
        done = len(clip.velocity)
        if n > done:
            small = clip.frames_so_far()[max(done - 1, 0):n]
            fresh = frame_velocities(small)
            # the previous last frame only had a copy of its neighbour's velocity: redo it
            clip.velocity = np.concatenate([clip.velocity[:max(done - 1, 0)], fresh])[:n]
        return clip.velocity[:n]

    def _prepare(self, clip: LiveClip) -> None:
        info = clip.info
        clip.analyzer.close()  # the recording is whole: preparation works on its frames
        if not os.path.exists(info.video):  # recordings outran the analysis; retention won
            log.info("clip %s left the library before it was prepared", info.name)
            clip.failed = "removed from the library"
            clip.analyzer.close()
            return
        try:
            small = clip.frames_so_far()[: info.frames]
            analysis, tables, regions, region_tables = analyze_small(
                small, self.settings, (info.width, info.height), beat=self.beat)
            clip.prepared = PreparedClip(info.name, FileFrames(info.video, self.size,
                                                               frames=info.frames),
                                         info.fps, analysis, tables, regions, region_tables,
                                         still_frame(small))
        except (ValueError, OSError) as exc:
            log.warning("the visitor clip %s cannot play as a texture: %s", info.name, exc)
            clip.failed = str(exc)
        finally:
            clip.analyzer.close()
        if clip.prepared is not None:
            self.on_prepared(clip)
