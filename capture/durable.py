"""Small helpers for files that must be whole or absent after a power cut.

A rename is atomic, but only durable once the renamed file and the folder holding it have been
fsynced; forgetting the folder is the classic way to lose a "safely" written file.
"""
from __future__ import annotations

import json
import os
import secrets
from contextlib import contextmanager
from typing import IO, Iterator


def fsync_dir(path: str) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def atomic_file(path: str | os.PathLike, mode: str = "w") -> Iterator[IO]:
    """A file to write ``path`` through: whole or absent. What is written goes to a temporary
    file beside it (``.NAME.XXXXXXXX.tmp``, created new with the usual permissions), which is
    fsynced and renamed over ``path`` when the block ends, then the folder is fsynced; if the
    block or any of that fails (a full disk) the temporary file is removed and the error raised,
    and ``path`` is as it was. A ``path`` that exists and is neither a file nor a folder (a
    device, a pipe: ``/dev/stdout``) cannot be renamed over: it is written in place. ``mode``
    is ``"w"`` or ``"wb"``. This is the one writer of whole files; do not make another."""
    path = os.fspath(path)
    if os.path.exists(path) and not os.path.isfile(path) and not os.path.isdir(path):
        with open(path, mode) as f:
            yield f
        return
    folder = os.path.dirname(path) or "."
    temporary = os.path.join(folder, f".{os.path.basename(path)}.{secrets.token_hex(4)}.tmp")
    fd = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with open(fd, mode) as f:  # open(), not os.fdopen: a test can stand in for it
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(temporary, path)
    except BaseException:
        discard(temporary)
        raise
    fsync_dir(folder)


def write_json(path: str, data: dict) -> None:
    """Write ``data`` to ``path`` through :func:`atomic_file`."""
    with atomic_file(path) as f:
        json.dump(data, f, indent=1)
        f.write("\n")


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
