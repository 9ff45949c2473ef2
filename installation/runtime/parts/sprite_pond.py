"""The gallery's sprite pond: each visitor's clip also becomes a video sprite that swims over
whatever the gallery plays, the newest steered by the controller, the others wandering.

Two halves, because the analysis takes seconds and the picture may not wait:

* :class:`SpriteAnalysisPart`, a supervised part: a finished recording is decoded at about the
  size it has on screen (bounded, as is its length), matted (its depth when it has some, else
  against its median background), cut into sprites and analysed
  (:func:`installation.sprites.model.analyze_sprite`). A clip with no sprite in it is said in
  one line; it plays on as an ordinary texture clip.
* :class:`PondLayer`, on the GL thread: once per output frame it takes the finished sprites
  into the :class:`~installation.sprites.pond.Pond` (the oldest leaving beyond its capacity),
  steps it and draws it over the renderer's output texture, straight on the GPU. What the
  gallery plays is the background, unless that is a pond sprite's own clip (the fish would
  swim twice) or nothing plays: then the newest sprite's background plate.

Privacy: a sprite leaves with its clip. When the library's retention removes a clip, its sprite
leaves the pond (its textures released on the next frame) and a pending analysis is dropped.
"""
from __future__ import annotations

import logging
import os
import threading
from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np

from capture import ClipInfo
from installation.errors import UserError
from installation.runtime.config import SpritesSection
from installation.runtime.parts.prepare import decode_small
from installation.runtime.parts.supervisor import Part
from installation.sprites.background_matte import BackgroundMatte, background_plate
from installation.sprites.extract import extract_sprites
from installation.sprites.model import SpriteModel, analyze_sprite
from installation.sprites.pond import Pond
from installation.sprites.sprite_distance import FEATURE_WIDTH
from installation.texture.analysis import TextureParams
from render.sprites import SpriteRenderer

log = logging.getLogger(__name__)
MAX_WIDTH = 640  # sprite frames are decoded at most this wide, and at most MAX_SECONDS of
MAX_SECONDS = 15.0  # them: a 2-minute 1080p recording would hold 22 GB of frames while it is
# matted, its sheet would pass the GPU's layer limit, and the analysis's longest step (between
# two heartbeats) grows with the pixels; 15 s of a subject moving about is repertoire enough
MAX_FRAMES = 900  # nor more frames, whatever the rate: one GPU layer each (2048: a usual limit)


@dataclass(frozen=True)
class PondSprite:
    """An analysed visitor clip, ready to join the pond."""

    clip: str  # the library clip's name
    model: SpriteModel
    plate: np.ndarray  # BGR: the still background behind the sprite


def sprite_masks(frames: np.ndarray, info: ClipInfo, matte: str, beat) -> list[np.ndarray]:
    """One bool matte per frame: the depth matte when ``matte`` asks for it (or is "auto" and
    the clip has depth), else the background matte."""
    if matte == "depth" or (matte == "auto" and info.has_depth):
        from capture.depth_frames import read_depth, require_depth
        from installation.depth.matte import depth_mattes
        require_depth(info.folder)
        size = (frames.shape[2], frames.shape[1])
        depths = [cv2.resize(read_depth(info.folder, i), size, interpolation=cv2.INTER_NEAREST)
                  for i in range(len(frames))]
        return [m > 127 for m in depth_mattes(frames, depths, None, lambda *_: beat())]
    return BackgroundMatte(frames).masks(lambda *_: beat())


def analyze_clip(info: ClipInfo, cfg: SpritesSection, width: int, beat) -> PondSprite:
    """The sprite of a recorded clip, decoded about ``width`` wide; UserError when the clip
    holds no sprite (nothing moves over a still background, or the camera moved)."""
    limit = int(min(MAX_SECONDS * info.fps, MAX_FRAMES))
    frames, fps, _ = decode_small(info.video, width, limit=limit, at_most=True)
    beat()
    masks = sprite_masks(frames, info, cfg.matte, beat)
    clip = extract_sprites(frames, masks, fps, mirror=cfg.mirror, what=f"clip {info.name}")
    beat()
    model = analyze_sprite(clip, TextureParams(feature_width=FEATURE_WIDTH, fps=fps),
                           directions=cfg.directions, progress=lambda *_: beat())
    return PondSprite(info.name, model, background_plate(frames))


