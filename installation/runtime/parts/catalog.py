"""The catalog: library clips prepared as textures in the background, for attract mode.

Preparing a clip takes a second or a few (decode, analysis, steering tables), so it happens in
a supervised part, newest clips first, and the gallery only ever sees finished
:class:`PreparedClip` objects. A clip that fails to prepare (corrupt, too short to loop) is
reported once and skipped; it never stops the others.
"""
from __future__ import annotations

import logging
import os
import threading
import time

from capture import ClipLibrary
from installation.runtime.parts.prepare import PreparedClip, TextureSettings, prepare_clip
from installation.runtime.parts.supervisor import Part

log = logging.getLogger(__name__)


class Catalog(Part):
    name = "analysis"
    idle_sleep = 1.0

    def __init__(self, library: ClipLibrary, settings: TextureSettings, size: tuple[int, int],
                 max_clips: int = 12, rescan_seconds: float = 10.0, clock=time.monotonic):
        super().__init__(clock)
        self.library = library
        self.settings = settings
        self.size = size
        self.max_clips = max_clips
        self.rescan_seconds = rescan_seconds
        self._ready: dict[str, PreparedClip] = {}
        self._order: list[str] = []  # newest first
        self._skipped: dict[str, str] = {}  # clip name -> why it cannot play
        self._reported: set[str] = set()  # library problems already logged
        self._lock = threading.Lock()
        self._next_scan = 0.0
        # (clips, bytes on disk) at the last scan, for the status page: the scan has read every
        # clip's size already, so a status request never walks the store
        self.library_totals: tuple[int, int] | None = None

    def ready(self) -> list[PreparedClip]:
        """Prepared clips, newest first."""
        with self._lock:
            return [self._ready[n] for n in self._order if n in self._ready]

    def ready_names(self) -> list[str]:
        with self._lock:
            return list(self._ready)

    def rate_notes(self) -> dict[str, str]:
        """The ready clips that cannot jump as often as asked, and why (the page's clip list)."""
        with self._lock:
            return {n: c.rate_note for n, c in self._ready.items() if c.rate_note}

    def add(self, prepared: PreparedClip) -> None:
        """A clip prepared elsewhere (a visitor's, just recorded) joins the rotation."""
        with self._lock:
            self._ready[prepared.clip_id] = prepared
            if prepared.clip_id in self._order:
                self._order.remove(prepared.clip_id)
            self._order.insert(0, prepared.clip_id)
            self._trim()

    def forget(self, names: list[str]) -> None:
        """Clips removed from the library (retention) leave the rotation."""
        with self._lock:
            for n in names:
                clip = self._ready.pop(n, None)
                if clip is not None:
                    clip.store.close()
                if n in self._order:
                    self._order.remove(n)

    def _trim(self) -> None:
        """Keep the newest ``max_clips`` in the order, and release every prepared clip that
        is not among them (a rebuilt order can drop an old clip that is still in _ready)."""
        del self._order[self.max_clips:]
        for n in [n for n in self._ready if n not in self._order]:
            self._ready.pop(n).store.close()

    def step(self) -> bool:
        now = self.clock()
        if now < self._next_scan:
            return False
        clips, problems = self.library.scan()
        self.library_totals = (len(clips), sum(c.size_bytes for c in clips))
        for p in problems:
            if str(p) not in self._reported:
                log.warning("library: %s (skipped)", p)
                self._reported.add(str(p))
        clips = sorted(clips, key=lambda c: c.created, reverse=True)[: self.max_clips]
        present = self.library.names()  # clips removed by hand or by retention leave
        self.forget([n for n in self.ready_names() if n not in present])
        self._skipped = {n: why for n, why in self._skipped.items() if n in present}
        with self._lock:
            todo = [c for c in clips if c.name not in self._ready and c.name not in self._skipped]
        if not todo:
            self._next_scan = now + self.rescan_seconds
            return False
        clip = todo[0]
        try:
            prepared = prepare_clip(clip.video, clip.name, self.size, self.settings,
                                    frames=clip.frames, beat=self.beat)
        except Exception as exc:  # noqa: BLE001 - a crash would retry this clip forever
            if not os.path.isdir(clip.folder):
                log.info("clip %s left the library while it was prepared", clip.name)
                return True
            log.warning("clip %s cannot play as a texture: %s (skipped)", clip.name, exc)
            self._skipped[clip.name] = str(exc)
            return True
        with self._lock:
            self._ready[clip.name] = prepared
            names = [c.name for c in clips]
            self._order = [n for n in names if n in self._ready]
            self._trim()
        log.info("clip %s ready for attract mode (%d frames)", clip.name, prepared.analysis.n)
        if prepared.rate_note:
            log.warning("clip %s: %s", clip.name, prepared.rate_note)
        return True
