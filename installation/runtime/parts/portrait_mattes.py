"""The gallery portrait's matted frames, prepared ahead of the drawing in a supervised part.

A matted portrait frame (the subject cut out by its colour matte and laid over the background
plate, ``render.portrait_layers``) holds up seen from the side where the torn depth mesh does
not: no sawtoothed outline, no outliers flying off as specks, no void past the picture's edges.
But its matte costs about 0.6 s a frame at 640x360 (GrabCut, then the plate's inpainting), far
past a drawn frame's budget. So :class:`PortraitMattes` prepares each portrait clip's frames
as matted meshes in its own thread, one frame a step (the part beats between frames), and the
drawing thread takes a frame's matted mesh when it is ready and draws the torn mesh otherwise:
:meth:`PortraitMattes.ready` only looks, it never waits on a matte.

Which frames: those the drawing asked for and did not find, newest first (of the clips it
still shows); then the frames of the clips the drawing shows, each onward from its last miss
(a texture plays on from there).
Each clip's background (the wall its visitor hid, as its other frames saw it:
``installation.depth.background``) is found once, before its first frame. The meshes are kept
in an LRU bounded by bytes; when it is full, a frame of a clip no longer shown goes first, and
only a miss evicts a shown clip's frame, so a clip too long for the budget does not churn.
The part reads the clips through its own decoders, never through the drawing's stores' locks.
"""
from __future__ import annotations

import logging
import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import cv2
import numpy as np

from installation.depth.background import clip_background, spread
from installation.depth.box import subject_range
from installation.depth.matte import portrait_matte
from installation.runtime.frames import FileFrames, FrameStore
from installation.runtime.parts.portrait_depth import clip_depth
from installation.runtime.parts.supervisor import Part
from render.portrait_grid import MeshDepth, MeshMaker, default_step

log = logging.getLogger(__name__)
MATTE_BYTES = 256 << 20  # ~100 matted frames at 640x360, ~800 at 160x120
MISSES = 64  # the drawing's misses remembered (the newest)
Key = tuple[str, int]  # (clip id, frame index)


@dataclass
class _Clip:
    """One portrait clip as the part reads it: its own decoder, its depth folder, the frame to
    prepare next and the background its frames' plates take (None: not found yet)."""

    frames: FileFrames
    folder: str
    next: int = 0
    behind: tuple[np.ndarray, np.ndarray] | None = None
    looked: bool = False
    done: set[int] = field(default_factory=set)  # frames prepared (kept or evicted since)