class SpriteAnalysisPart(Part):
    """Analyses finished recordings one at a time, oldest first; the gallery collects the
    results with :meth:`finished`. ``width``: the width a clip has on screen."""

    name = "sprites"
    idle_sleep = 0.2

    def __init__(self, cfg: SpritesSection, width: int = MAX_WIDTH, **kwargs):
        super().__init__(**kwargs)
        self.cfg = cfg
        self.width = min(int(width), MAX_WIDTH)
        self._lock = threading.Lock()
        self._todo: deque[ClipInfo] = deque()
        self._done: deque[PondSprite] = deque()

    def recorded(self, info: ClipInfo) -> None:
        """A visitor's recording is finished (camera thread)."""
        with self._lock:
            self._todo.append(info)

    def forget(self, names) -> None:
        """Clips removed from the library: their analyses are not started."""
        names = set(names)
        with self._lock:
            self._todo = deque(i for i in self._todo if i.name not in names)

    def finished(self) -> list[PondSprite]:
        with self._lock:
            done, self._done = list(self._done), deque()
        return done

    def step(self) -> bool:
        with self._lock:
            if not self._todo:
                return False
            info = self._todo.popleft()
        try:
            sprite = analyze_clip(info, self.cfg, self.width, self.beat)
        except Exception as exc:  # noqa: BLE001 - the clip stays a texture clip, whatever broke
            if not os.path.exists(info.video):
                log.info("clip %s left the library before its sprite was found", info.name)
            elif isinstance(exc, UserError):
                log.info("clip %s has no sprite (%s); it plays as a texture only", info.name,
                         exc)
            else:
                log.warning("the sprite of clip %s could not be analysed (%s: %s); it plays as "
                            "a texture only", info.name, type(exc).__name__, exc,
                            extra={"part": self.name})
            return True
        with self._lock:
            self._done.append(sprite)
        log.info("clip %s joins the sprite pond (%d frames)", info.name, sprite.model.frames)
        return True


def playing_clip(show, show_clip) -> str | None:
    """The library name of what plays: a visitor's clip still playing live (``live-N``) is
    already its recording once that is finished."""
    info = getattr(show_clip, "info", None)
    if info is not None:
        return info.name
    return show.clip_id if show is not None else None


class PondLayer:
    """The pond on the gallery's picture. Made with the gallery (no GL), drawn once
    :meth:`start` gave it the GL context. Disabled, it draws nothing and costs nothing:
    :meth:`frame` hands back the picture it is given."""

    def __init__(self, cfg: SpritesSection, size: tuple[int, int], seed: int = 0, board=None):
        self.cfg = cfg
        self.enabled = cfg.enabled
        self.size = size
        self.board = board
        self.part = SpriteAnalysisPart(cfg)
        self.pond = Pond(size, capacity=cfg.capacity, seed=seed)
        self.clips: dict[int, PondSprite] = {}  # pond sprite id -> its clip
        self._removed: deque[str] = deque()  # clip names retention removed (camera thread)
        self.canvas: SpriteRenderer | None = None

    def start(self, context, width: int) -> "PondLayer":
        """The GL side, on the GL thread; ``width``: how wide a clip is on screen (sprites are
        analysed at about that size)."""
        self.part.width = min(int(width), MAX_WIDTH)
        if self.enabled:
            self.canvas = SpriteRenderer(context, self.size, np.zeros((1, 1, 3), np.uint8))
        return self

    @property
    def parts(self) -> list[Part]:
        return [self.part] if self.enabled else []

    def recorded(self, info: ClipInfo) -> None:
        if self.enabled:
            self.part.recorded(info)

    def forget(self, names) -> None:
        """Retention removed these clips (any thread): their sprites leave on the next frame."""
        if self.enabled:
            self.part.forget(names)
            self._removed.extend(names)

    def _update(self) -> None:
        gone = set()
        while self._removed:
            gone.add(self._removed.popleft())
        for sprite in self.part.finished():
            if sprite.clip not in gone:
                self.clips[self.pond.add(sprite.model)] = sprite
        for sid, sprite in list(self.clips.items()):
            if sprite.clip in gone:
                self.pond.remove(sid)
        present = {s.id for s in self.pond.sprites}
        changed = set(self.clips) != present
        self.clips = {sid: s for sid, s in self.clips.items() if sid in present}
        if changed and not self.clips:  # the last one left: its crops leave the GPU now
            self.pond.draw(self.canvas)
        if changed and self.board is not None:
            self.board.set_info(sprites={"count": len(self.clips), "capacity": self.cfg.capacity,
                                         "clips": [s.clip for s in self.clips.values()]})

    def frame(self, picture, stick, show=None, show_clip=None, move: bool = True):
        """The picture to show after ``picture`` (a renderer, its ``output_texture`` drawn)
        has the gallery's frame: ``picture`` itself while the pond is empty, else the sprites
        over it. ``stick`` steers the newest (None: it wanders); ``show`` and ``show_clip``:
        what plays; ``move`` False holds the pond (paused)."""
        if not self.enabled:
            return picture
        self._update()
        if not self.clips:
            return picture
        playing = playing_clip(show, show_clip)
        if playing is None or playing in {s.clip for s in self.clips.values()}:
            self.canvas.set_background(self.clips[max(self.clips)].plate)
        else:
            self.canvas.set_background_texture(picture.output_texture)
        if move:
            self.pond.step(stick)
        self.pond.draw(self.canvas)
        return self.canvas

    def release(self) -> None:
        for sid in list(self.clips):
            self.pond.remove(sid)
        self.clips.clear()
        if self.canvas is not None:
            self.canvas.release()
            self.canvas = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.release()
