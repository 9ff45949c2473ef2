"""The library's side of the gallery: retention as soon as a recording ends, a visitor's
prepared clip joining the rotation only if it is still in the library, and the page's deletion.

Retention runs when a recording is finished (the camera's thread), not when the analysis gets
to the clip, so the disk stays bounded even when recordings outrun the analysis; the new clip,
the pinned clips and whatever is on screen are never removed. A visitor clip prepared (the live
analysis' thread) while retention removed it is closed, not added. One lock keeps the three
apart."""
from __future__ import annotations

import logging
import os
import threading

log = logging.getLogger(__name__)


class LibraryKeeper:
    def __init__(self, library, catalog, pond, max_clips: int, max_bytes: int):
        self.library, self.catalog, self.pond = library, catalog, pond
        self.max_clips, self.max_bytes = max_clips, max_bytes
        self._lock = threading.Lock()

    def recorded(self, name: str, keep: set[str]) -> None:
        """Retention after clip ``name`` was recorded, keeping it and ``keep``."""
        with self._lock:
            removed = self.library.enforce_retention(self.max_clips, self.max_bytes,
                                                     keep=tuple({name, *keep}))
        if removed:
            self.catalog.forget(removed)
            self.pond.forget(removed)
            log.info("retention removed %s", ", ".join(removed))

    def prepared(self, video: str, clip) -> None:
        """A visitor clip finished and prepared (``clip``: its PreparedClip, ``video`` its
        file) joins the rotation, unless retention removed it from the library meanwhile."""
        with self._lock:
            if os.path.exists(video):
                self.catalog.add(clip)
                return
        log.info("clip %s left the library while it was prepared", clip.clip_id)
        clip.store.close()

    def remove(self, name: str) -> None:
        """Delete clip ``name`` from the library (the page's delete, on its worker thread)."""
        with self._lock:
            self.library.remove(name)