class PortraitMattes(Part):
    """Matted meshes of the portrait clips in ``stores`` (the gallery's own dict: a clip that
    leaves it leaves the cache) at the gallery's picture ``size``, kept within ``budget``
    bytes. ``matte(colour, depth)`` is the soft matte of one frame."""

    name = "portrait mattes"
    idle_sleep = 0.05

    def __init__(self, stores: Mapping[str, FrameStore], size: tuple[int, int],
                 budget: int = MATTE_BYTES,
                 matte: Callable[[np.ndarray, np.ndarray], np.ndarray] = portrait_matte,
                 clock: Callable[[], float] = time.monotonic):
        super().__init__(clock)
        self.stores, self.size, self.budget, self.matte = stores, tuple(size), budget, matte
        # the drawing's renderer has the same grids: a mesh made here is drawn there as is
        self.maker = MeshMaker(self.size, default_step(self.size))
        self.prepared = 0  # frames prepared over the run
        self._lock = threading.Lock()  # held for dict operations only, never for a matte
        self._ready: OrderedDict[Key, MeshDepth] = OrderedDict()  # least recently drawn first
        self._bytes = 0
        self._misses: deque[Key] = deque(maxlen=MISSES)
        self._shown: frozenset[str] = frozenset()
        self._clips: dict[str, _Clip | None] = {}  # None: not a portrait clip, or it failed

    # --- the drawing thread's side -------------------------------------------------------------
    def ready(self, key: Key) -> MeshDepth | None:
        """The frame's matted mesh if it is prepared, else None (and the part hears of the
        miss); never waits for one."""
        with self._lock:
            mesh = self._ready.get(key)
            if mesh is not None:
                self._ready.move_to_end(key)
            elif key not in self._misses:
                self._misses.append(key)
            return mesh

    def show(self, clip_ids) -> None:
        """The clips the drawing shows now: their frames are prepared ahead, and kept."""
        self._shown = frozenset(clip_ids)

    def cached(self) -> tuple[list[Key], int]:
        """(the frames held, least recently drawn first; their bytes)."""
        with self._lock:
            return list(self._ready), self._bytes

    # --- the part's thread ---------------------------------------------------------------------
    def step(self) -> bool:
        self._forget_gone()
        key, miss = self._next()
        if key is None:
            return False
        clip = self._clip(key[0])
        if clip is None:
            return True
        if miss:  # ahead of the drawing, onward from here
            clip.next = key[1] + 1
        try:
            if not clip.looked:
                self._find_background(clip)
                self.beat()
            mesh = self._prepare(clip, key[1])
        except Exception as exc:  # noqa: BLE001 - one bad clip must not stop the others
            log.warning("portrait clip %s cannot be matted: %s (drawn torn)", key[0], exc)
            self._clips[key[0]] = None
            return True
        clip.done.add(key[1])
        self._keep(key, mesh, miss)
        self.prepared += 1
        return True

    def teardown(self) -> None:
        for clip in self._clips.values():
            if clip is not None:
                clip.frames.close()
        self._clips.clear()

    def _next(self) -> tuple[Key | None, bool]:
        """The frame to prepare next and whether the drawing missed it; (None, False) when
        there is none, or the cache is full of shown clips' frames and nobody missed."""
        with self._lock:
            while self._misses:
                key = self._misses.pop()
                if key not in self._ready and key[0] in self._shown and \
                        self._clip_known(key[0]) is not False:  # not a stale miss
                    return key, True
            full = self._bytes >= self.budget and all(k[0] in self._shown for k in self._ready)
        if full:
            return None, False
        for cid in sorted(self._shown):
            clip = self._clip(cid)
            if clip is None or len(clip.done) >= len(clip.frames):
                continue
            count = len(clip.frames)
            while clip.next % count in clip.done:
                clip.next += 1
            return (cid, clip.next % count), False
        return None, False

    def _clip_known(self, cid: str) -> bool | None:
        """False for a clip known to draw torn only; None or True otherwise."""
        return cid not in self._clips or self._clips[cid] is not None

    def _clip(self, cid: str) -> _Clip | None:
        if cid not in self._clips:
            store = self.stores.get(cid)
            depth = clip_depth(store) if store is not None else None
            self._clips[cid] = None
            if depth is not None:
                try:
                    frames = FileFrames(store.path, store.size, frames=len(store))
                except Exception as exc:  # noqa: BLE001 - it left the library: drawn torn
                    log.warning("portrait clip %s cannot be matted: %s (drawn torn)", cid, exc)
                else:
                    self._clips[cid] = _Clip(frames, depth.folder)
        return self._clips[cid]

    def _depth(self, clip: _Clip, index: int) -> np.ndarray:
        from capture.depth_frames import read_depth
        depth = read_depth(clip.folder, index)
        if (depth.shape[1], depth.shape[0]) != self.size:  # a depth is never blended
            depth = cv2.resize(depth, self.size, interpolation=cv2.INTER_NEAREST)
        return depth

    def _find_background(self, clip: _Clip) -> None:
        """The wall behind the clip's subject as frames spread through it saw it (at the
        subject's depth, the middle of the nearest body's box in the first frame)."""
        clip.looked = True
        box = subject_range(self._depth(clip, 0))
        if box is None:
            return

        def pairs():
            for i in spread(len(clip.frames)):
                self.beat()
                yield clip.frames.get(i), self._depth(clip, i)
        clip.behind = clip_background(pairs(), (box[0] + box[1]) / 2)

    def _prepare(self, clip: _Clip, index: int) -> MeshDepth:
        colour, depth = clip.frames.get(index), self._depth(clip, index)
        alpha = self.matte(colour, depth)
        self.beat()
        self.maker.set_behind(*(clip.behind or (None,)))
        return self.maker.prepare(depth, alpha, colour)

    def _keep(self, key: Key, mesh: MeshDepth, miss: bool) -> None:
        """Into the cache; over the budget, frames of clips not shown go first, then (for a
        miss only) the shown clips' least recently drawn ones. A frame prepared ahead that
        finds the cache full of shown frames is let go but stays done: it is made again only
        when the drawing misses it, so a clip longer than the budget does not churn."""
        with self._lock:
            self._ready[key] = mesh
            self._bytes += mesh.nbytes
            while self._bytes > self.budget and len(self._ready) > 1:
                victims = [k for k in self._ready if k[0] not in self._shown] or \
                    ([k for k in self._ready if k != key] if miss else [])
                if not victims:
                    self._bytes -= self._ready.pop(key).nbytes
                    break
                self._bytes -= self._ready.pop(victims[0]).nbytes
                clip = self._clips.get(victims[0][0])
                if clip is not None:
                    clip.done.discard(victims[0][1])

    def _forget_gone(self) -> None:
        gone = [cid for cid in self._clips if cid not in self.stores]
        for cid in gone:
            clip = self._clips.pop(cid)
            if clip is not None:
                clip.frames.close()
        if gone:
            with self._lock:
                for key in [k for k in self._ready if k[0] in gone]:
                    self._bytes -= self._ready.pop(key).nbytes
