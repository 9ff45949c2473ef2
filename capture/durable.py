"""Small helpers for files that must be whole or absent after a power cut.

A rename is atomic, but only durable once the renamed file and the folder holding it have been
fsynced; forgetting the folder is the classic way to lose a "safely" written file.
"""
from __future__ import annotations

import json
import os


def fsync_dir(path: str) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_json(path: str, data: dict) -> None:
    """Write ``data`` to ``path`` via a temporary file, fsync and an atomic rename."""
    temporary = f"{path}.tmp"
    try:
        with open(temporary, "w") as f:
            json.dump(data, f, indent=1)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(temporary, path)
    except BaseException:
        discard(temporary)
        raise
    fsync_dir(os.path.dirname(path) or ".")


def discard(temporary: str) -> None:
    """Remove a half-written file after a failed write (a full disk: leave nothing taking the
    space); one that was never created is fine."""
    try:
        os.remove(temporary)
    except OSError:
        pass


def tree_bytes(path: str) -> int:
    total = 0
    for folder, _, files in os.walk(path):
        for name in files:
            try:
                total += os.path.getsize(os.path.join(folder, name))
            except OSError:
                pass
    return total
