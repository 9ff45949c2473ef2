"""What a leader publishes in the shared store for its followers (its regions' masks, its flows'
plans): files named by a digest of what they hold, so a name read is never a half-changed
file, and written whole, so a follower reading over a network mount never reads half of one."""
from __future__ import annotations

import hashlib
import os
import re

import numpy as np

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
