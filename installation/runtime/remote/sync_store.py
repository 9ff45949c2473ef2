"""What a leader publishes in the shared store for its followers (its regions' masks, its flows'
plans): files named by a digest of what they hold, so a name read is never a half-changed
file, and written whole, so a follower reading over a network mount never reads half of one;
made and written by a :class:`Publisher`, off the thread that draws."""
from __future__ import annotations

import hashlib
import logging
import os
import re
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np

log = logging.getLogger(__name__)

DIGEST = re.compile(r"[0-9a-f]{16}")  # what names a published file


def content_digest(*parts: bytes) -> str:
    """The 16 hex digits of the SHA-1 of ``parts`` that name a published file."""
    sha = hashlib.sha1()
    for part in parts:
        sha.update(part)
    return sha.hexdigest()[:16]


def write_whole(path: str, **arrays: np.ndarray) -> None:
    """``arrays`` as a compressed ``.npz`` at ``path`` unless it is there: written under a
    temporary name and renamed, so the name holds the whole file or nothing."""
    if os.path.exists(path):
        return
    temporary = f"{path}.{os.getpid()}.tmp.npz"
    np.savez_compressed(temporary, **arrays)
    os.replace(temporary, path)


class Publisher:
    """Runs the leader's publishing off the thread that draws, one file at a time.

    Naming a file costs a pass over it (SHA-1: about 0.05 s for four 1080p masks) and writing it
    a compression (0.09 s CPU, 0.25 s wall on a loaded machine): up to 15 frames at 60 fps, at
    every change of clip, had the drawing waited for it. The followers need no hurry: until a
    file is named they hold their last picture, as they do while the store's copy lags."""

    def __init__(self):
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sync publish")

    def submit(self, what: str, job: Callable[[], str | None]) -> Future:
        """``job`` (which writes a file and returns its digest) started; ``what`` names it in
        the log line a failure (a full disk) gets."""
        future = self._pool.submit(job)
        future.add_done_callback(lambda done: _say_failure(done, what))
        return future

    def drain(self, timeout: float = 30.0) -> None:
        """Wait until every file submitted so far is written, or failed (a test's condition)."""
        self._pool.submit(lambda: None).result(timeout)

    def close(self) -> None:
        """Let the file being written finish (it is never left half-named); drop the rest."""
        self._pool.shutdown(wait=True, cancel_futures=True)


def published(future: Future | None) -> str | None:
    """The digest a :class:`Publisher` job gave, once it is done; None before, and for good
    where it failed (the followers hold)."""
    if future is None or not future.done() or future.cancelled() or future.exception():
        return None
    return future.result()


def _say_failure(future: Future, what: str) -> None:
    if not future.cancelled() and future.exception() is not None:
        log.warning("sync: cannot publish %s in the shared store (%s); the followers hold "
                    "their picture until it changes", what, future.exception(),
                    extra={"part": "sync"})
